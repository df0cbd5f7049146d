"""Closed-loop execution for planners that plan as if every command succeeds (beam, greedy, CMA-ES).

When ``p_switch < 1`` a planner plans for the likely outcome (every toggle succeeds), executes each
command with the world's toggle draws, and plans the rest of the horizon again whenever the real
state differs from the planned one, so every run is reproduced by ``walker simulate --seed S``.
"""

from __future__ import annotations

import numpy as np

from dataclasses import replace

from walker.commands import ToggleStream
from gait_search.domain import LAG, Problem, domain_execute

REPLAN_WINDOW = 100  # commands a windowed re-plan looks ahead
REPLAN_MARGIN = LAG  # its last commands, which saw a clipped lookahead: planned again, not executed


def replan_problem(problem: Problem, done: int) -> Problem:
    """``problem`` cut to the re-plan window after ``done`` commands (the whole rest when it fits)."""
    return replace(problem, steps=min(problem.steps, done + REPLAN_WINDOW))


def closed_loop(problem: Problem, search, execute_planned, execute_real, progress=None):
    """Plan, execute with the world's toggle draws, re-plan whenever the outcome differs from the plan.

    The plan assumes every command succeeds (the most likely outcome); a failed toggle leaves the
    walker elsewhere, and the rest of the horizon is searched again from where it really is.
    ``search(state, previous command, commands done)`` returns (plan, interrupted);
    ``execute_planned(state, command)`` steps the search model, ``execute_real(state, command, t)``
    the world (:func:`executors`). Commands are bitmasks; 0 is "none yet".
    Returns (commands, interrupted, number of re-plans).
    """
    state, prev, taken, replans = problem.initial_state(), 0, [], 0
    plan, expected = np.empty(0, np.int64), state
    try:
        while len(taken) < problem.steps:
            if len(plan) == 0 or not np.array_equal(state, expected):
                plan, stopped = search(state, prev, len(taken))
                replans += 1
                if stopped or len(plan) == 0:
                    break
                if len(taken) + len(plan) < problem.steps:  # a window short of the horizon: drop its edge
                    plan = plan[:max(1, len(plan) - REPLAN_MARGIN)]
            command, plan = int(plan[0]), plan[1:]
            expected = state.copy()
            execute_planned(expected, command)
            execute_real(state, command, len(taken))
            taken.append(command)
            prev = command
            if progress is not None:
                progress(len(taken), problem.steps)
    except KeyboardInterrupt:
        return np.array(taken, np.int64), True, replans
    return np.array(taken, np.int64), False, replans


def executors(problem: Problem, seed):
    """``(model, execute_planned, execute_real)`` of :func:`closed_loop`: the kernel parameters of
    the search model (every toggle succeeds), a step of it, and a step of the world, whose toggle
    draws are :func:`walker.commands.toggle_draws` from ``seed``, read step by step
    (:class:`walker.commands.ToggleStream`: the same stream as drawn at once), so ``walker simulate --seed`` replays the executed commands."""
    model, world = problem.reliable_kernel_params(), problem.kernel_params()
    world_draws, certain = ToggleStream(problem.params.p_switch, np.random.default_rng(seed)), np.zeros(problem.n_cirri)

    def execute_planned(state, command):
        domain_execute(state, np.int64(command), certain, model)

    def execute_real(state, command, t):
        domain_execute(state, np.int64(command), world_draws.take(command), world)

    return model, execute_planned, execute_real
