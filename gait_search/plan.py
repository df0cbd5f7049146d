"""The result every planner returns: the commands, the executed trajectory and the settings.

The record is :attr:`Plan.commands`, one bitmask per step (:mod:`walker.commands`; 0 the empty
command), whatever the cap on legs per command; ``legs`` is derived from it. :func:`execute` is
the one way a planner turns its commands into a plan: it replays them through the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from walker.commands import simulate_commands, step_legs
from walker.errors import WalkerInputError
from walker.model import Trajectory
from gait_search.domain import Problem

CHUNK_SECONDS = 0.05  # what one kernel call of a planner that runs many steps per call (beam, MCTS) aims at


def steps_per_call(steps: int, seconds: float) -> int:
    """How many steps the next kernel call should run, the last one having run ``steps`` in ``seconds``:
    as many as fit in :data:`CHUNK_SECONDS` at that pace, so progress stays fresh and Ctrl-C prompt
    while a kernel call's own cost (microseconds of argument boxing) is paid rarely. The first call
    of a walk runs one step, which measures the pace."""
    return max(1, int(CHUNK_SECONDS * steps / seconds)) if seconds > 0 else 2 * max(steps, 1)


@dataclass
class Plan:
    """A planned gait and how it was found.

    Attributes:
        planner: ``mcts``, ``beam``, ``greedy``, ``random``, ``cmaes`` or ``dqn``.
        settings: the planner's own settings (everything needed to run it again).
        problem: layout, physics, rules and horizon.
        commands: (T,) the commands as bitmasks (:mod:`walker.commands`): the record.
        trajectory: the executed gait, replayed through the simulator.
        seed: the seed every random choice came from.
        search_seconds: wall time of the search alone (no replay, no I/O).
        extras: planner-specific diagnostics (per-step statistics, ...).
    """

    planner: str
    settings: dict
    problem: Problem
    commands: np.ndarray
    trajectory: Trajectory
    seed: int | None
    search_seconds: float
    extras: dict = field(default_factory=dict)

    @property
    def legs(self) -> np.ndarray:
        """(T,) the 1-based leg of each step whose command is exactly one leg, 0 for the others
        (the trajectory's ``legs``)."""
        return self.trajectory.legs

    @property
    def distance_x(self) -> float:
        return self.trajectory.distance_x


def execute(problem: Problem, planner: str, settings: dict, commands, seed, search_seconds: float,
            extras: dict | None = None) -> Plan:
    """Replay ``commands`` (bitmasks) through the simulator (:func:`walker.commands.simulate_commands`,
    the world's draws from ``seed``) and wrap them as a :class:`Plan`.

    A plan stopped by Ctrl-C (``extras["interrupted"]``) holds only the steps taken: its
    problem's horizon is cut to them.
    """
    commands = np.asarray(commands, dtype=np.int64).reshape(-1)
    problem = _problem_done(problem, planner, len(commands), extras)
    states = simulate_commands(commands, problem.geometry, problem.params, seed=seed)
    traj = Trajectory.from_states(states, step_legs(commands, problem.n_cirri))
    return Plan(planner, settings, problem, commands, traj, seed, search_seconds, extras or {})


def _problem_done(problem: Problem, planner: str, taken: int, extras: dict | None) -> Problem:
    """The problem a plan of ``taken`` steps solved: cut to them if Ctrl-C stopped it, else the
    whole horizon, or a plain-words error when the planner ran out of legal commands."""
    if extras and extras.get("interrupted"):
        return replace(problem, steps=taken)
    if taken < problem.steps:
        raise WalkerInputError(f"{planner}: no legal command left after {taken} of {problem.steps} steps "
                               f"({describe_rules(problem.rules)}); {_loosen_hint(problem.rules)}")
    return problem


def describe_rules(rules) -> str:
    """The gait rules in plain words: ``at least 3 cirri attached, no leg twice in a row``."""
    parts = [f"at least {rules.min_attached} cirri attached" if rules.min_attached else "no attachment minimum",
             "no leg twice in a row" if rules.no_repeat else "repeats allowed"]
    return ", ".join(parts)


def _loosen_hint(rules) -> str:
    options = []
    if rules.min_attached:
        options.append(f"a smaller --min-attached (now {rules.min_attached})")
    if rules.no_repeat:
        options.append("--allow-repeat")
    return ("try " + " or ".join(options)) if options else "the layout has no legal command to give"


def warm_up(kernel, *args) -> None:
    """Call a numba ``kernel`` once on copies of its arguments (arrays copied, so nothing the search
    will use changes), so that loading its compiled code (numba's disk cache, or a first
    compilation) is not counted in ``search_seconds``.

    ``search_seconds`` is the wall time of the search alone: no kernel loading, no replay through
    the simulator, no file I/O. Every planner starts its clock after warming up its kernels.
    """
    kernel(*(a.copy() if isinstance(a, np.ndarray) else a for a in args))
