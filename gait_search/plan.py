"""The result every planner returns: the commanded legs, the executed trajectory and the settings."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from walker.errors import WalkerInputError
from walker.model import Trajectory, simulate, toggle_draws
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
    """

    planner: str
    settings: dict
    problem: Problem
    legs: np.ndarray
    trajectory: Trajectory
    seed: int | None
    search_seconds: float
    extras: dict = field(default_factory=dict)

    @property
    def distance_x(self) -> float:
        return self.trajectory.distance_x


def world_draws(problem: Problem, seed: int | None) -> np.ndarray:
    """The draws that decide whether each executed toggle succeeds: those ``walker.simulate(legs,
    seed=seed)`` makes, so replaying a plan with the same seed reproduces its trajectory exactly."""
    return toggle_draws(problem.params, problem.steps, seed)


def execute(problem: Problem, planner: str, settings: dict, legs, seed, search_seconds: float,
            extras: dict | None = None) -> Plan:
    """Replay 1-based ``legs`` through the simulator and wrap them as a :class:`Plan`."""
    legs = np.asarray(legs, dtype=np.int64)
    if len(legs) < problem.steps:
        raise WalkerInputError(f"{planner}: no legal command left after {len(legs)} of {problem.steps} steps "
                               f"with rules {problem.rules.to_dict()}")
    traj = simulate(legs, problem.geometry, problem.params, seed=seed)
    return Plan(planner, settings, problem, legs, traj, seed, search_seconds, extras or {})
