"""The random legal gait: a uniformly random legal command at every step (from the seed).

The command is drawn uniformly from the legal set (:func:`gait_search.children.random_legal_command`:
one uniform per step, exact for any number of cirri and any cap, no 2^N table; with one leg per
step it is a uniform pick among the legal legs). It runs closed loop: each command is executed with
the world's toggle draws (:func:`walker.commands.toggle_draws` from the seed), so the rules are
checked on the state the walker is really in and ``walker simulate --seed`` replays the gait.

Greedy lives in :mod:`gait_search.beam` (it is beam search of width 1). Settings:
:class:`gait_search.configs.RandomConfig` (none).
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np
from numba import njit

from walker.commands import toggle_draws_flat
from walker.physics import gait_state_of
from walker.rules import binomial_table, toggle_draw_count
from gait_search.children import random_legal_command
from gait_search.configs import RandomConfig
from gait_search.domain import NO_LEGAL_COMMAND, Problem, domain_execute, domain_n_legs
from gait_search.plan import Plan, execute, warm_up
from gait_search.rng import make_rng

LISTED_COMMANDS = 64  # legal sets up to this size are drawn from a list (random_legal_command)


@njit(cache=True)
def random_kernel(s, prm, steps, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom, rng,
                  world_draws):
    """The commands of a random legal gait of up to ``steps`` steps from ``s`` (modified).

    ``world_draws`` is the world's stream of toggle uniforms (``walker.commands.toggle_draws`` of
    ``max(1, max_legs)`` per step, drawn at once): each step consumes its
    :func:`walker.rules.toggle_draw_count` of them in order, as the simulator does.
    """
    n = domain_n_legs(s)
    commands = np.empty(steps, np.int64)
    listed = np.empty(LISTED_COMMANDS, np.int64)  # small legal sets are listed, not unranked
    prev, used = np.int64(previous_command), 0
    for t in range(steps):
        command = random_legal_command(gait_state_of(s), n, prev, min_attached, no_repeat, max_legs, allow_empty,
                                       binom, rng, listed)
        if command == NO_LEGAL_COMMAND:
            return commands[:t]
        commands[t] = command
        count = toggle_draw_count(command)
        domain_execute(s, command, world_draws[used:used + count], prm)
        used += count
        prev = command
    return commands


def _world_stream(problem: Problem, seed) -> np.ndarray:
    """The world's toggle uniforms for the longest gait ``problem`` allows, as one stream: the
    commands' draws are its prefix (``toggle_draws`` draws them in one call, in step order)."""
    per_step = min(problem.rules.max_legs, problem.n_cirri)
    widest = [(1 << per_step) - 1] * problem.steps  # a command of per_step legs on every step
    return toggle_draws_flat(problem.params.p_switch, widest, np.random.default_rng(seed))[0]


def random_plan(problem: Problem, config: RandomConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """A uniformly random legal gait (``config`` has no settings; it is there for the uniform signature)."""
    config = config or RandomConfig()
    args = (problem.initial_state(), problem.kernel_params(), problem.steps, problem.previous_command,
            *problem.rules.kernel_args,
            binomial_table(problem.n_cirri), make_rng(seed), _world_stream(problem, seed))
    warm_up(random_kernel, *args)
    t0 = time.perf_counter()
    commands = random_kernel(*args)
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(len(commands), problem.steps)
    return execute(problem, "random", asdict(config), commands, seed, elapsed)
