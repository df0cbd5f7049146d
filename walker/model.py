"""The step-level walker object and whole-trajectory simulation.

>>> from walker import simulate
>>> traj = simulate([12, 3, 2, 14])            # 1-based legs, default layout and parameters
>>> len(traj.x), traj.modes.shape
(5, (5, 14))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from walker import layout, physics
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import BASE_X, BASE_Y, CX, CY, HEADER, LAG, MODE, THETA, TIP_X, TIP_Y
from walker.params import PRM_RULE_ALL, WalkerParams


@dataclass(frozen=True)
class Trajectory:
    """A simulated gait. Index 0 is the initial state, index t the state after step t.

    Attributes:
        legs: (T,) 1-based commanded legs (0 = no command).
        x, y, theta: (T+1,) centre and heading.
        modes: (T+1, N) uint8 cirrus modes (0 attached, 1 moving).
    """

    legs: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    modes: np.ndarray

    @property
    def distance_x(self) -> float:
        return float(self.x[-1] - self.x[0])

    @staticmethod
    def from_states(states: np.ndarray, legs) -> Trajectory:
        """The trajectory read from (T+1, S) state vectors (:func:`simulate_states`, or
        :func:`walker.commands.simulate_commands` with ``legs`` 0 where a step is not one leg)."""
        n = layout.n_cirri_of(states.shape[1])
        return Trajectory(np.asarray(legs, dtype=np.int64), states[:, CX].copy(), states[:, CY].copy(),
                          states[:, THETA].copy(), layout.block(states, MODE, n).astype(np.uint8))

    @property
    def gait_states(self) -> list[int]:
        from walker.gait import encode
        return [encode(m) for m in self.modes]

    def to_dict(self) -> dict:
        return {"legs": self.legs.tolist(), "x": self.x.tolist(), "y": self.y.tolist(),
                "theta": self.theta.tolist(), "modes": self.modes.tolist(), "distance_x": self.distance_x}


def _rng(seed):
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def toggle_uniforms(rng: np.random.Generator, p_switch: float, size=None):
    """The uniforms that decide whether commanded toggles succeed (``u < p_switch``), drawn from ``rng``.

    ``size=None`` gives one float, an int or shape an array. When every toggle succeeds
    (``p_switch >= 1``) they are all zero and nothing is drawn, so ``rng`` is left as it was. The
    one place that draws toggle uniforms: :func:`walker.commands.toggle_draws`, :class:`Walker` and the
    environment (:mod:`walker.env`) call it.
    """
    if p_switch >= 1.0:
        return 0.0 if size is None else np.zeros(size)
    return rng.random(size)


class Walker:
    """One walker: geometry, parameters and a mutable physical state, stepped one command at a time.

    The physical state is a single float64 vector (layout in :mod:`walker.layout`); ``snapshot()``
    copies it and ``restore()`` puts a copy back, so a planner can branch from any point without
    re-simulating from the start.

    Args:
        geometry: cirrus layout (default: Larson's 14 cirri).
        params: model parameters (default: the study's).
        seed: seed or ``numpy.random.Generator`` for failed toggles when ``p_switch < 1`` (one
            draw per commanded or uncommanded step, as :func:`toggle_uniforms` gives them).

    >>> w = Walker()
    >>> w.step(12), w.step(3), round(w.step(2), 6)  # a command moves the cell two steps later
    (0.0, 0.0, 0.05)
    """

    def __init__(self, geometry: Geometry | None = None, params: WalkerParams | None = None, seed=None):
        self.geometry = geometry or default_geometry()
        self.params = params or WalkerParams()
        self.n_cirri = self.geometry.n_cirri
        self.prm = self.params.kernel_vector(self.geometry.span)
        self.rng = _rng(seed)
        self._p_switch = self.params.p_switch  # params are frozen; saves a lookup per step
        self._initial = layout.initial_state(self.geometry.bases)
        self.state = self._initial.copy()
        self.offsets = layout.offsets(self.n_cirri)

    # -- state -----------------------------------------------------------------------------
    def reset(self) -> None:
        self.state[:] = self._initial

    def initial_state(self) -> np.ndarray:
        return self._initial.copy()

    def snapshot(self) -> np.ndarray:
        """A copy of the whole physical state (one small float64 array)."""
        return self.state.copy()

    def restore(self, snapshot: np.ndarray) -> None:
        self.state[:] = snapshot

    # -- dynamics ----------------------------------------------------------------------------
    def check_leg(self, leg: int) -> None:
        if not 1 <= leg <= self.n_cirri:
            raise WalkerInputError(f"leg {leg} does not exist (legs are 1..{self.n_cirri})")

    def step(self, leg: int | None) -> float:
        """Command 1-based ``leg`` (``None`` or 0: no command); return the change of the centre's x."""
        if leg:
            self.check_leg(leg)
        return physics.step_inplace(self.state, (leg or 0) - 1, toggle_uniforms(self.rng, self._p_switch), self.prm)

    def committed_gain(self, horizon: int = LAG) -> float:
        """x-displacement of the next ``min(horizon, LAG)`` steps that is fixed whatever is commanded."""
        return physics.committed_gain(self.state, self.prm, horizon)

    # -- views ---------------------------------------------------------------------------------
    @property
    def x(self) -> float:
        return float(self.state[CX])

    @property
    def y(self) -> float:
        return float(self.state[CY])

    @property
    def theta(self) -> float:
        return float(self.state[THETA])

    def _block(self, which: int) -> np.ndarray:
        return layout.block(self.state, which, self.n_cirri)

    @property
    def modes(self) -> np.ndarray:
        return self._block(MODE).astype(np.uint8)

    @property
    def gait_state(self) -> int:
        return int(physics.gait_state_of(self.state))

    @property
    def bases(self) -> np.ndarray:
        return np.stack([self._block(BASE_X), self._block(BASE_Y)], axis=1)

    @property
    def attachments(self) -> np.ndarray:
        return np.stack([self._block(TIP_X), self._block(TIP_Y)], axis=1)

    @property
    def stretch(self) -> np.ndarray:
        """(N, 2) ``p_i - b_i`` in the world frame (zero for moving cirri)."""
        return self.attachments - self.bases

    def legal_mask(self, previous_command: int, rules: GaitRules) -> tuple[bool, ...]:
        """The one-leg view of the legal commands now, after ``previous_command`` (a bitmask, 0 = none)."""
        return rules.legal_mask(self.gait_state, previous_command, self.n_cirri)


def _check_legs(legs, n: int) -> np.ndarray:
    arr = np.asarray(list(legs) if not isinstance(legs, np.ndarray) else legs)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise WalkerInputError("legs must be a list of integers")
    bad = arr[(arr < 0) | (arr > n)]
    if bad.size:
        raise WalkerInputError(f"leg {int(bad[0])} does not exist (legs are 1..{n})")
    return arr.astype(np.int64)


def simulate(legs, geometry: Geometry | None = None, params: WalkerParams | None = None, seed=None) -> Trajectory:
    """Simulate a sequence of 1-based legs (0 = no command) from the initial state: the one-leg
    convenience of :func:`walker.commands.simulate_commands` (same draws, same trajectory).

    No gait rules are applied here: the simulator executes any command (rules belong to planners
    and the environment). ``seed`` drives failed toggles when ``params.p_switch < 1``.
    """
    from walker.commands import commands_from_legs, toggle_draws_flat

    w = Walker(geometry, params, seed)
    legs = _check_legs(legs, w.n_cirri)
    T = legs.shape[0]
    us = toggle_draws_flat(w.params.p_switch, commands_from_legs(legs, w.n_cirri), w.rng)[0]  # one per step
    xyt = np.empty((T + 1, HEADER))  # x, y, theta: the state's header
    modes = np.empty((T + 1, w.n_cirri), dtype=np.uint8)
    # The fast path of a one-leg gait: physics.rollout_inplace steps with step_inplace, which is
    # step_command_inplace's arithmetic for a one-leg command (bit for bit), in one numba call that
    # records only x, y, theta and the modes (no (T+1, S) state array, no Python loop per step).
    physics.rollout_inplace(w.state, legs - 1, us, w.prm, xyt, modes)
    return Trajectory(legs, xyt[:, CX].copy(), xyt[:, CY].copy(), xyt[:, THETA].copy(), modes)


def simulate_states(legs, geometry: Geometry | None = None, params: WalkerParams | None = None, seed=None) -> np.ndarray:
    """Like :func:`simulate`, but return the full physical state after every step: (T+1, S) float64
    (:func:`walker.commands.simulate_commands` of the legs' one-leg commands).

    Row t is the state vector (layout in :mod:`walker.layout`) after step t; renderers use it to
    draw bases, attachment points and tethers.
    """
    from walker.commands import commands_from_legs, simulate_commands

    g = geometry or default_geometry()
    legs = _check_legs(legs, g.n_cirri)
    return simulate_commands(commands_from_legs(legs, g.n_cirri), g, params, seed)


@dataclass(frozen=True)
class NoisyRun:
    """One run of Larson's noisy walker (meanings as in ``larson_v4_stats.json``)."""

    dx: float
    dy: float
    releases_spontaneous: int
    releases_pulled: int
    mean_moving: float
    summed_displacement: float
    x: np.ndarray
    y: np.ndarray

    def summary(self) -> dict:
        return {"dx": self.dx, "dy": self.dy, "releases_spontaneous": self.releases_spontaneous,
                "releases_pulled": self.releases_pulled, "mean_moving": self.mean_moving,
                "summed_displacement": self.summed_displacement}


def noisy_walk(steps: int, runs: int = 1, geometry: Geometry | None = None, params: WalkerParams | None = None,
               seed=None) -> list[NoisyRun]:
    """Larson's noisy walker: no commands, spontaneous switching with ``params.p10``/``p01``.

    The release rule is always ``all`` (Larson's original model), whatever ``params.detachment`` says.
    """
    if steps < 0 or runs < 0:
        raise WalkerInputError("steps and runs must be >= 0")
    geometry = geometry or default_geometry()
    params = params or WalkerParams()
    prm = params.kernel_vector(geometry.span)
    prm[PRM_RULE_ALL] = 1.0
    rng = _rng(seed)
    out = []
    for _ in range(runs):
        s = layout.initial_state(geometry.bases)
        xy = np.empty((steps + 1, 2))
        sp, pu, mm, sd = physics.noisy_walk(s, rng.random((steps, geometry.n_cirri)), prm, xy)
        out.append(NoisyRun(float(xy[-1, 0] - xy[0, 0]), float(xy[-1, 1] - xy[0, 1]), int(sp), int(pu),
                            float(mm), float(sd), xy[:, 0], xy[:, 1]))
    return out
