"""The result every planner returns: the commanded legs, the executed trajectory and the settings."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from walker.errors import WalkerInputError
from walker.model import Trajectory, simulate
from gait_search.domain import Problem


@dataclass
class Plan:
    """A planned gait and how it was found.

    Attributes:
        planner: ``mcts``, ``beam``, ``greedy``, ``random`` or ``dqn``.
        settings: the planner's own settings (everything needed to run it again).
        problem: layout, physics, rules and horizon.
        legs: (T,) 1-based commanded legs.
        trajectory: the executed gait, replayed through the simulator.
        seed: the seed every random choice came from.
        search_seconds: wall time of the search alone (no replay, no I/O).
        extras: planner-specific diagnostics (per-step statistics, ...).
        commands: (T,) joint commands as bitmasks (:mod:`walker.commands`) when the plan was made
            with ``max_legs > 1``; ``None`` for one-leg plans, whose ``legs`` say everything.
    """

    planner: str
    settings: dict
    problem: Problem
    legs: np.ndarray
    trajectory: Trajectory
    seed: int | None
    search_seconds: float
    extras: dict = field(default_factory=dict)
    commands: np.ndarray | None = None

    @property
    def distance_x(self) -> float:
        return self.trajectory.distance_x


def execute(problem: Problem, planner: str, settings: dict, legs, seed, search_seconds: float,
            extras: dict | None = None) -> Plan:
    """Replay 1-based ``legs`` through the simulator and wrap them as a :class:`Plan`.

    A plan stopped by Ctrl-C (``extras["interrupted"]``) holds only the steps taken: its
    problem's horizon is cut to them.
    """
    legs = np.asarray(legs, dtype=np.int64)
    problem = _problem_done(problem, planner, len(legs), extras)
    traj = simulate(legs, problem.geometry, problem.params, seed=seed)
    return Plan(planner, settings, problem, legs, traj, seed, search_seconds, extras or {})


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


def execute_commands(problem: Problem, planner: str, settings: dict, commands, seed, search_seconds: float,
                     extras: dict | None = None) -> Plan:
    """Replay joint ``commands`` (bitmasks) through the simulator and wrap them as a :class:`Plan`.

    ``legs`` holds the 1-based leg of each step whose command has exactly one leg, and 0 for the
    others (a step with several legs or none); ``commands`` is the whole truth.
    """
    from walker.commands import simulate_commands, step_legs

    commands = np.asarray(commands, dtype=np.int64)
    problem = _problem_done(problem, planner, len(commands), extras)
    states = simulate_commands(commands, problem.geometry, problem.params, seed=seed)
    legs = np.array(step_legs(commands, problem.n_cirri), dtype=np.int64)
    traj = Trajectory.from_states(states, legs)
    return Plan(planner, settings, problem, legs, traj, seed, search_seconds, extras or {}, commands)
