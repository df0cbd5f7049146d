"""The random legal gait: a uniformly random legal command at every step (from the seed).

Greedy lives in :mod:`gait_search.beam` (it is beam search of width 1). Settings:
:class:`gait_search.configs.RandomConfig` (none).
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np
from numba import njit

from walker.model import toggle_draws
from gait_search.configs import RandomConfig
from gait_search.domain import NO_LEG, Problem, domain_execute, domain_legal, domain_n_actions
from gait_search.plan import Plan, execute, warm_up
from gait_search.rng import make_rng, random_true


@njit(cache=True)
def random_kernel(s, prm, steps, min_attached, no_repeat, rng, world_draws):
    """0-based legs of a random legal gait of up to ``steps`` commands from ``s`` (modified).

    Closed loop: each command is executed with the real toggle draw ``world_draws[t]``, so the
    rules are checked on the state the walker is really in.
    """
    mask = np.zeros(domain_n_actions(s), np.bool_)
    legs = np.empty(steps, np.int64)
    prev = NO_LEG
    for t in range(steps):
        n_legal = domain_legal(s, prev, min_attached, no_repeat, mask)
        if n_legal == 0:
            return legs[:t]
        prev = random_true(mask, n_legal, rng)
        legs[t] = prev
        domain_execute(s, prev, world_draws[t], prm)
    return legs


def random_plan(problem: Problem, config: RandomConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """A uniformly random legal gait (``config`` has no settings; it is there for the uniform signature)."""
    config = config or RandomConfig()
    args = (problem.initial_state(), problem.kernel_params(), problem.steps, problem.rules.min_attached,
            problem.rules.no_repeat, make_rng(seed), toggle_draws(problem.params, problem.steps, seed))
    warm_up(random_kernel, *args)
    t0 = time.perf_counter()
    legs = random_kernel(*args)
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(len(legs), problem.steps)
    return execute(problem, "random", asdict(config), legs + 1, seed, elapsed)
