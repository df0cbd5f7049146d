"""The one place where planners meet the walker: a step function, the gait-rule mask, the leaf bound.

The numba planners (beam, MCTS, rollouts) are written against these three functions only, in the
manner of mctx's ``recurrent_fn``: a planner for another domain swaps this module. Everything here
works on the flat float64 state vectors of :mod:`walker.physics` and 0-based legs (-1 = none).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from walker import physics
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.params import PRM_P_SWITCH, WalkerParams
from gait_search.rng import uniform


@njit(cache=True, inline="always")
def domain_step(s, leg, prm, rng):
    """Advance ``s`` in place by commanding 0-based ``leg``; a failed toggle is drawn from ``rng``."""
    u = 0.0 if prm[PRM_P_SWITCH] >= 1.0 else uniform(rng)
    return physics.step_inplace(s, leg, u, prm)


@njit(cache=True, inline="always")
def domain_legal(s, previous_leg, min_attached, no_repeat, out):
    """Legal 0-based legs into ``out`` (N,) bool; returns how many are legal."""
    return physics.legal_into(s, physics.n_cirri_of(s.shape[0]), previous_leg, min_attached, no_repeat, out)


@njit(cache=True, inline="always")
def domain_committed(s, prm, horizon):
    """x-gain of the next ``min(horizon, 2)`` steps that no command can change any more."""
    return physics.committed_gain(s, prm, horizon)


@dataclass(frozen=True)
class Problem:
    """A gait-search problem: layout, physics, rules and horizon, bound to kernel arrays.

    Attributes:
        geometry, params, rules: the walker and the gait rules planners must obey.
        steps: horizon T (number of commands); the objective is ``c.x(T) - c.x(0)``.
    """

    geometry: Geometry
    params: WalkerParams
    rules: GaitRules
    steps: int

    @staticmethod
    def make(steps: int, geometry: Geometry | None = None, params: WalkerParams | None = None,
             rules: GaitRules | None = None) -> "Problem":
        return Problem(geometry or default_geometry(), params or WalkerParams(), rules or GaitRules(), int(steps))

    @property
    def n_cirri(self) -> int:
        return self.geometry.n_cirri

    def kernel_params(self) -> np.ndarray:
        return self.params.kernel_vector(self.geometry.span)

    def initial_state(self) -> np.ndarray:
        return physics.initial_state(self.geometry.bases)

    def describe(self) -> dict:
        return {"geometry": self.geometry.to_dict(), "params": self.params.to_dict(),
                "rules": self.rules.to_dict(), "steps": self.steps}
