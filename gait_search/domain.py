"""The one place where planners meet the walker: stepping, the gait-rule mask, the committed gain.

The one-leg numba planners (beam, MCTS and its rollouts, the random gait) touch the walker only
through the ``domain_*`` functions and ``LAG`` below, in the manner of mctx's ``recurrent_fn``;
their own randomness (random legal picks, tie-breaking) comes from :mod:`gait_search.rng`. The
joint-command kernels (:mod:`gait_search.joint`, :mod:`gait_search.mcts.joint_tree`, the joint
paths of beam, baselines and CMA-ES) call :func:`walker.physics.step_command_inplace` and
:func:`walker.physics.command_legal` directly: a planner for another domain swaps this module and
those two calls. :class:`Problem`
binds a layout, physics, rules and horizon to the arrays the kernels take. Everything here works
on the flat float64 state vectors of :mod:`walker.physics` and 0-based legs (``NO_LEG`` = none).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from walker import physics
from walker.physics import NO_LEG  # noqa: F401  (re-exported: "no command" for the planners)
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import CX, LAG  # noqa: F401  (LAG re-exported: planners read the lag from here)
from walker.params import PRM_P_SWITCH, WalkerParams
from gait_search.rng import uniform


@njit(cache=True, inline="always")
def domain_execute(s, leg, u, prm):
    """Advance ``s`` in place by commanding 0-based ``leg``, the toggle decided by the draw ``u``
    (the world's: ``walker.model.toggle_draws``); returns the step's reward (the x-gain)."""
    return physics.step_inplace(s, leg, u, prm)


@njit(cache=True, inline="always")
def domain_step(s, leg, prm, rng):
    """:func:`domain_execute` inside a search: a failed toggle is drawn from the planner's ``rng``."""
    u = 0.0 if prm[PRM_P_SWITCH] >= 1.0 else uniform(rng)
    return domain_execute(s, leg, u, prm)


@njit(cache=True, inline="always")
def domain_n_actions(s):
    """How many commands there are (one per cirrus) for state vector ``s``."""
    return physics.n_cirri_of(s.shape[0])


@njit(cache=True, inline="always")
def domain_progress(s):
    """The objective's running value at ``s``: the centre's x (the plan's objective is its gain)."""
    return s[CX]


@njit(cache=True, inline="always")
def domain_legal(s, previous_leg, min_attached, no_repeat, out):
    """Legal 0-based legs into ``out`` (N,) bool; returns how many are legal."""
    return physics.legal_into(s, domain_n_actions(s), previous_leg, min_attached, no_repeat, out)


@njit(cache=True, inline="always")
def domain_committed(s, prm, horizon):
    """x-gain of the next ``min(horizon, LAG)`` steps, which no command can change any more."""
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

    def reliable_kernel_params(self) -> np.ndarray:
        """The kernel parameters with every toggle succeeding: the likely outcome planners plan for
        when ``p_switch < 1`` (they execute with the world's draws, then plan again)."""
        prm = self.kernel_params()
        prm[PRM_P_SWITCH] = 1.0
        return prm

    def initial_state(self) -> np.ndarray:
        return physics.initial_state(self.geometry.bases)

