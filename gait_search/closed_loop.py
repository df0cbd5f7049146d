"""Closed-loop execution for planners that plan as if every command succeeds (beam, greedy, CMA-ES).

When ``p_switch < 1`` a planner plans for the likely outcome (every toggle succeeds), executes each
command with the world's toggle draws, and plans the rest of the horizon again whenever the real
state differs from the planned one, so every run is reproduced by ``walker simulate --seed S``.
"""

from __future__ import annotations

import numpy as np

from gait_search.domain import Problem


def closed_loop(problem: Problem, search, execute_planned, execute_real, progress=None):
    """Plan, execute with the world's toggle draws, re-plan whenever the outcome differs from the plan.

    The plan assumes every command succeeds (the most likely outcome); a failed toggle leaves the
    walker elsewhere, and the rest of the horizon is searched again from where it really is.
    ``search(state, previous command, commands done)`` returns (plan, interrupted);
    ``execute_planned(state, command)`` steps the search model, ``execute_real(state, command, t)``
    the world. Commands are 1-based legs or joint bitmasks; 0 is "none yet" in both.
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


def model_and_world(problem: Problem):
    """The kernel parameters of the world and of the search model (every toggle succeeds)."""
    return problem.reliable_kernel_params(), problem.kernel_params()
