"""The random legal gait: a uniformly random legal command at every step (from the seed).

With joint commands (``max_legs > 1``) the command is drawn uniformly from the legal *set*
(:func:`gait_search.joint.random_legal_command`: exact for any number of cirri, no 2^N table).

Greedy lives in :mod:`gait_search.beam` (it is beam search of width 1). Settings:
:class:`gait_search.configs.RandomConfig` (none).
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np
from numba import njit

from walker.commands import NO_COMMAND, command_draws
from walker.model import toggle_draws
from walker.physics import gait_state_of, step_command_inplace
from gait_search.configs import RandomConfig
from gait_search.domain import NO_LEG, Problem, domain_execute, domain_legal, domain_n_actions
from gait_search.joint import binomial_table, random_legal_command
from gait_search.plan import Plan, execute, execute_commands, warm_up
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
    if problem.rules.joint:
        return _random_joint_plan(problem, config, seed, progress)
    args = (problem.initial_state(), problem.kernel_params(), problem.steps, problem.rules.min_attached,
            problem.rules.no_repeat, make_rng(seed), toggle_draws(problem.params, problem.steps, seed))
    warm_up(random_kernel, *args)
    t0 = time.perf_counter()
    legs = random_kernel(*args)
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(len(legs), problem.steps)
    return execute(problem, "random", asdict(config), legs + 1, seed, elapsed)


def _random_joint_plan(problem: Problem, config: RandomConfig, seed, progress) -> Plan:
    """Joint commands: each step a command drawn uniformly from the legal set (exactly, for any N:
    :func:`gait_search.joint.random_legal_command`), executed with the world's draws
    (``walker.commands.command_draws``), so ``simulate_commands(commands, seed=seed)`` replays it."""
    n, rules, prm = problem.n_cirri, problem.rules, problem.kernel_params()
    rng, world_rng, binom = make_rng(seed), np.random.default_rng(seed), binomial_table(n)
    state, prev, commands = problem.initial_state(), NO_COMMAND, []
    legal_args = (rules.min_attached, rules.no_repeat, rules.max_legs, binom)
    warm_up(random_legal_command, gait_state_of(state), n, prev, *legal_args, rng)
    warm_up(step_command_inplace, state, np.int64(0), np.zeros(1), prm)
    t0 = time.perf_counter()
    for _ in range(problem.steps):
        command = random_legal_command(gait_state_of(state), n, prev, *legal_args, rng)
        us = np.asarray(command_draws(problem.params.p_switch, [int(command)], world_rng)[0], np.float64)
        step_command_inplace(state, command, us, prm)
        commands.append(int(command))
        prev = command
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(len(commands), problem.steps)
    return execute_commands(problem, "random", asdict(config), commands, seed, elapsed)
