"""What the single and the vector environment share: the checked model set-up, the action space
(the one place where the cap on legs per command chooses a shape), the reset options and the
per-walker buffers that the kernels of :mod:`walker.env.kernels` step in place."""

from __future__ import annotations

import math
import operator

import numpy as np
from gymnasium import spaces

from walker import layout
from walker.commands import legs_mask
from walker.env import kernels
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import BASE_X, BASE_Y, CX, CY, MODE, OBS_HEADING, OBS_MODES, OBS_PREVIOUS, THETA, TIP_X, TIP_Y
from walker.model import toggle_uniforms
from walker.params import WalkerParams

REWARD_AXES = ("x", "heading")
ILLEGAL_MODES = ("refuse", "execute", "project")  # what a command the gait rules forbid does (EuplotesEnv manual)
_ILLEGAL_CODES = {"refuse": kernels.REFUSE, "execute": kernels.EXECUTE, "project": kernels.PROJECT}
REFUSAL_PENALTY = 1.0  # above what all 14 cirri pushing move the default cell in a step (14 * 1 / 20 = 0.7)
_BIG = float(np.finfo(np.float32).max)


# -- commands <-> bits ---------------------------------------------------------------------------------

def bits_of(commands, n: int) -> np.ndarray:
    """Command bitmasks (...,) -> (..., N) 0/1 int8, leg i + 1 in column i (leg 1 first)."""
    shifts = np.arange(n - 1, -1, -1, dtype=np.int64)
    return ((np.asarray(commands, np.int64)[..., None] >> shifts) & 1).astype(np.int8)


def mask_of(bits) -> np.ndarray:
    """(..., N) 0/1 -> command bitmasks (...,) (leg 1 = most significant bit)."""
    bits = np.asarray(bits, np.int64)
    n = bits.shape[-1]
    return (bits << np.arange(n - 1, -1, -1, dtype=np.int64)).sum(axis=-1)


# -- the action spaces: the only place where max_legs chooses a shape ---------------------------------

