"""Gymnasium environments for the cirrus walker: ``walker/Euplotes-v0`` and its batched vector env.

``import walker`` registers the id (see :mod:`walker._envhook`), so::

    import gymnasium, walker
    env = gymnasium.make("walker/Euplotes-v0", noop=True, render_mode="rgb_array")
    envs = gymnasium.make_vec("walker/Euplotes-v0", num_envs=8)             # EuplotesVectorEnv
    envs = gymnasium.make_vec("walker/Euplotes-v0", num_envs=8, vectorization_mode="sync")

Both classes step through the numba kernels of :mod:`walker.physics` (one compiled kernel steps,
observes and masks a whole batch of walkers); :class:`EuplotesEnv` is the batch of one. This module
knows nothing about planners or learners.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from numba import njit

from walker import physics
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.params import PRM_ETA, PRM_ETA_ROT, PRM_P_SWITCH, WalkerParams

REWARD_AXES = ("x", "heading")
_BIG = float(np.finfo(np.float32).max)


# -- kernels --------------------------------------------------------------------------------------

@njit(cache=True)
def _observe_into(s, n, prev, theta0, inv_len, rim, prm, out):
    """The observation of state ``s`` into ``out`` (float32, ``4 n + 5``); layout in EuplotesEnv."""
    bx, by, px, py, fx, fy, md = 3, 3 + n, 3 + 2 * n, 3 + 3 * n, 3 + 4 * n, 3 + 5 * n, 3 + 6 * n
    th = s[physics.THETA]
    c = math.cos(th)
    sn = math.sin(th)
    cx = s[physics.CX]
    cy = s[physics.CY]
    sfx = 0.0
    sfy = 0.0
    tau = 0.0
    for i in range(n):
        m = s[md + i]
        out[i] = m
        if m == 0.0:
            ex = s[px + i] - s[bx + i]
            ey = s[py + i] - s[by + i]
            out[n + i] = (c * ex + sn * ey) * inv_len
            out[2 * n + i] = (c * ey - sn * ex) * inv_len
        else:
            out[n + i] = 0.0
            out[2 * n + i] = 0.0
        out[3 * n + 2 + i] = 1.0 if i == prev else 0.0
        fxi = s[fx + i]
        fyi = s[fy + i]
        sfx += fxi
        sfy += fyi
        tau += (s[bx + i] - cx) * fyi - (s[by + i] - cy) * fxi
    out[3 * n] = math.cos(th - theta0)
    out[3 * n + 1] = math.sin(th - theta0)
    dx = sfx / prm[PRM_ETA]
    dy = sfy / prm[PRM_ETA]
    out[4 * n + 2] = (c * dx + sn * dy) * inv_len
    out[4 * n + 3] = (c * dy - sn * dx) * inv_len
    out[4 * n + 4] = tau / prm[PRM_ETA_ROT] * rim * inv_len


@njit(cache=True)
def _mask_into(s, n, prev, min_attached, no_repeat, noop, out):
    """Action mask (int8) into ``out``; returns the number of legal toggles (the no-op not counted)."""
    legal = np.empty(n, np.bool_)
    count = physics.legal_into(s, n, prev, min_attached, no_repeat, legal)
    for i in range(n):
        out[i] = 1 if legal[i] else 0
    if noop:
        out[n] = 1
    return count


@njit(cache=True)
def _step_rows(states, actions, us, prm, prev, theta0, ux, uy, min_attached, no_repeat, noop, penalty,
               inv_len, rim, obs, masks, rewards, broken, n_legal):
    """Step every row b of ``states`` with action ``actions[b]`` (``n`` = no-op) and observe it.

    Writes the observation, the mask of the next state, the reward (displacement along
    ``(ux, uy)``, minus ``penalty`` when the step broke a gait rule), whether the action was
    forbidden by the mask, and the number of legal toggles in the next state. ``prev`` (the 0-based
    previous leg, -1 none) is updated in place.
    """
    n = physics.n_cirri_of(states.shape[1])
    md = 3 + 6 * n
    legal = np.empty(n, np.bool_)
    for b in range(states.shape[0]):
        s = states[b]
        a = actions[b]
        leg = a if a < n else -1
        physics.legal_into(s, n, prev[b], min_attached, no_repeat, legal)
        forbidden = leg >= 0 and not legal[leg]
        x0 = s[physics.CX]
        y0 = s[physics.CY]
        physics.step_inplace(s, leg, us[b], prm)
        r = (s[physics.CX] - x0) * ux[b] + (s[physics.CY] - y0) * uy[b]
        if penalty != 0.0:
            attached = 0
            for i in range(n):
                if s[md + i] == 0.0:
                    attached += 1
            if attached < min_attached or (no_repeat and leg >= 0 and leg == prev[b]):
                r -= penalty
        rewards[b] = r
        broken[b] = forbidden
        prev[b] = leg
        _observe_into(s, n, leg, theta0[b], inv_len, rim, prm, obs[b])
        n_legal[b] = _mask_into(s, n, leg, min_attached, no_repeat, noop, masks[b])


@njit(cache=True)
def _observe_rows(states, prev, theta0, prm, min_attached, no_repeat, noop, inv_len, rim, obs, masks, n_legal):
    n = physics.n_cirri_of(states.shape[1])
    for b in range(states.shape[0]):
        _observe_into(states[b], n, prev[b], theta0[b], inv_len, rim, prm, obs[b])
        n_legal[b] = _mask_into(states[b], n, prev[b], min_attached, no_repeat, noop, masks[b])


# -- shared set-up ---------------------------------------------------------------------------------

class _Core:
    """What both environments share: the model, the spaces and the start-state sampler."""

    def __init__(self, geometry, params, rules, noop, reward, penalty, max_episode_steps):
        if geometry is not None and not isinstance(geometry, Geometry):
            raise WalkerInputError(f"geometry must be a walker Geometry, not {type(geometry).__name__}")
        self.geometry = geometry or default_geometry()
        self.params = params if params is not None else WalkerParams()
        if isinstance(self.params, dict):
            self.params = WalkerParams(**self.params)
        self.rules = rules if rules is not None else GaitRules()
        if isinstance(self.rules, dict):
            self.rules = GaitRules(**self.rules)
        if reward not in REWARD_AXES:
            raise WalkerInputError(f"reward must be one of {', '.join(REWARD_AXES)}, not {reward!r}")
        try:
            penalty = float(penalty)
        except (TypeError, ValueError):
            raise WalkerInputError(f"penalty must be a number, not {penalty!r}") from None
        if not math.isfinite(penalty) or penalty < 0:
            raise WalkerInputError(f"penalty must be a finite number >= 0, not {penalty}")
        if max_episode_steps is not None and (int(max_episode_steps) != max_episode_steps or max_episode_steps < 1):
            raise WalkerInputError(f"max_episode_steps must be a positive integer or None, not {max_episode_steps!r}")
        self.noop = bool(noop)
        self.reward = reward
        self.penalty = penalty
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.n = n = self.geometry.n_cirri
        self.prm = self.params.kernel_vector(self.geometry.span)
        self.initial = physics.initial_state(self.geometry.bases)
        length = self.params.detachment_length
        self.length_unit = length if length > 0 else 1.0
        self.inv_len = 1.0 / self.length_unit
        self.rim = 0.5 * self.geometry.span
        self.n_actions = n + 1 if self.noop else n
        self.obs_dim = 4 * n + 5
        low = np.full(self.obs_dim, -_BIG, np.float32)
        high = np.full(self.obs_dim, _BIG, np.float32)
        low[:n], high[:n] = 0.0, 1.0                       # modes
        low[3 * n:3 * n + 2], high[3 * n:3 * n + 2] = -1.0, 1.0  # cos, sin
        low[3 * n + 2:4 * n + 2], high[3 * n + 2:4 * n + 2] = 0.0, 1.0  # previous command
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self.n_actions)
        self.min_attached = int(self.rules.min_attached)
        self.no_repeat = bool(self.rules.no_repeat)

    # -- start states ------------------------------------------------------------------------------
    def random_modes(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform over the mode vectors that leave at least ``min_attached`` cirri attached."""
        need = min(self.min_attached, self.n)
        while True:
            modes = rng.integers(0, 2, self.n)
            if self.n - int(modes.sum()) >= need:
                return modes.astype(np.float64)

    def start_state(self, rng, random_modes=False, random_heading=False, state=None) -> np.ndarray:
        """A start state: the standard one, or with random modes and/or heading (cell at rest)."""
        n, o = self.n, physics.offsets(self.n)
        if state is not None:
            s = np.array(state, dtype=np.float64)
            if s.shape != self.initial.shape or not np.isfinite(s).all():
                raise WalkerInputError(f"options['state'] must be a finite state vector of length "
                                       f"{self.initial.shape[0]}")
            return s
        s = self.initial.copy()
        if random_modes:
            s[o["MODE"]:o["MODE"] + n] = self.random_modes(rng)
        if random_heading is not False and random_heading is not None:
            limit = math.pi if random_heading is True else float(random_heading)
            if not math.isfinite(limit) or limit < 0:
                raise WalkerInputError(f"options['random_heading'] must be True, False or an angle >= 0, "
                                       f"not {random_heading!r}")
            theta = float(rng.uniform(-limit, limit)) if limit > 0 else 0.0
            c, sn = math.cos(theta), math.sin(theta)
            ux = s[o["BASE_X"]:o["BASE_X"] + n] - s[physics.CX]
            uy = s[o["BASE_Y"]:o["BASE_Y"] + n] - s[physics.CY]
            bx = s[physics.CX] + c * ux - sn * uy
            by = s[physics.CY] + sn * ux + c * uy
            s[o["BASE_X"]:o["BASE_X"] + n] = bx
            s[o["BASE_Y"]:o["BASE_Y"] + n] = by
            s[o["TIP_X"]:o["TIP_X"] + n] = bx
            s[o["TIP_Y"]:o["TIP_Y"] + n] = by
            s[physics.THETA] = theta
        return s

    def draws(self, rng, size) -> np.ndarray:
        """Uniforms for the toggles (zeros, and no draw, when every toggle succeeds)."""
        if self.prm[PRM_P_SWITCH] >= 1.0:
            return np.zeros(size)
        return rng.random(size)


