"""The joint-command environment ``walker/EuplotesJoint-v0``: several cirri per step (issue 9).

:class:`EuplotesJointEnv` (its docstring is the manual) is :class:`walker.env.EuplotesEnv` with a
``MultiBinary(N)`` action: bit ``i`` asks to toggle cirrus ``i`` (leg ``i + 1``). Its physics is
:func:`walker.physics.step_command_inplace` and its gait rules :func:`walker.physics.command_legal`
(SPEC "Joint commands"); its observation is the one-leg env's, where the ``OBS_PREVIOUS`` field
holds every leg of the previous command (the same field as the one-hot for a one-leg command).

The batch kernels here (:func:`decode_rows`, :func:`step_rows`; both project with
:func:`walker.command_search.best_subset`) and
the buffer class :class:`JointWalkers` are what the branching DQN (``gait_search.dqn.branching``)
steps directly: the env is a batch of one.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from walker import layout, physics
from walker.commands import command_legs, legs_mask
from walker.env.core import EnvCore
from walker.env.kernels import obs_start, observe_into
from walker.command_search import NO_LEGAL_COMMAND, best_subset
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.layout import CX, CY, MODE, OBS_MODES, OBS_PREVIOUS, THETA, obs_slice

JOINT_ENV_ID = "walker/EuplotesJoint-v0"
_OPTIONS = ("random_modes", "random_heading", "state", "previous_command")


# -- the legality projection: walker.command_search.best_subset -----------------------------------

@njit(cache=True)
def decode_rows(gait_states, n, scores, previous, min_attached, no_repeat, max_legs, out):
    """Per row, the legal command of highest summed ``scores[b]`` (a Q head's advantages):
    :func:`walker.command_search.best_subset`, ``NO_LEGAL_COMMAND`` where none is legal."""
    for b in range(gait_states.shape[0]):
        out[b] = best_subset(gait_states[b], scores[b], previous[b], min_attached, no_repeat, max_legs)
    return out


def decode_observations(obs, scores, rules: GaitRules) -> np.ndarray:
    """The legal command of highest summed per-leg ``scores`` (B, N) in the states observed as
    ``obs`` (B, 4 N + 5): the modes and the previous command are fields of the observation."""
    obs = np.asarray(obs)
    n = np.asarray(scores).shape[-1]
    gait = mask_of(obs[:, obs_slice(OBS_MODES, n)] > 0.5)
    previous = mask_of(obs[:, obs_slice(OBS_PREVIOUS, n)] > 0.5)
    return decode_rows(gait, n, np.ascontiguousarray(scores, np.float64), previous, rules.min_attached,
                       rules.no_repeat, rules.max_legs, np.empty(len(gait), np.int64))


@njit(cache=True)
def observe_joint_into(s, n, previous, theta0, inv_len, rim, prm, out):
    """The one-leg env's observation, with every leg of the ``previous`` command in ``OBS_PREVIOUS``."""
    observe_into(s, n, physics.NO_LEG, theta0, inv_len, rim, prm, out)
    o_prev = obs_start(OBS_PREVIOUS, n)
    for i in range(n):
        out[o_prev + i] = 1.0 if (previous >> (n - 1 - i)) & 1 else 0.0


@njit(cache=True)
def step_rows(states, requested, us, prm, previous, theta0, ux, uy, min_attached, no_repeat, max_legs, inv_len,
              rim, obs, executed, rewards):
    """Step every row b with the projection of ``requested[b]`` and observe it.

    The projection is the largest legal subset of the requested legs
    (:func:`walker.command_search.best_subset` with unit keys, ``-inf`` for the legs not requested;
    ties go to fewer released cirri, then lower legs); with none (``max_legs = 1`` only) the step is command-free. Writes the
    executed command, the reward (displacement along ``(ux, uy)``) and the observation, and sets
    ``previous`` to the executed command.
    """
    n = physics.n_cirri_of(states.shape[1])
    keys = np.empty(n)
    for b in range(states.shape[0]):
        s = states[b]
        for i in range(n):
            keys[i] = 1.0 if (requested[b] >> (n - 1 - i)) & 1 else -np.inf
        c = best_subset(physics.gait_state_of(s), keys, previous[b], min_attached, no_repeat, max_legs)
        if c == NO_LEGAL_COMMAND:
            c = np.int64(0)
        x0 = s[CX]
        y0 = s[CY]
        physics.step_command_inplace(s, c, us[b], prm)
        rewards[b] = (s[CX] - x0) * ux[b] + (s[CY] - y0) * uy[b]
        executed[b] = c
        previous[b] = c
        observe_joint_into(s, n, c, theta0[b], inv_len, rim, prm, obs[b])


@njit(cache=True)
def observe_rows(states, previous, theta0, prm, inv_len, rim, obs):
    n = physics.n_cirri_of(states.shape[1])
    for b in range(states.shape[0]):
        observe_joint_into(states[b], n, previous[b], theta0[b], inv_len, rim, prm, obs[b])


def bits_of(commands, n: int) -> np.ndarray:
    """Command bitmasks (B,) -> (B, N) 0/1 int8, cirrus i in column i (leg 1 first)."""
    shifts = np.arange(n - 1, -1, -1, dtype=np.int64)
    return ((np.asarray(commands, np.int64)[..., None] >> shifts) & 1).astype(np.int8)


def mask_of(bits) -> np.ndarray:
    """(B, N) 0/1 -> command bitmasks (B,) (leg 1 = most significant bit)."""
    bits = np.asarray(bits, np.int64)
    n = bits.shape[-1]
    return (bits << np.arange(n - 1, -1, -1, dtype=np.int64)).sum(axis=-1)


# -- per-walker buffers ---------------------------------------------------------------------------------

class JointWalkers:
    """B walkers under joint commands: states, previous commands, observations; stepped in place."""

    def __init__(self, core: EnvCore, max_legs: int, B: int):
        self.core, self.max_legs = core, int(max_legs)
        self.states = np.tile(core.initial, (B, 1))
        self.prev = np.zeros(B, np.int64)  # command bitmask of the last step
        self.theta0 = np.zeros(B)
        self.ux, self.uy = np.ones(B), np.zeros(B)
        self.start = np.tile(core.initial[[CX, CY]], (B, 1))
        self.obs = np.zeros((B, core.obs_dim), np.float32)
        self.executed = np.zeros(B, np.int64)
        self.rew = np.zeros(B)
        self.t = np.zeros(B, np.int64)

    def reset_rows(self, rows, rng, random_modes=False, random_heading=False, state=None, previous=0) -> None:
        core = self.core
        for i in rows:
            s = core.start_state(rng, random_modes[i] if isinstance(random_modes, (list, np.ndarray)) else
                                 random_modes, random_heading, state)
            self.states[i] = s
            self.prev[i] = previous
            self.theta0[i] = float(s[THETA]) if core.reward == "heading" else 0.0
            self.ux[i], self.uy[i] = np.cos(self.theta0[i]), np.sin(self.theta0[i])
            self.start[i] = s[[CX, CY]]
            self.t[i] = 0
        observe_rows(self.states, self.prev, self.theta0, core.prm, core.inv_len, core.rim, self.obs)

    def step(self, requested, rng) -> None:
        core = self.core
        us = core.draws(rng, (len(requested), core.n))  # one uniform per leg; the j-th commanded uses us[j]
        step_rows(self.states, np.asarray(requested, np.int64), us, core.prm, self.prev, self.theta0, self.ux,
                  self.uy, core.min_attached, core.no_repeat, self.max_legs, core.inv_len, core.rim, self.obs,
                  self.executed, self.rew)
        self.t += 1

    def decode(self, scores) -> np.ndarray:
        """The legal command of highest summed per-leg ``scores`` (B, N) for every walker."""
        core = self.core
        gait = mask_of(layout.block(self.states, MODE, core.n) != 0.0)
        return decode_rows(gait, core.n, np.ascontiguousarray(scores, np.float64), self.prev, core.min_attached,
                           core.no_repeat, self.max_legs, np.empty(len(self.prev), np.int64))

    def distance(self) -> np.ndarray:
        return (self.states[:, CX] - self.start[:, CX]) * self.ux + (self.states[:, CY] - self.start[:, CY]) * self.uy


# -- the environment -------------------------------------------------------------------------------------

class EuplotesJointEnv(gym.Env):
    """Command any set of cirri each step (joint commands, SPEC "Joint commands").

    ## Action space

    ``MultiBinary(N)``: ``action[i] = 1`` asks to toggle cirrus ``i`` (leg ``i + 1``); all zeros
    is the empty command. Every commanded leg toggles in step 5 (each with its own draw, when
    ``p_switch < 1``), and rule ``commanded`` tests every commanded cirrus in step 6.

    ## Legality projection

    No mask can express the joint rules (they couple the legs: at most ``rules.max_legs`` legs,
    at least ``rules.min_attached`` cirri attached after the command, no leg of the previous
    command under ``rules.no_repeat``), so the env executes a projection of the action: the
    largest legal subset of the requested legs. Legs of the previous command go first; then, if
    the set is too large or would leave too few cirri attached, the highest-numbered legs of the
    kind that must go (detaching ones for the attachment minimum) are dropped. A legal action is
    executed as it is. ``info["command"]`` is the executed command (bitmask, leg 1 the most
    significant bit), ``info["requested"]`` the action's, ``info["projected"]`` whether they
    differ. With ``max_legs = 1`` the empty command is not legal; when nothing requested is legal
    there the step is command-free (``info["legal"]`` False). A learner may avoid projections by
    decoding its own legal command: :meth:`best_command` gives the legal command of highest
    summed per-leg scores (exact).

    ## Observation, rewards, episodes

    The observation of ``walker/Euplotes-v0`` (``Box(4 N + 5,)``, fields ``walker.layout.OBS_*``),
    with ``OBS_PREVIOUS`` holding every leg of the previous command. The reward is the step's
    displacement along x (``reward="x"``) or along the start heading (``"heading"``). With
    ``max_legs > 1`` no state is a dead end (the empty command stays legal), so episodes are only
    truncated, after ``max_episode_steps`` (default 200; ``None``: never).

    ## Arguments and reset options

    ``geometry``, ``params``, ``rules`` (default: the study's rules with ``max_legs = N``),
    ``reward``, ``max_episode_steps``, ``reset_options``. Reset options: ``random_modes``,
    ``random_heading``, ``state`` (as in ``walker/Euplotes-v0``) and ``previous_command`` (1-based
    legs, for the no-repeat rule).

    >>> import gymnasium, walker.env
    >>> env = gymnasium.make("walker/EuplotesJoint-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((61,), MultiBinary(14))
    >>> _, _, _, _, info = env.step([1] * 14)       # all 14 at once would leave none attached
    >>> info["projected"], bin(info["command"]).count("1")
    (True, 11)
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self, geometry=None, params=None, rules: GaitRules | dict | None = None, *, reward: str = "x",
                 max_episode_steps: int | None = 200, reset_options: dict | None = None):
        core = EnvCore(geometry, params, rules, False, reward, 0.0, max_episode_steps)
        if rules is None:  # the study's rules, with up to every leg per command
            core.rules = GaitRules(core.min_attached, core.no_repeat, max_legs=core.n)
        self.rules = core.rules
        self.core, self.n = core, core.n
        self.observation_space = core.observation_space
        self.action_space = spaces.MultiBinary(core.n)
        self.reset_options = self._check_options(reset_options)
        self._w = JointWalkers(core, self.rules.max_legs, 1)
        self._request = np.zeros(1, np.int64)
        self._has_reset = False

    @property
    def state(self) -> np.ndarray:
        """The physical state vector (a view; layout in :mod:`walker.layout`)."""
        return self._w.states[0]

    def best_command(self, scores) -> int:
        """The legal command (bitmask) of highest summed per-leg ``scores`` (N,) in the current state."""
        return int(self._w.decode(np.asarray(scores, np.float64)[None])[0])

    def _check_options(self, options) -> dict:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise WalkerInputError(f"reset options must be a dict, not {type(options).__name__}")
        unknown = set(options) - set(_OPTIONS)
        if unknown:
            raise WalkerInputError(f"unknown reset option(s): {', '.join(sorted(unknown))} "
                                   f"(known: {', '.join(_OPTIONS)})")
        return dict(options)

    def _info(self, requested: int, legal: bool = True) -> dict:
        w, n = self._w, self.n
        c = int(w.executed[0])
        return {"command": c, "legs": command_legs(c, n), "requested": requested, "projected": c != requested,
                "legal": legal, "gait_state": int(physics.gait_state_of(w.states[0])),
                "distance": float(w.distance()[0]), "step": int(w.t[0])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = {**self.reset_options, **self._check_options(options)}
        previous = opts.get("previous_command") or []
        self._w.reset_rows([0], self.np_random, bool(opts.get("random_modes", False)),
                           opts.get("random_heading", False), opts.get("state"), legs_mask(previous, self.n))
        self._w.executed[0] = 0
        self._has_reset = True
        return self._w.obs[0].copy(), self._info(0)

    def step(self, action):
        if not self._has_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        a = np.asarray(action)
        if a.shape != (self.n,) or not np.isin(a, (0, 1)).all():
            raise WalkerInputError(f"action must be {self.n} values 0 or 1 (MultiBinary({self.n}))")
        requested = int(mask_of(a))
        self._request[0] = requested
        w, rules = self._w, self.rules
        gait, previous = physics.gait_state_of(w.states[0]), w.prev[0]
        w.step(self._request, self.np_random)
        legal = bool(physics.command_legal(gait, self.n, w.executed[0], previous, rules.min_attached,
                                           rules.no_repeat, rules.max_legs))
        core = self.core
        truncated = core.max_episode_steps is not None and w.t[0] >= core.max_episode_steps
        return w.obs[0].copy(), float(w.rew[0]), False, bool(truncated), self._info(requested, legal)
