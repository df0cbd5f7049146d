"""What both walker environments share: the checked model set-up, the spaces, reset options and the
per-walker buffers that the kernels of :mod:`walker.env.kernels` step in place."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from walker import layout
from walker.physics import NO_LEG
from walker.env import kernels
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import BASE_X, BASE_Y, CX, CY, MODE, OBS_HEADING, OBS_MODES, OBS_PREVIOUS, THETA, TIP_X, TIP_Y
from walker.model import toggle_uniforms
from walker.params import WalkerParams

REWARD_AXES = ("x", "heading")
ILLEGAL_MODES = ("refuse", "execute")  # what an action the gait rules forbid does (EuplotesEnv manual)
REFUSAL_PENALTY = 1.0  # above what all 14 cirri pushing move the default cell in a step (14 * 1 / 20 = 0.7)
_BIG = float(np.finfo(np.float32).max)


# -- shared set-up ---------------------------------------------------------------------------------

class EnvCore:
    """What both environments share: the checked arguments, the model, the spaces and the start states."""

    def __init__(self, geometry, params, rules, noop, reward, penalty, max_episode_steps, illegal=None,
                 refusal_penalty=REFUSAL_PENALTY):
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
        penalty = _non_negative("penalty", penalty)
        refusal_penalty = _non_negative("refusal_penalty", refusal_penalty)
        if illegal is None:  # the study's penalty mode executes every command; otherwise refuse
            illegal = "execute" if penalty > 0 else "refuse"
        if illegal not in ILLEGAL_MODES:
            raise WalkerInputError(f"illegal must be one of {', '.join(ILLEGAL_MODES)}, not {illegal!r}")
        if max_episode_steps is not None and (int(max_episode_steps) != max_episode_steps or max_episode_steps < 1):
            raise WalkerInputError(f"max_episode_steps must be a positive integer or None, not {max_episode_steps!r}")
        self.noop = bool(noop)
        self.reward = reward
        self.penalty = penalty
        self.illegal = illegal
        self.refuse = illegal == "refuse"
        self.refusal_penalty = refusal_penalty
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.n = n = self.geometry.n_cirri
        self.prm = self.params.kernel_vector(self.geometry.span)
        self.initial = layout.initial_state(self.geometry.bases)
        length = self.params.detachment_length
        self.length_unit = length if length > 0 else 1.0
        self.inv_len = 1.0 / self.length_unit
        self.rim = 0.5 * self.geometry.span
        self.n_actions = n + 1 if self.noop else n
        self.obs_dim = layout.observation_size(n)
        low = np.full(self.obs_dim, -_BIG, np.float32)  # stretches and pending motion: unbounded
        high = np.full(self.obs_dim, _BIG, np.float32)
        for field, (lo, hi) in ((OBS_MODES, (0.0, 1.0)), (OBS_HEADING, (-1.0, 1.0)), (OBS_PREVIOUS, (0.0, 1.0))):
            low[layout.obs_slice(field, n)], high[layout.obs_slice(field, n)] = lo, hi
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
        n = self.n
        if state is not None:
            s = np.array(state, dtype=np.float64)
            if s.shape != self.initial.shape or not np.isfinite(s).all():
                raise WalkerInputError(f"options['state'] must be a finite state vector of length "
                                       f"{self.initial.shape[0]}")
            return s
        s = self.initial.copy()
        if random_modes:
            layout.block(s, MODE, n)[:] = self.random_modes(rng)
        if random_heading is not False and random_heading is not None:
            limit = math.pi if random_heading is True else float(random_heading)
            if not math.isfinite(limit) or limit < 0:
                raise WalkerInputError(f"options['random_heading'] must be True, False or an angle >= 0, "
                                       f"not {random_heading!r}")
            theta = float(rng.uniform(-limit, limit)) if limit > 0 else 0.0
            c, sn = math.cos(theta), math.sin(theta)
            ux = layout.block(s, BASE_X, n) - s[CX]
            uy = layout.block(s, BASE_Y, n) - s[CY]
            bx = s[CX] + c * ux - sn * uy
            by = s[CY] + sn * ux + c * uy
            for which, value in ((BASE_X, bx), (BASE_Y, by), (TIP_X, bx), (TIP_Y, by)):
                layout.block(s, which, n)[:] = value
            s[THETA] = theta
        return s

    def draws(self, rng, size) -> np.ndarray:
        """Uniforms for the toggles (zeros, and no draw, when every toggle succeeds)."""
        return toggle_uniforms(rng, self.params.p_switch, size)


def _non_negative(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise WalkerInputError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(value) or value < 0:
        raise WalkerInputError(f"{name} must be a finite number >= 0, not {value}")
    return value


def option(options: dict | None, key: str, default, i: int | None = None):
    """Reset option ``key``; with ``i``, walker i's value when the option holds one per walker."""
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