def _option(options: dict | None, key: str, default, i: int | None = None):
    value = (options or {}).get(key, default)
    if key == "state" and value is not None and i is not None:
        arr = np.asarray(value, dtype=np.float64)
        return arr[i] if arr.ndim == 2 else arr
    if i is not None and isinstance(value, (list, tuple, np.ndarray)):
        value = value[i]
        if isinstance(value, np.generic):
            value = value.item()
    return value


_KNOWN_OPTIONS = {"random_modes", "random_heading", "state", "previous_leg", "reset_mask"}


def _check_options(options):
    if options is None:
        return
    if not isinstance(options, dict):
        raise WalkerInputError(f"reset options must be a dict, not {type(options).__name__}")
    unknown = set(options) - _KNOWN_OPTIONS
    if unknown:
        raise WalkerInputError(f"unknown reset option(s): {', '.join(sorted(unknown))} "
                               f"(known: {', '.join(sorted(_KNOWN_OPTIONS))})")


def _previous(value, n) -> int:
    """1-based previous leg (None/0 = none) -> 0-based (-1 = none)."""
    if value is None or value == 0:
        return -1
    if int(value) != value or not 1 <= value <= n:
        raise WalkerInputError(f"options['previous_leg'] must be a leg 1..{n} or 0/None, not {value!r}")
    return int(value) - 1


