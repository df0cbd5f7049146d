"""Beam search over gait sequences (the optimality yardstick) and the greedy planner (width 1).

At every step each of the ``width`` kept sequences is extended by every legal command, all
candidates are stepped with the physics kernel, and the ``width`` best survive. Candidates are
ranked by ``x(t+1)`` plus the displacement that is already committed (``lookahead = LAG``: the
next two steps, which no command can change, clipped to the horizon), i.e. by the exact position
``LAG`` steps ahead; at the horizon the ranking is ``x(T)`` itself, the objective. Ties are broken at
random from the seed (or by lowest leg, like Python's ``max``, with ``random_ties=False``).

When commands may fail (``p_switch < 1``) both run closed loop: they plan as if every command
succeeds, execute with the world's toggle draws, and re-plan from the real state whenever an
outcome differs from the plan. With ``p_switch = 1`` nothing ever differs: one search, as before.

Greedy is beam search of width 1. With ``lookahead=0`` it ranks by the immediate reward, which no
command can change (a command moves the cell ``LAG`` steps later), so every choice is a tie: that
is the study's one-step greedy planner (0.09 in 20 steps with lowest-leg ties).

Joint commands (``problem.rules.max_legs > 1``, issue 9): the same search over command bitmasks
(:mod:`gait_search.joint`): every legal command of a kept state is a child up to 16 cirri (the
children of one state are stepped in parallel, scored and dropped: only the best are kept),
sampled children past that; ties are broken by a hash of the seed, step, parent and command, so
plans do not depend on the thread count. Plans carry ``commands`` (:func:`execute_commands`).

Settings: :class:`gait_search.configs.BeamConfig` and :class:`gait_search.configs.GreedyConfig`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np
from numba import njit

from gait_search.configs import BeamConfig, GreedyConfig
from walker.commands import NO_COMMAND, command_draws
from walker.model import toggle_draws
from walker.physics import step_command_inplace
from gait_search.closed_loop import closed_loop, model_and_world
from gait_search.domain import (LAG, NO_LEG, Problem, domain_committed, domain_execute, domain_legal,
                                domain_n_actions, domain_progress, domain_step)
from gait_search import joint
from gait_search.plan import Plan, execute, execute_commands, warm_up
from gait_search.rng import make_rng, randint


@njit(cache=True)
def beam_step(states, prev, n_beams, t, steps, lookahead, random_ties, prm, min_attached, no_repeat, rng,
              cand, cand_parent, cand_leg, cand_score, parent_out, leg_out):
    """Extend the ``n_beams`` rows of ``states`` by one command; returns the new beam count.

    ``states`` (W, S) and ``prev`` (W,) are replaced by the survivors, best first; ``parent_out``
    and ``leg_out`` (W,) record where each survivor came from. Returns 0 when no command is legal.
    """
    width = states.shape[0]
    n = domain_n_actions(states[0])
    mask = np.zeros(n, np.bool_)
    horizon = min(lookahead, steps - t - 1)
    nc = 0
    for b in range(n_beams):
        domain_legal(states[b], prev[b], min_attached, no_repeat, mask)
        for k in range(n):
            if mask[k]:
                cand[nc] = states[b]
                domain_step(cand[nc], k, prm, rng)
                cand_score[nc] = domain_progress(cand[nc]) + domain_committed(cand[nc], prm, horizon)
                cand_parent[nc] = b
                cand_leg[nc] = k
                nc += 1
    if nc == 0:
        return 0
    perm = np.arange(nc)
    if random_ties:  # a random permutation before a stable sort breaks ties at random
        for i in range(nc - 1, 0, -1):
            j = randint(rng, i + 1)
            perm[i], perm[j] = perm[j], perm[i]
    order = perm[np.argsort(-cand_score[perm], kind="mergesort")]
    kept = min(width, nc)
    for b in range(kept):
        c = order[b]
        states[b] = cand[c]
        prev[b] = cand_leg[c]
        parent_out[b] = cand_parent[c]
        leg_out[b] = cand_leg[c]
    return kept


def _best_sequence(choices, parents, t0: int, done: int) -> np.ndarray:
    """The commands of steps ``t0 .. done - 1`` that lead to the best survivor (row 0: they are sorted)."""
    seq = np.empty(done - t0, np.int64)
    b = 0
    for t in range(done - 1, t0 - 1, -1):
        seq[t - t0] = choices[t, b]
        b = parents[t, b]
    return seq


def _search(problem: Problem, width: int, lookahead: int, random_ties: bool, rng, progress=None, start=None):
    """Run the beam; returns (1-based legs, interrupted). Ctrl-C keeps the best partial sequence.

    ``start = (state, previous 0-based leg, commands done, kernel params)`` searches the rest of
    the horizon from there (the closed loop's re-plans); by default, the whole horizon from the start.
    """
    n, size = problem.n_cirri, problem.initial_state().shape[0]
    s0, prev0, t0, prm = start or (problem.initial_state(), NO_LEG, 0, problem.kernel_params())
    rules = problem.rules
    states = np.empty((width, size))
    states[0] = s0
    prev = np.full(width, prev0, np.int64)
    cap = width * n
    cand, cand_parent, cand_leg, cand_score = (np.empty((cap, size)), np.empty(cap, np.int64),
                                               np.empty(cap, np.int64), np.empty(cap))
    parents = np.zeros((problem.steps, width), np.int64)
    legs = np.zeros((problem.steps, width), np.int64)
    n_beams, done, interrupted = 1, t0, False
    try:
        for t in range(t0, problem.steps):
            kept = beam_step(states, prev, n_beams, t, problem.steps, lookahead, random_ties, prm,
                             rules.min_attached, rules.no_repeat, rng, cand, cand_parent, cand_leg, cand_score,
                             parents[t], legs[t])
            if kept == 0:
                break
            n_beams, done = kept, t + 1
            if progress is not None:
                progress(done, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    return _best_sequence(legs, parents, t0, done) + 1, interrupted


def _one_leg_closed_loop(problem: Problem, width: int, lookahead: int, random_ties: bool, rng, seed, progress=None):
    """:func:`gait_search.closed_loop.closed_loop` for 1-based legs; the real outcomes are ``walker.model.toggle_draws``,
    so ``simulate(legs, seed=seed)`` replays the run."""
    model, world = model_and_world(problem)
    draws = toggle_draws(problem.params, problem.steps, seed)
    return closed_loop(  # a 1-based leg less one is the 0-based leg, and 0 (none yet) becomes NO_LEG
        problem, lambda state, prev, t: _search(problem, width, lookahead, random_ties, rng, None,
                                                (state, prev - 1, t, model)),
        lambda state, leg: domain_execute(state, leg - 1, 0.0, model),
        lambda state, leg, t: domain_execute(state, leg - 1, draws[t], world), progress)


def _plan(problem, name, settings, width, lookahead, random_ties, seed, progress) -> Plan:
    if problem.rules.joint:
        return _joint_plan(problem, name, settings, width, lookahead, random_ties, seed, progress)
    rng = make_rng(seed)
    warm_up(_search, replace(problem, steps=1), 1, lookahead, random_ties, rng)  # kernels loaded, not timed
    t0 = time.perf_counter()
    extras = {}
    if problem.params.p_switch >= 1.0:  # a deterministic walker: the plan is what happens
        legs, interrupted = _search(problem, width, lookahead, random_ties, rng, progress)
    else:
        legs, interrupted, extras["replans"] = _one_leg_closed_loop(problem, width, lookahead, random_ties, rng, seed,
                                                            progress)
    elapsed = time.perf_counter() - t0
    return execute(problem, name, settings, legs, seed, elapsed, {"interrupted": interrupted, **extras})


def _joint_search(problem: Problem, width: int, lookahead: int, random_ties: bool, rng, progress=None, start=None):
    """:func:`_search` for joint commands (:mod:`gait_search.joint`): every legal command of each kept
    state is a child up to ``ENUMERATE_MAX_CIRRI`` cirri, sampled ones past it. Returns (command
    bitmasks, interrupted); ``start = (state, previous command, commands done, kernel params)``."""
    n, rules = problem.n_cirri, problem.rules
    s0, prev0, t0, prm = start or (problem.initial_state(), NO_COMMAND, 0, problem.kernel_params())
    size = s0.shape[0]
    states, next_states = np.empty((width, size)), np.empty((width, size))
    states[0] = s0
    prev = np.full(width, prev0, np.int64)
    children = joint.max_children(n)
    child_cmd, child_score = np.empty(children, np.int64), np.empty(children)
    pool = 2 * width + children
    pool_score, pool_key, pool_parent, pool_cmd = (np.empty(pool), np.empty(pool, np.uint64), np.empty(pool, np.int64),
                                                   np.empty(pool, np.int64))
    binom, scratch, seed_word = joint.binomial_table(n), joint.scratch_states(size), np.uint64(rng[0])
    parents = np.zeros((problem.steps, width), np.int64)
    commands = np.zeros((problem.steps, width), np.int64)
    n_beams, done, interrupted = 1, t0, False
    try:
        for t in range(t0, problem.steps):
            horizon = max(0, min(lookahead, problem.steps - t - 1))
            n_beams = joint.joint_beam_step(states, prev, n_beams, t, horizon, prm, rules.min_attached, rules.no_repeat,
                                            rules.max_legs, joint.RANDOM_CHILDREN, binom, rng, seed_word, random_ties,
                                            scratch, child_cmd, child_score, pool_score, pool_key, pool_parent,
                                            pool_cmd, next_states, parents[t], commands[t])
            done = t + 1
            if progress is not None:
                progress(done, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    return _best_sequence(commands, parents, t0, done), interrupted


def _joint_closed_loop(problem: Problem, width: int, lookahead: int, random_ties: bool, rng, seed, progress=None):
    """:func:`gait_search.closed_loop.closed_loop` for joint commands: the world's draws are ``walker.commands.command_draws``
    (one uniform per commanded leg, at least one per step), so ``simulate_commands(commands,
    seed=seed)`` replays the run."""
    model, world = model_and_world(problem)
    world_rng, certain = np.random.default_rng(seed), np.zeros(problem.n_cirri)

    def execute_real(state, command, t):
        us = np.asarray(command_draws(problem.params.p_switch, [command], world_rng)[0], np.float64)
        step_command_inplace(state, command, us, world)

    return closed_loop(
        problem, lambda state, prev, t: _joint_search(problem, width, lookahead, random_ties, rng, None,
                                                      (state, prev, t, model)),
        lambda state, command: step_command_inplace(state, command, certain, model), execute_real, progress)


def _joint_plan(problem, name, settings, width, lookahead, random_ties, seed, progress) -> Plan:
    rng = make_rng(seed)
    warm_up(_joint_search, replace(problem, steps=1), 1, lookahead, random_ties, rng)  # kernels loaded, not timed
    t0 = time.perf_counter()
    extras = {}
    if problem.params.p_switch >= 1.0:
        commands, interrupted = _joint_search(problem, width, lookahead, random_ties, rng, progress)
    else:
        commands, interrupted, extras["replans"] = _joint_closed_loop(problem, width, lookahead, random_ties, rng,
                                                                      seed, progress)
    elapsed = time.perf_counter() - t0
    return execute_commands(problem, name, settings, commands, seed, elapsed, {"interrupted": interrupted, **extras})


def beam_plan(problem: Problem, config: BeamConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Beam search of ``config.width`` over ``problem.steps`` commands (see module docstring)."""
    config = config or BeamConfig()
    width = config.resolved_width(problem.rules.joint)
    return _plan(problem, "beam", {"width": width}, width, LAG, True, seed, progress)


def beam_search(problem: Problem, width: int = 1000, seed: int | None = 0, progress=None) -> Plan:
    """:func:`beam_plan` with the width as an argument (the notebooks' and benchmarks' spelling)."""
    return beam_plan(problem, BeamConfig(width=width), seed, progress)


def greedy_plan(problem: Problem, config: GreedyConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """One-step greedy: the command whose own effect is best.

    ``score="lagged"`` ranks a command by the displacement it causes (x ``LAG`` steps ahead,
    exactly known); ``"immediate"`` by the reward of the step itself (the study's planner; it
    cannot see any command's effect). ``ties``: ``random`` (from the seed) or ``lowest`` leg.
    """
    config = config or GreedyConfig()
    return _plan(problem, "greedy", asdict(config), 1, LAG if config.score == "lagged" else 0,
                 config.ties == "random", seed, progress)