def check_options(options):
    """Refuse reset options that are not a dict or have unknown keys."""
    if options is None:
        return
    if not isinstance(options, dict):
        raise WalkerInputError(f"reset options must be a dict, not {type(options).__name__}")
    unknown = set(options) - _KNOWN_OPTIONS
    if unknown:
        raise WalkerInputError(f"unknown reset option(s): {', '.join(sorted(unknown))} "
                               f"(known: {', '.join(sorted(_KNOWN_OPTIONS))})")


def previous_leg_option(value, n) -> int:
    """1-based previous leg (None/0 = none) -> 0-based (``NO_LEG`` = none)."""
    if value is None or value == 0:
        return NO_LEG
    if int(value) != value or not 1 <= value <= n:
        raise WalkerInputError(f"options['previous_leg'] must be a leg 1..{n} or 0/None, not {value!r}")
    return int(value) - 1


# -- per-walker buffers shared by both environments ---------------------------------------------------

class WalkerBuffers:
    """The buffers of B walkers (states, previous commands, reward axes, observations, masks, ...)
    and the kernel calls that reset, step and observe any subset of them in place."""

    def __init__(self, core: EnvCore, B: int):
        self.core = core
        self.states = np.tile(core.initial, (B, 1))
        self.prev = np.full(B, NO_LEG, np.int64)  # 0-based leg commanded last
        self.theta0 = np.zeros(B)
        self.ux = np.ones(B)
        self.uy = np.zeros(B)
        self.start = np.tile(core.initial[[CX, CY]], (B, 1))  # centre at the last reset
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
            s = core.start_state(rng, bool(option(options, "random_modes", False, k)),
                                 option(options, "random_heading", False, k), option(options, "state", None, k))
            self.states[i] = s
            self.prev[i] = previous_leg_option(option(options, "previous_leg", None, k), core.n)
            theta0 = float(s[THETA]) if core.reward == "heading" else 0.0
            self.theta0[i] = theta0
            self.ux[i], self.uy[i] = math.cos(theta0), math.sin(theta0)
            self.start[i] = s[[CX, CY]]
            self.t[i] = 0
            self.broken[i] = False
        idx = np.asarray(rows, dtype=np.int64)
        if idx.size == 0:
            return
        obs, mask, n_legal = self.obs[idx], self.mask[idx], self.n_legal[idx]
        kernels.observe_rows(self.states[idx], self.prev[idx], self.theta0[idx], core.prm, core.min_attached,
                             core.no_repeat, core.noop, core.inv_len, core.rim, obs, mask, n_legal)
        self.obs[idx], self.mask[idx], self.n_legal[idx] = obs, mask, n_legal

    def step_rows(self, actions, rng, rows=None) -> None:
        """Step every walker (``rows=None``) or only ``rows`` with ``actions`` (one per stepped walker)."""
        core = self.core
        if rows is None:
            kernels.step_rows(self.states, actions, core.draws(rng, len(actions)), core.prm, self.prev,
                              self.theta0, self.ux, self.uy, core.min_attached, core.no_repeat, core.noop,
                              core.penalty, core.refuse, core.refusal_penalty, core.inv_len, core.rim, self.obs,
                              self.mask, self.rew, self.broken, self.n_legal)
            self.t += 1
            return
        sub = [self.states[rows], self.prev[rows], self.obs[rows], self.mask[rows], self.rew[rows],
               self.broken[rows], self.n_legal[rows]]
        kernels.step_rows(sub[0], actions, core.draws(rng, len(rows)), core.prm, sub[1], self.theta0[rows],
                          self.ux[rows], self.uy[rows], core.min_attached, core.no_repeat, core.noop, core.penalty,
                          core.refuse, core.refusal_penalty, core.inv_len, core.rim, sub[2], sub[3], sub[4], sub[5],
                          sub[6])
        (self.states[rows], self.prev[rows], self.obs[rows], self.mask[rows], self.rew[rows], self.broken[rows],
         self.n_legal[rows]) = sub
        self.t[rows] += 1

    def distance(self) -> np.ndarray:
        """Displacement of every walker along its reward direction since its reset."""
        return (self.states[:, CX] - self.start[:, CX]) * self.ux + (self.states[:, CY] - self.start[:, CY]) * self.uy

    def refused(self) -> np.ndarray:
        """Whether each walker's last command was refused (forbidden, with ``illegal="refuse"``)."""
        return self.broken & self.core.refuse

    def terminated(self) -> np.ndarray:
        """A dead end (no legal toggle, no no-op) ends the episode, except in the study's executing
        penalty mode, where play goes on and every step is charged."""
        core = self.core
        return (self.n_legal == 0) & (not core.noop) & (core.refuse or core.penalty == 0.0)

    _SAVED = ("states", "prev", "theta0", "start", "t", "obs", "mask", "n_legal", "broken")

    def get_state(self) -> dict:
        return {name: getattr(self, name).copy() for name in self._SAVED}

    def set_state(self, state: dict) -> None:
        for name in self._SAVED:
            getattr(self, name)[:] = state[name]
        self.ux[:], self.uy[:] = np.cos(self.theta0), np.sin(self.theta0)