# -- per-walker buffers shared by both environments ---------------------------------------------------

class _Walkers:
    """The buffers of B walkers (states, previous commands, reward axes, observations, masks, ...)
    and the kernel calls that reset, step and observe any subset of them in place."""

    def __init__(self, core: _Core, B: int):
        self.core = core
        self.states = np.tile(core.initial, (B, 1))
        self.prev = np.full(B, -1, np.int64)
        self.theta0 = np.zeros(B)
        self.ux = np.ones(B)
        self.uy = np.zeros(B)
        self.start = np.tile(core.initial[:2], (B, 1))
        self.obs = np.zeros((B, core.obs_dim), np.float32)
        self.mask = np.zeros((B, core.n_actions), np.int8)
        self.rew = np.zeros(B)
        self.broken = np.zeros(B, np.bool_)
        self.n_legal = np.zeros(B, np.int64)
        self.t = np.zeros(B, np.int64)

    def reset_rows(self, rows, rng, options, per_row: bool = True) -> None:
        """Restart ``rows`` from (random) start states drawn from ``rng``, then observe them.

        ``per_row``: an option may hold one value per walker (vector env) or one value (single env).
        """
        core = self.core
        for i in rows:
            k = i if per_row else None
            s = core.start_state(rng, bool(_option(options, "random_modes", False, k)),
                                 _option(options, "random_heading", False, k), _option(options, "state", None, k))
            self.states[i] = s
            self.prev[i] = _previous(_option(options, "previous_leg", None, k), core.n)
            theta0 = float(s[physics.THETA]) if core.reward == "heading" else 0.0
            self.theta0[i] = theta0
            self.ux[i], self.uy[i] = math.cos(theta0), math.sin(theta0)
            self.start[i] = s[:2]
            self.t[i] = 0
            self.broken[i] = False
        idx = np.asarray(rows, dtype=np.int64)
        if idx.size == 0:
            return
        obs, mask, n_legal = self.obs[idx], self.mask[idx], self.n_legal[idx]
        _observe_rows(self.states[idx], self.prev[idx], self.theta0[idx], core.prm, core.min_attached,
                      core.no_repeat, core.noop, core.inv_len, core.rim, obs, mask, n_legal)
        self.obs[idx], self.mask[idx], self.n_legal[idx] = obs, mask, n_legal

    def step_rows(self, actions, rng, rows=None) -> None:
        """Step every walker (``rows=None``) or only ``rows`` with ``actions`` (one per stepped walker)."""
        core = self.core
        if rows is None:
            _step_rows(self.states, actions, core.draws(rng, len(actions)), core.prm, self.prev, self.theta0,
                       self.ux, self.uy, core.min_attached, core.no_repeat, core.noop, core.penalty, core.inv_len,
                       core.rim, self.obs, self.mask, self.rew, self.broken, self.n_legal)
            self.t += 1
            return
        sub = [self.states[rows], self.prev[rows], self.obs[rows], self.mask[rows], self.rew[rows],
               self.broken[rows], self.n_legal[rows]]
        _step_rows(sub[0], actions, core.draws(rng, len(rows)), core.prm, sub[1], self.theta0[rows],
                   self.ux[rows], self.uy[rows], core.min_attached, core.no_repeat, core.noop, core.penalty,
                   core.inv_len, core.rim, sub[2], sub[3], sub[4], sub[5], sub[6])
        (self.states[rows], self.prev[rows], self.obs[rows], self.mask[rows], self.rew[rows], self.broken[rows],
         self.n_legal[rows]) = sub
        self.t[rows] += 1

    def distance(self) -> np.ndarray:
        """Displacement of every walker along its reward direction since its reset."""
        return (self.states[:, 0] - self.start[:, 0]) * self.ux + (self.states[:, 1] - self.start[:, 1]) * self.uy

    def terminated(self) -> np.ndarray:
        core = self.core
        return (self.n_legal == 0) & (not core.noop) & (core.penalty == 0.0)

    _SAVED = ("states", "prev", "theta0", "start", "t", "obs", "mask", "n_legal", "broken")

    def get_state(self) -> dict:
        return {name: getattr(self, name).copy() for name in self._SAVED}

    def set_state(self, state: dict) -> None:
        for name in self._SAVED:
            getattr(self, name)[:] = state[name]
        self.ux[:], self.uy[:] = np.cos(self.theta0), np.sin(self.theta0)


