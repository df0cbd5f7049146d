"""The random legal gait: a uniformly random legal command at every step (from the seed).

Greedy lives in :mod:`gait_search.beam` (it is beam search of width 1).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from walker.physics import step_inplace
from gait_search.domain import Problem, domain_legal
from gait_search.plan import Plan, execute, world_draws
from gait_search.rng import make_rng, randint


@njit(cache=True, inline="always")
def random_legal(mask, n_legal, rng):
    """A uniformly random index among the True entries of ``mask`` (``n_legal`` of them, > 0)."""
    pick = randint(rng, n_legal)
    for k in range(mask.shape[0]):
        if mask[k]:
            if pick == 0:
                return k
            pick -= 1
    return -1


@njit(cache=True)
def random_kernel(s, prm, steps, min_attached, no_repeat, rng, world_draws):
    """0-based legs of a random legal gait of up to ``steps`` commands from ``s`` (modified).

    Closed loop: each command is executed with the real toggle draw ``world_draws[t]``, so the
    rules are checked on the state the walker is really in.
    """
    n = (s.shape[0] - 3) // 7
    mask = np.zeros(n, np.bool_)
    legs = np.empty(steps, np.int64)
    prev = -1
    for t in range(steps):
        n_legal = domain_legal(s, prev, min_attached, no_repeat, mask)
        if n_legal == 0:
            return legs[:t]
        prev = random_legal(mask, n_legal, rng)
        legs[t] = prev
        step_inplace(s, prev, world_draws[t], prm)
    return legs


def random_plan(problem: Problem, seed: int | None = 0, progress=None) -> Plan:
    """A uniformly random legal gait."""
    t0 = time.perf_counter()
    legs = random_kernel(problem.initial_state(), problem.kernel_params(), problem.steps,
                         problem.rules.min_attached, problem.rules.no_repeat, make_rng(seed),
                         world_draws(problem, seed))
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(len(legs), problem.steps)
    return execute(problem, "random", {}, legs + 1, seed, elapsed)