class OneLegActions:
    """``Discrete(N)``, or ``Discrete(N + 1)`` when ``rules.allow_empty``: action ``k < N`` commands
    leg ``k + 1`` alone, action ``N`` the empty command. The mask has one entry per action."""

    def __init__(self, n: int, allow_empty: bool):
        self.n = n
        self.space = spaces.Discrete(n + int(allow_empty))
        self.mask_width = n + int(allow_empty)

    def commands(self, actions, batch: int, what: str = "actions") -> np.ndarray:
        """``batch`` actions -> command bitmasks (checked: one integer in range per walker)."""
        a = np.asarray(actions)
        if a.shape != (batch,) or not np.issubdtype(a.dtype, np.integer):
            try:
                f = np.asarray(actions, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                f = np.zeros(0)
            if f.shape != (batch,) or not np.array_equal(f, np.round(f)):
                raise WalkerInputError(f"{what}: need {batch} integer(s) of {self.space}")
            a = f
        a = a.astype(np.int64)
        if ((a < 0) | (a >= self.space.n)).any():
            raise WalkerInputError(f"{what} outside {self.space} (0..{self.space.n - 1})")
        legs = np.minimum(a, self.n - 1)
        return np.where(a < self.n, np.int64(1) << (self.n - 1 - legs), np.int64(0))

    def command(self, action, what: str = "action") -> int:
        """One action -> its command (the single env's step: no array work for a plain integer)."""
        try:
            a = operator.index(action)
        except TypeError:
            return int(self.commands(np.asarray(action)[None], 1, what)[0])
        if not 0 <= a < self.space.n:
            raise WalkerInputError(f"{what} outside {self.space} (0..{self.space.n - 1})")
        return 1 << (self.n - 1 - a) if a < self.n else 0

    def sb3_masks(self, mask: np.ndarray) -> np.ndarray:
        """The mask as sb3-contrib's ``MaskablePPO`` reads it: one bool per action."""
        return mask.astype(bool)


class LegSetActions:
    """``MultiBinary(N)``: ``action[i] = 1`` asks to toggle leg ``i + 1``; all zeros is the empty
    command. The mask has one entry per leg (it may be in some legal command)."""

    def __init__(self, n: int):
        self.n = n
        self.space = spaces.MultiBinary(n)
        self.mask_width = n

    def commands(self, actions, batch: int, what: str = "actions") -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (batch, self.n) or not np.isin(a, (0, 1)).all():
            raise WalkerInputError(f"{what}: need {batch} row(s) of {self.n} values 0 or 1 ({self.space})")
        return mask_of(a)

    def command(self, action, what: str = "action") -> int:
        return int(self.commands(np.asarray(action)[None], 1, what)[0])

    def sb3_masks(self, mask: np.ndarray) -> np.ndarray:
        """``MaskablePPO``'s layout for ``MultiBinary``: per leg, (leave it, toggle it) allowed; leaving
        is always allowed. The rules couple the legs, so this can only forbid what no legal command uses."""
        out = np.ones(mask.shape[:-1] + (self.n, 2), np.bool_)
        out[..., 1] = mask.astype(bool)
        return out.reshape(mask.shape[:-1] + (2 * self.n,))


def action_space_for(n: int, rules: GaitRules) -> OneLegActions | LegSetActions:
    """One leg per command: one action per leg (and the empty one); more: a set of legs."""
    return OneLegActions(n, rules.allow_empty) if rules.one_leg else LegSetActions(n)


# -- shared set-up ---------------------------------------------------------------------------------

class EnvCore:
    """What both environments share: the checked arguments, the model, the spaces and the start states."""

    def __init__(self, geometry, params, rules, reward, penalty, max_episode_steps, illegal=None,
                 refusal_penalty=REFUSAL_PENALTY, noop=None, max_legs=None):
        if geometry is not None and not isinstance(geometry, Geometry):
            raise WalkerInputError(f"geometry must be a walker Geometry, not {type(geometry).__name__}")
        self.geometry = geometry or default_geometry()
        self.params = params if params is not None else WalkerParams()
        if isinstance(self.params, dict):
            self.params = WalkerParams(**self.params)
        self.rules = _rules(rules, noop, max_legs)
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
        self.reward = reward
        self.penalty = penalty
        self.illegal = illegal
        self.illegal_code = _ILLEGAL_CODES[illegal]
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
        self.obs_dim = layout.observation_size(n)
        low = np.full(self.obs_dim, -_BIG, np.float32)  # stretches and pending motion: unbounded
        high = np.full(self.obs_dim, _BIG, np.float32)
        for field, (lo, hi) in ((OBS_MODES, (0.0, 1.0)), (OBS_HEADING, (-1.0, 1.0)), (OBS_PREVIOUS, (0.0, 1.0))):
            low[layout.obs_slice(field, n)], high[layout.obs_slice(field, n)] = lo, hi
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.actions = action_space_for(n, self.rules)
        self.action_space = self.actions.space
        self.min_attached = int(self.rules.min_attached)
        self.rule_args = self.rules.kernel_args  # (min_attached, no_repeat, max_legs, allow_empty)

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


def _rules(rules, noop, max_legs) -> GaitRules:
    """The env's gait rules: ``rules`` (a GaitRules or a dict), with ``max_legs`` and ``noop`` (the
    empty command at one leg per step: ``allow_empty``) put in where given."""
    rules = rules if rules is not None else GaitRules()
    if isinstance(rules, dict):
        rules = GaitRules(**rules)
    if not isinstance(rules, GaitRules):
        raise WalkerInputError(f"rules must be walker GaitRules or a dict, not {type(rules).__name__}")
    if max_legs is None and noop is None:
        return rules
    fields = rules.to_dict()  # allow_empty only where it is not its default: it follows a new max_legs
    if max_legs is not None:
        fields["max_legs"] = max_legs
    if noop is not None:
        fields["allow_empty"] = bool(noop)
    return GaitRules(**fields)


def _non_negative(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise WalkerInputError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(value) or value < 0:
        raise WalkerInputError(f"{name} must be a finite number >= 0, not {value}")
    return value


# -- reset options --------------------------------------------------------------------------------------

_KNOWN_OPTIONS = {"random_modes", "random_heading", "state", "previous_command", "previous_leg", "reset_mask"}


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


def previous_command_option(options, i, n: int) -> int:
    """The previous command of reset ``options`` as a bitmask (0: none): ``previous_command`` (a
    bitmask as ``info["command"]`` gives it, or a sequence of 1-based legs) or the older
    ``previous_leg`` (one 1-based leg; 0 or None: none)."""
    leg = option(options, "previous_leg", None, i)
    command = option(options, "previous_command", None, i)
    if leg not in (None, 0) and command not in (None, 0):
        raise WalkerInputError("give options['previous_command'] or options['previous_leg'], not both")
    if leg not in (None, 0):
        if isinstance(leg, bool) or int(leg) != leg or not 1 <= leg <= n:
            raise WalkerInputError(f"options['previous_leg'] must be a leg 1..{n} or 0/None, not {leg!r}")
        return 1 << (n - int(leg))
    if command is None:
        return 0
    if isinstance(command, (list, tuple, np.ndarray)):
        return legs_mask(command, n)
    if isinstance(command, bool) or int(command) != command or not 0 <= command < (1 << n):
        raise WalkerInputError(f"options['previous_command'] must be a command bitmask 0..2^{n} - 1 or a "
                               f"list of legs, not {command!r}")
    return int(command)


# -- per-walker buffers shared by both environments ---------------------------------------------------

class WalkerBuffers:
    """The buffers of B walkers (states, previous commands, reward axes, observations, masks, ...)
    and the kernel calls that reset, step and observe any subset of them in place."""

    def __init__(self, core: EnvCore, B: int):
        self.core = core
        self.states = np.tile(core.initial, (B, 1))
        self.prev = np.zeros(B, np.int64)  # the command (bitmask) executed last; 0: none
        self.theta0 = np.zeros(B)
        self.ux = np.ones(B)
        self.uy = np.zeros(B)
        self.start = np.tile(core.initial[[CX, CY]], (B, 1))  # centre at the last reset
        self.obs = np.zeros((B, core.obs_dim), np.float32)
        self.mask = np.zeros((B, core.actions.mask_width), np.int8)
        self.rew = np.zeros(B)
        self.broken = np.zeros(B, np.bool_)  # the last request was forbidden
        self.any_legal = np.ones(B, np.bool_)  # some command is legal now (False: a dead end)
        self.executed = np.zeros(B, np.int64)  # the command the last step executed
        self.requested = np.zeros(B, np.int64)  # the command the last step was asked for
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
            self.prev[i] = previous_command_option(options, k, core.n)
            theta0 = float(s[THETA]) if core.reward == "heading" else 0.0
            self.theta0[i] = theta0
            self.ux[i], self.uy[i] = math.cos(theta0), math.sin(theta0)
            self.start[i] = s[[CX, CY]]
            self.t[i] = 0
            self.broken[i] = False
            self.executed[i] = self.requested[i] = 0
        idx = np.asarray(rows, dtype=np.int64)
        if idx.size == 0:
            return
        obs, mask, any_legal = self.obs[idx], self.mask[idx], self.any_legal[idx]
        kernels.observe_rows(self.states[idx], self.prev[idx], self.theta0[idx], core.prm, *core.rule_args,
                             core.inv_len, core.rim, obs, mask, any_legal)
        self.obs[idx], self.mask[idx], self.any_legal[idx] = obs, mask, any_legal

    _STEPPED = ("states", "prev", "obs", "mask", "rew", "broken", "any_legal", "executed")

    def step_rows(self, requested, rng, rows=None) -> None:
        """Step every walker (``rows=None``) or only ``rows`` with the ``requested`` commands
        (bitmasks, one per stepped walker); the toggles' uniforms come from ``rng``."""
        core = self.core
        b = {k: getattr(self, k) if rows is None else getattr(self, k)[rows] for k in self._STEPPED}
        at = slice(None) if rows is None else rows
        requested = np.asarray(requested, np.int64)
        draws = kernels.choose_rows(b["states"], requested, b["prev"], *core.rule_args, core.illegal_code,
                                    b["executed"], b["broken"])
        us = np.asarray(toggle_uniforms(rng, core.params.p_switch, draws), np.float64)
        kernels.step_rows(b["states"], b["executed"], b["broken"] & core.refuse, us, core.prm, b["prev"],
                          self.theta0[at], self.ux[at], self.uy[at], *core.rule_args, core.penalty,
                          core.refusal_penalty, core.inv_len, core.rim, b["obs"], b["mask"], b["rew"], b["any_legal"])
        if rows is not None:
            for k in self._STEPPED:
                getattr(self, k)[rows] = b[k]
        self.requested[at] = requested
        self.t[at] += 1

    def distance(self) -> np.ndarray:
        """Displacement of every walker along its reward direction since its reset."""
        return (self.states[:, CX] - self.start[:, CX]) * self.ux + (self.states[:, CY] - self.start[:, CY]) * self.uy

    def refused(self) -> np.ndarray:
        """Whether each walker's last command was refused (forbidden, with ``illegal="refuse"``)."""
        return self.broken & self.core.refuse

    def terminated(self) -> np.ndarray:
        """A dead end (no legal command at all) ends the episode, except in the study's executing
        penalty mode, where play goes on and every step is charged."""
        core = self.core
        return ~self.any_legal & (core.illegal != "execute" or core.penalty == 0.0)

    def best_commands(self, keys) -> np.ndarray:
        """Per walker, the legal command of highest summed per-leg ``keys`` (B, N)
        (``walker.rules.NO_LEGAL_COMMAND`` at a dead end)."""
        gait = mask_of(layout.block(self.states, MODE, self.core.n) != 0.0)
        return kernels.best_commands_rows(gait, self.prev, np.ascontiguousarray(keys, np.float64),
                                          *self.core.rule_args, np.empty(len(self.prev), np.int64))

    _SAVED = ("states", "prev", "theta0", "start", "t", "obs", "mask", "any_legal", "broken", "executed",
              "requested")

    def get_state(self) -> dict:
        return {name: getattr(self, name).copy() for name in self._SAVED}

    def set_state(self, state: dict) -> None:
        for name in self._SAVED:
            getattr(self, name)[:] = state[name]
        self.ux[:], self.uy[:] = np.cos(self.theta0), np.sin(self.theta0)