# -- the single environment --------------------------------------------------------------------------

class EuplotesEnv(gym.Env):
    """Command the cirri of *Euplotes eurystomus* (Larson's cirrus walker) to carry the cell along x.

    ## Description

    The cell stands on N leg-like cirri (Larson's 14-cirrus layout by default), each attached to
    the substrate (mode 0) or free and pushing along the heading (mode 1). Every step the agent
    may toggle one cirrus; the cell moves by the forces of the previous step, so a command moves
    the cell only **two steps later** (the model is in ``SPEC.md``; the physics is
    :func:`walker.physics.step_inplace`, exact to Larson's MATLAB code).

    ## Action space

    ``Discrete(N)``: action ``k`` toggles cirrus ``k`` (leg ``k + 1``). With ``noop=True``,
    ``Discrete(N + 1)`` and action ``N`` commands nothing.

    ## Observation space

    A ``Box(4 N + 5,)`` of float32 that is the whole state of the model up to the cell's position
    (which the dynamics do not depend on), so the process is Markov:

    ===================  ======  ==========================================================
    index                 size   content
    ===================  ======  ==========================================================
    ``0 .. N-1``          N      mode of each cirrus (0 attached, 1 moving)
    ``N .. 2N-1``         N      stretch ``p_i - b_i`` of each attached cirrus along the cell's
                                 heading (cell frame), divided by ``detachment_length``; 0 if moving
    ``2N .. 3N-1``        N      the same, across the heading
    ``3N, 3N+1``          2      ``cos``, ``sin`` of the heading relative to the reward direction
    ``3N+2 .. 4N+1``      N      previous command, one-hot (all 0 at the start / after a no-op)
    ``4N+2, 4N+3``        2      pending motion: the displacement the next step will make (it is
                                 already fixed by the forces of this step), cell frame, divided
                                 by ``detachment_length``
    ``4N+4``              1      pending rotation, as arc length at half the layout's span,
                                 divided by ``detachment_length``
    ===================  ======  ==========================================================

    The pending motion carries the force of a cirrus commanded in the last step, which its new
    mode and stretch no longer show (the two-step lag); with it the observation is Markov.

    ## Rewards

    The step's displacement of the cell centre along x (``reward="x"``, the default; a gait's
    return is its distance ``x(T) - x(0)``), or along the heading the episode started with
    (``reward="heading"``). With ``penalty > 0`` (the study's DQN used 5): ``penalty`` is
    subtracted from every step that ends with fewer than ``rules.min_attached`` cirri attached or
    that repeats the previous leg while ``rules.no_repeat`` holds.

    ## Gait rules and action mask

    ``info["action_mask"]`` (int8, one entry per action) marks the commands the gait rules allow
    in the current state: at least ``rules.min_attached`` cirri attached after the command and
    no leg twice in a row (the no-op is always allowed). Masking is the agent's job: a forbidden
    action is still executed (the simulator never refuses a command) and flagged in
    ``info["rule_broken"]``. Use ``penalty`` to train the study's way, without masks.

    ## Starting state

    The standard start (SPEC): all cirri attached and unstretched, heading 0, centre at the
    layout's centroid. ``reset(options=...)`` can randomise it:

    * ``random_modes=True``: the modes are drawn uniformly among those with at least
      ``min_attached`` cirri attached (the cell at rest: no stretch, no pending force);
    * ``random_heading=True`` (uniform in [-pi, pi)) or an angle ``a`` (uniform in [-a, a]);
    * ``state``: a whole state vector (layout in :mod:`walker.physics`); ``previous_leg``: the
      1-based leg commanded last (for the no-repeat rule).

    ``reset_options`` (an argument) holds default options for every reset, e.g.
    ``gymnasium.make("walker/Euplotes-v0", reset_options={"random_modes": True})``; those given
    to ``reset`` take precedence.

    ## Episode end

    Truncated after ``max_episode_steps`` steps (default 200; ``None``: never). Terminated when
    the gait rules leave no legal command (impossible for N >= 4 with the default rules; never
    with ``noop=True`` or ``penalty > 0``).

    ## Arguments

    * ``geometry``: a :class:`walker.geometry.Geometry` (default Larson's 14 cirri).
    * ``params``: :class:`walker.params.WalkerParams` (or a dict of its fields).
    * ``rules``: :class:`walker.gait.GaitRules` (or a dict); default at least 3 attached, no repeat.
    * ``noop``: add the no-op action.
    * ``reward``: ``"x"`` or ``"heading"``.
    * ``penalty``: the study's penalty mode (0 = off).
    * ``max_episode_steps``: episode length.
    * ``reset_options``: default options of ``reset`` (vector envs: also of their autoresets).
    * ``render_mode``: ``None`` or ``"rgb_array"`` (a frame of :func:`walker.render.render_rgb`).

    ## Info

    ``action_mask``, ``rule_broken`` (the action taken was forbidden), ``gait_state`` (bitmask, leg 1
    most significant), ``distance`` (displacement along the reward direction since reset),
    ``step``.

    ## Example

    >>> import gymnasium, numpy as np, walker
    >>> env = gymnasium.make("walker/Euplotes-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((61,), Discrete(14))
    >>> for leg in (12, 3, 2):
    ...     obs, reward, terminated, truncated, info = env.step(leg - 1)
    >>> round(info["distance"], 6)
    0.05
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, geometry: Geometry | None = None, params: WalkerParams | None = None,
                 rules: GaitRules | None = None, *, noop: bool = False, reward: str = "x", penalty: float = 0.0,
                 max_episode_steps: int | None = 200, reset_options: dict | None = None,
                 render_mode: str | None = None, render_size: tuple[int, int] = (480, 360)):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise WalkerInputError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.core = core = _Core(geometry, params, rules, noop, reward, penalty, max_episode_steps)
        _check_options(reset_options)
        self.reset_options = dict(reset_options or {})
        self.observation_space = core.observation_space
        self.action_space = core.action_space
        self.render_mode = render_mode
        self.render_size = tuple(render_size)
        self._w = _Walkers(core, 1)
        self._actions = np.zeros(1, np.int64)
        self._trail: list = []
        self._last_leg = None
        self._has_reset = False

    # -- views -------------------------------------------------------------------------------------
    @property
    def geometry(self) -> Geometry:
        return self.core.geometry

    @property
    def state(self) -> np.ndarray:
        """The physical state vector (a view; layout in :mod:`walker.physics`)."""
        return self._w.states[0]

    @property
    def previous_leg(self) -> int | None:
        """1-based leg commanded last (``None``: none or a no-op)."""
        return int(self._w.prev[0]) + 1 if self._w.prev[0] >= 0 else None

    def action_mask(self) -> np.ndarray:
        return self._w.mask[0].copy()

    def _info(self) -> dict:
        w = self._w
        return {"action_mask": w.mask[0].copy(), "rule_broken": bool(w.broken[0]),
                "gait_state": int(physics.gait_state_of(w.states[0])), "distance": float(w.distance()[0]),
                "step": int(w.t[0])}

    # -- API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        _check_options(options)
        options = {**self.reset_options, **(options or {})}
        self._w.reset_rows([0], self.np_random, options, per_row=False)
        self._last_leg = None
        self._trail = [self._w.start[0].copy()] if self.render_mode is not None else []
        self._has_reset = True
        return self._w.obs[0].copy(), self._info()

    def step(self, action):
        if not self._has_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        core = self.core
        a = int(action)
        if not 0 <= a < core.n_actions:
            raise WalkerInputError(f"action {action!r} is outside Discrete({core.n_actions})")
        self._actions[0] = a
        w = self._w
        w.step_rows(self._actions, self.np_random)
        self._last_leg = a + 1 if a < core.n else None
        if self.render_mode is not None:
            self._trail.append(w.states[0, :2].copy())
        terminated = bool(w.terminated()[0])
        truncated = core.max_episode_steps is not None and w.t[0] >= core.max_episode_steps
        return w.obs[0].copy(), float(w.rew[0]), terminated, bool(truncated), self._info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        from walker.render import render_rgb

        s = self._w.states[0]
        trail = np.array(self._trail) if self._trail else None
        return render_rgb(s, self.core.geometry, trail=trail, step=int(self._w.t[0]),
                          distance=float(s[0] - self._w.start[0, 0]), size=self.render_size, leg=self._last_leg)


# -- the batched vector environment -------------------------------------------------------------------

class EuplotesVectorEnv(VectorEnv):
    """``num_envs`` walkers stepped together by one compiled kernel (``walker/Euplotes-v0`` batched).

    Same spaces, rewards, masks and options as :class:`EuplotesEnv` (arguments alike, plus
    ``num_envs`` and ``autoreset_mode``), without rendering. ``reset(options=...)`` takes each
    option either as one value for all walkers or as a sequence with one value per walker, and
    ``reset_mask`` (bool per walker) resets only some of them.

    Infos: ``action_mask`` (num_envs, n_actions) int8, ``rule_broken``, ``gait_state``, ``distance``,
    ``step`` (with Gymnasium's ``_key`` masks). Autoreset: Gymnasium's default ``NEXT_STEP`` (the
    step after an episode ends resets that walker, ignoring its action, with reward 0) or
    ``SAME_STEP`` (reset at once; ``info["final_obs"]`` and ``info["final_info"]`` hold the last
    observation and info). Autoresets use ``reset_options``. Reproducible from
    ``reset(seed=...)``: one generator drives every walker's random start.

    >>> import gymnasium, walker
    >>> envs = gymnasium.make_vec("walker/Euplotes-v0", num_envs=4)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["action_mask"].shape
    ((4, 61), (4, 14))
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, geometry: Geometry | None = None, params: WalkerParams | None = None,
                 rules: GaitRules | None = None, *, noop: bool = False, reward: str = "x", penalty: float = 0.0,
                 max_episode_steps: int | None = 200, reset_options: dict | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None):
        if int(num_envs) != num_envs or num_envs < 1:
            raise WalkerInputError(f"num_envs must be a positive integer, not {num_envs!r}")
        if render_mode is not None:
            raise WalkerInputError("EuplotesVectorEnv does not render; use EuplotesEnv or vectorization_mode='sync'")
        mode = AutoresetMode(autoreset_mode) if not isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise WalkerInputError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, not {mode}")
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.core = core = _Core(geometry, params, rules, noop, reward, penalty, max_episode_steps)
        _check_options(reset_options)
        self.reset_options = dict(reset_options or {})
        self.num_envs = B = int(num_envs)
        self.render_mode = None
        self.single_observation_space = core.observation_space
        self.single_action_space = core.action_space
        self.observation_space = gym.vector.utils.batch_space(core.observation_space, B)
        self.action_space = gym.vector.utils.batch_space(core.action_space, B)
        self._w = _Walkers(core, B)
        self.states = self._w.states  # the (num_envs, S) state vectors, a view
        self._done = np.zeros(B, np.bool_)
        self._has_reset = False

    # -- helpers -----------------------------------------------------------------------------------
    def _reset_rows(self, rows, options) -> None:
        self._w.reset_rows(rows, self.np_random, options)
        self._done[rows] = False

    def _infos(self) -> dict:
        B, w = self.num_envs, self._w
        on = np.ones(B, np.bool_)
        gs = np.array([physics.gait_state_of(s) for s in w.states], dtype=np.int64) if self.core.n <= 62 \
            else np.zeros(B, np.int64)
        return {"action_mask": w.mask.copy(), "_action_mask": on.copy(), "rule_broken": w.broken.copy(),
                "_rule_broken": on.copy(), "gait_state": gs, "_gait_state": on.copy(), "distance": w.distance(),
                "_distance": on.copy(), "step": w.t.copy(), "_step": on.copy()}

    # -- API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        _check_options(options)
        options = {**self.reset_options, **(options or {})}
        mask = _option(options, "reset_mask", None)
        rows = range(self.num_envs) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool)).tolist()
        if mask is not None and len(np.asarray(mask)) != self.num_envs:
            raise WalkerInputError(f"options['reset_mask'] needs {self.num_envs} entries")
        self._reset_rows(list(rows), options)
        self._has_reset = True
        return self._w.obs.copy(), self._infos()

    def step(self, actions):
        if not self._has_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        core = self.core
        acts = np.asarray(actions)
        if acts.shape != (self.num_envs,) or not np.issubdtype(acts.dtype, np.integer):
            acts = np.asarray(actions, dtype=np.float64).reshape(-1)
            if acts.shape != (self.num_envs,) or not np.array_equal(acts, np.round(acts)):
                raise WalkerInputError(f"actions must be {self.num_envs} integers")
        acts = acts.astype(np.int64)
        if ((acts < 0) | (acts >= core.n_actions)).any():
            raise WalkerInputError(f"actions must lie in 0..{core.n_actions - 1}")
        same_step = self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
        resetting = np.flatnonzero(self._done) if not same_step else np.zeros(0, np.int64)
        w = self._w
        if resetting.size:  # NEXT_STEP: these walkers restart now; their actions are ignored
            keep = np.flatnonzero(~self._done)
            self._reset_rows(resetting.tolist(), self.reset_options)
            w.rew[resetting] = 0.0
            if keep.size:
                w.step_rows(acts[keep], self.np_random, keep)
        else:
            w.step_rows(acts, self.np_random)
        terminated = w.terminated()
        if core.max_episode_steps is not None:
            truncated = (w.t >= core.max_episode_steps) & ~terminated
        else:
            truncated = np.zeros(self.num_envs, np.bool_)
        if resetting.size:
            terminated[resetting] = False
            truncated[resetting] = False
        rewards = w.rew.copy()
        done = terminated | truncated
        infos = self._infos()
        obs = w.obs.copy()
        if same_step and done.any():
            rows = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info: dict[str, Any] = {}
            for i in rows:
                final_obs[i] = obs[i].copy()
            for key, value in infos.items():
                if not key.startswith("_"):
                    final_info[key] = value.copy()
                    final_info["_" + key] = done.copy()
            self._reset_rows(rows.tolist(), self.reset_options)
            obs = w.obs.copy()
            infos = self._infos()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        else:
            self._done = done
        return obs, rewards, terminated, truncated, infos

    # -- state for checkpoints -------------------------------------------------------------------------
    def get_state(self) -> dict:
        """Everything needed to continue exactly from here (states, counters, generator)."""
        return {**self._w.get_state(), "done": self._done.copy(), "rng": self.np_random.bit_generator.state,
                "has_reset": self._has_reset}

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned."""
        self._w.set_state(state)
        self._done[:] = state["done"]
        self.np_random.bit_generator.state = state["rng"]
        self._has_reset = bool(state["has_reset"])
