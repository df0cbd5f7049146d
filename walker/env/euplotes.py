"""The environment ``walker/Euplotes-v0``: :class:`EuplotesEnv`, whose docstring is the manual."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from walker import physics
from walker.commands import command_legs
from walker.env.core import REFUSAL_PENALTY, EnvCore, WalkerBuffers, check_options
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from walker.layout import CX, CY
from walker.params import WalkerParams


class EuplotesEnv(gym.Env):
    """Command the cirri of *Euplotes eurystomus* (Larson's cirrus walker) to carry the cell along x.

    ## Description

    The cell stands on N leg-like cirri (Larson's 14-cirrus layout by default), each attached to
    the substrate (mode 0) or free and pushing along the heading (mode 1). Every step the agent
    commands a set of cirri to toggle: one, in the study's problem (``rules.max_legs = 1``, the
    default), or up to ``max_legs`` of them. The cell moves by the forces of the previous step, so
    a command moves the cell only **two steps later** (``walker.layout.LAG``; the model, with its
    equations, is [The model](../model.md); the physics is :func:`walker.physics.step_command_inplace`,
    exact to Larson's MATLAB code for one leg).

    ## Action space

    The one thing that depends on ``max_legs``:

    * ``max_legs = 1``: ``Discrete(N)``, action ``k`` toggles cirrus ``k`` (leg ``k + 1``). With the
      empty step allowed (``noop=True``, i.e. ``rules.allow_empty``), ``Discrete(N + 1)`` and
      action ``N`` commands nothing.
    * ``max_legs > 1``: ``MultiBinary(N)``, ``action[i] = 1`` asks to toggle cirrus ``i``; all zeros
      is the empty command (allowed by default when ``max_legs > 1``). Every commanded leg toggles
      in step 5, each with its own draw when ``p_switch < 1``.

    A step draws the uniforms of :func:`walker.rules.toggle_draw_count` of the executed command
    (one per commanded leg, at least one) from the env's generator, as
    :func:`walker.commands.toggle_draws` does: the executed commands (``info["command"]``) of an
    episode from ``reset(seed=s)`` replay exactly through ``walker simulate --seed s``.

    ## Observation space

    A ``Box(4 N + 5,)`` of float32 that is the whole state of the model up to the cell's position
    (which the dynamics do not depend on), so the process is Markov. Its fields are named in
    :mod:`walker.layout` (``obs[..., layout.obs_slice(OBS_PREVIOUS, n)]``, or all of them by name
    from ``layout.observation_layout(n)``):

    ================  ==================  ====  ==================================================
    field             index               size  content
    ================  ==================  ====  ==================================================
    ``OBS_MODES``     ``0 .. N-1``        N     mode of each cirrus (0 attached, 1 moving)
    ``OBS_ALONG``     ``N .. 2N-1``       N     stretch ``p_i - b_i`` of each attached cirrus along
                                                the cell's heading (cell frame), divided by
                                                ``detachment_length``; 0 if moving
    ``OBS_ACROSS``    ``2N .. 3N-1``      N     the same, across the heading
    ``OBS_HEADING``   ``3N, 3N+1``        2     ``cos``, ``sin`` of the heading relative to the
                                                reward direction
    ``OBS_PREVIOUS``  ``3N+2 .. 4N+1``    N     the legs of the previous command (one-hot for a
                                                one-leg command; all 0 at the start / after an
                                                empty step)
    ``OBS_PENDING``   ``4N+2, 4N+3``      2     pending motion: the displacement the next step will
                                                make (already fixed by the forces of this step),
                                                cell frame, divided by ``detachment_length``
    ``OBS_ROTATION``  ``4N+4``            1     pending rotation, as arc length at half the
                                                layout's span, divided by ``detachment_length``
    ================  ==================  ====  ==================================================

    The pending motion carries the force of a cirrus commanded in the last step, which its new
    mode and stretch no longer show (the two-step lag); with it the observation is Markov.

    ## Rewards

    The step's displacement of the cell centre along x (``reward="x"``, the default; a gait's
    return is its distance ``x(T) - x(0)``), or along the heading the episode started with
    (``reward="heading"``), minus ``refusal_penalty`` for a refused command (below). With
    ``penalty > 0`` (the study's DQN used 5): ``penalty`` is subtracted from every step that ends
    with fewer than ``rules.min_attached`` cirri attached, that shares a leg with the previous
    command while ``rules.no_repeat`` holds, or that commands more than ``max_legs`` legs. This
    judges the state the step ended in, not the command (see
    :func:`walker.env.kernels.breaks_rules_after_step`): a failed toggle or a stretch release
    counts as it happened, and too few attached cirri are charged every step.

    ## Gait rules, action mask and forbidden commands

    The gait rules (:class:`walker.gait.GaitRules`, one implementation: :mod:`walker.rules`): at
    most ``max_legs`` legs, at least ``rules.min_attached`` cirri attached after the command, no
    leg of the previous command under ``rules.no_repeat``, and the empty command only when
    ``rules.allow_empty``. ``info["action_mask"]`` (int8; also :meth:`action_mask`) has one entry
    per leg, 1 when some legal command commands that leg (with one leg per step: when toggling it
    is legal), plus, for ``Discrete(N + 1)``, the empty command's entry. :meth:`action_masks` is
    the protocol sb3-contrib's ``MaskablePPO`` reads (bool; for ``MultiBinary`` its per-leg
    (leave, toggle) pairs), so it needs no ``ActionMasker``. The rules couple the legs of a
    joint command, which no per-leg mask can express: :meth:`best_command` gives the legal command
    of highest summed per-leg scores (exact), which is how the branching DQN decodes its actions.
    A masked agent never sends a forbidden command, and for it every setting of ``illegal`` is the
    same env. A forbidden command sets ``info["rule_broken"]``, and then:

    * ``illegal="refuse"`` (the default): the command is refused. The cell takes a command-free
      step (the physics of the empty command: the forces already set keep moving it), the
      previous command stays the last one (for ``no_repeat`` and the observation),
      ``refusal_penalty`` (default 1.0: more than all N cirri pushing together move the default
      cell in one step, ``N * cirrus_force / eta`` = 0.7) is subtracted from the reward and
      ``info["refused"]`` is True. Breaking a rule thus buys nothing but a command-free step, at a
      price above what a step earns, so an unmasked agent (SB3 ``DQN``) learns the rules or pays
      for them. The rule-free 20-step optimum (legs 2,1,14,5,3,4,13,8,12,7,6,11,9,10,2,2,2,2,10,12
      walks 5.40 when executed) returns -4.23 here (6 refusals, 1.77 walked), below the legal best
      2.6454.
    * ``illegal="execute"``: the command is executed anyway (the simulator's own behaviour) and
      only flagged. With ``penalty == 0`` an agent can gain by breaking the rules. This is the
      default when ``penalty > 0``: the study's way to train without masks, where ``penalty`` is
      the deterrent.
    * ``illegal="project"``: the largest legal subset of the requested legs is executed instead
      (legs of the previous command go first; then the highest-numbered legs of the kind that
      must go), or the empty command when no subset is legal; no charge. ``info["command"]`` is
      what was executed. This is what ``walker/EuplotesJoint-v0`` does.

    ## Starting state

    The standard start (the initial state of [the model](../model.md#state)): all cirri attached and
    unstretched, heading 0, centre at the layout's centroid. ``reset(options=...)`` can randomise it:

    * ``random_modes=True``: the modes are drawn uniformly among those with at least
      ``min_attached`` cirri attached (the cell at rest: no stretch, no pending force);
    * ``random_heading=True`` (uniform in [-pi, pi)) or an angle ``a`` (uniform in [-a, a]);
    * ``state``: a whole state vector (layout in :mod:`walker.layout`);
    * ``previous_command``: the command given last, for the no-repeat rule: a bitmask as
      ``info["command"]`` gives it, or a list of 1-based legs; ``previous_leg`` (one 1-based leg)
      is the older spelling of a one-leg previous command.

    ``reset_options`` (an argument) holds default options for every reset, e.g.
    ``gymnasium.make("walker/Euplotes-v0", reset_options={"random_modes": True})``; those given
    to ``reset`` take precedence.

    ## Episode end

    Truncated after ``max_episode_steps`` steps (default 200; ``None``: never). Terminated at a
    *dead end*, a state where the gait rules allow no command at all, except in the executing
    penalty mode (``illegal="execute"``, ``penalty > 0``: play goes on, charged). With the empty
    command allowed (``noop=True``; the default when ``max_legs > 1``) a state is a dead end only
    when it has fewer than ``min_attached`` cirri attached and no legal command attaches enough.
    Refused commands change no mode, so a dead end, once reached, lasts. Masked play and refused
    commands never reach one from a start with at least ``min_attached`` cirri attached when
    ``N >= min_attached + 2`` (14 >= 5 by default) and the release rule is ``"commanded"``: then
    the modes change only as the mask allowed. Otherwise one can be reached: with N = 4 and the
    default rules, detaching any cirrus is one; ``detachment="all"`` can release several cirri at
    once. Executed illegal commands (``illegal="execute"``) reach one in 13 steps: detaching 13 of
    the 14 cirri leaves one attached, and then no toggle is legal.

    ## Arguments

    * ``geometry``: a :class:`walker.geometry.Geometry` (default Larson's 14 cirri).
    * ``params``: :class:`walker.params.WalkerParams` (or a dict of its fields).
    * ``rules``: :class:`walker.gait.GaitRules` (or a dict); default at least 3 attached, no repeat,
      one leg per command.
    * ``max_legs``: the cap on legs per command, put into ``rules`` (``max_legs=14``: the joint env).
    * ``noop``: allow the empty command (``rules.allow_empty``; None: the rules' own setting).
    * ``reward``: ``"x"`` or ``"heading"``.
    * ``penalty``: the study's penalty mode (0 = off).
    * ``illegal``: ``"refuse"``, ``"execute"`` or ``"project"`` a forbidden command (default
      ``"refuse"``, or ``"execute"`` when ``penalty > 0``).
    * ``refusal_penalty``: charged per refused command (default 1.0).
    * ``max_episode_steps``: episode length.
    * ``reset_options``: default options of ``reset`` (vector envs: also of their autoresets).
    * ``render_mode``: ``None`` or ``"rgb_array"`` (a frame of :func:`walker.render.render_rgb`, the
      last command's legs ringed).

    ## Info

    ``action_mask``, ``command`` (the executed command, a bitmask with leg 1 most significant; 0
    after a refusal or an empty step), ``rule_broken`` (the command asked for was forbidden),
    ``refused`` (and therefore not executed), ``gait_state`` (bitmask, leg 1 most significant),
    ``distance`` (displacement along the reward direction since reset), ``step``. The joint env's
    older keys map as: ``projected`` -> ``rule_broken`` (with ``illegal="project"``), ``legs`` ->
    ``walker.commands.command_legs(info["command"], N)``.

    ## Example

    >>> import gymnasium, walker.env                  # importing walker.env registers the id
    >>> env = gymnasium.make("walker/Euplotes-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((61,), Discrete(14))
    >>> for leg in (12, 3, 2):
    ...     obs, reward, terminated, truncated, info = env.step(leg - 1)
    >>> round(info["distance"], 6)
    0.05
    >>> joint = gymnasium.make("walker/Euplotes-v0", max_legs=14, illegal="project")
    >>> _ = joint.reset(seed=0)
    >>> joint.action_space
    MultiBinary(14)
    >>> _, _, _, _, info = joint.step([1] * 14)       # all 14 at once would leave none attached
    >>> info["rule_broken"], bin(info["command"]).count("1")
    (True, 11)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, geometry: Geometry | None = None, params: WalkerParams | None = None,
                 rules: GaitRules | None = None, *, max_legs: int | None = None, noop: bool | None = None,
                 reward: str = "x", penalty: float = 0.0, illegal: str | None = None,
                 refusal_penalty: float = REFUSAL_PENALTY, max_episode_steps: int | None = 200,
                 reset_options: dict | None = None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (480, 360)):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise WalkerInputError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.core = core = EnvCore(geometry, params, rules, reward, penalty, max_episode_steps, illegal,
                                  refusal_penalty, noop, max_legs)
        check_options(reset_options)
        self.reset_options = dict(reset_options or {})
        self.observation_space = core.observation_space
        self.action_space = core.action_space
        self.render_mode = render_mode
        self.render_size = tuple(render_size)
        self._w = WalkerBuffers(core, 1)
        self._request = np.zeros(1, np.int64)  # the command asked for, as the kernels take it
        self._trail: list = []
        self._has_reset = False

    # -- views -------------------------------------------------------------------------------------
    @property
    def geometry(self) -> Geometry:
        return self.core.geometry

    @property
    def rules(self) -> GaitRules:
        return self.core.rules

    @property
    def state(self) -> np.ndarray:
        """The physical state vector (a view; layout in :mod:`walker.layout`)."""
        return self._w.states[0]

    @property
    def previous_command(self) -> int:
        """The command (bitmask) executed last; 0 at the start and after an empty step."""
        return int(self._w.prev[0])

    @property
    def previous_leg(self) -> int | None:
        """1-based leg commanded last when that command was one leg (``None``: none, or several)."""
        legs = command_legs(self.previous_command, self.core.n)
        return legs[0] if len(legs) == 1 else None

    @property
    def dead_end(self) -> bool:
        """Whether the gait rules allow no command at all in the current state (manual: Episode end)."""
        return not self._w.any_legal[0]

    def action_mask(self) -> np.ndarray:
        """The mask of the current state (int8; also ``info["action_mask"]``, manual above)."""
        return self._w.mask[0].copy()

    def action_masks(self) -> np.ndarray:
        """The mask as sb3-contrib's ``MaskablePPO`` reads it (no ``ActionMasker`` needed)."""
        return self.core.actions.sb3_masks(self._w.mask[0])

    def best_command(self, scores) -> int:
        """The legal command (bitmask) of highest summed per-leg ``scores`` (N,) in the current state
        (``walker.rules.NO_LEGAL_COMMAND`` at a dead end)."""
        return int(self._w.best_commands(np.asarray(scores, np.float64)[None])[0])

    def _info(self) -> dict:
        w = self._w
        return {"action_mask": w.mask[0].copy(), "command": int(w.executed[0]), "rule_broken": bool(w.broken[0]),
                "refused": bool(w.refused()[0]), "gait_state": int(physics.gait_state_of(w.states[0])),
                "distance": float(w.distance()[0]), "step": int(w.t[0])}

    # -- API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        check_options(options)
        options = {**self.reset_options, **(options or {})}
        self._w.reset_rows([0], self.np_random, options, per_row=False)
        self._trail = [self._w.start[0].copy()] if self.render_mode is not None else []
        self._has_reset = True
        return self._w.obs[0].copy(), self._info()

    def step(self, action):
        if not self._has_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        core, w = self.core, self._w
        self._request[0] = core.actions.command(action, f"action {action!r}")
        w.step_rows(self._request, self.np_random)
        if self.render_mode is not None:
            self._trail.append(w.states[0, [CX, CY]])
        terminated = bool(w.terminated()[0])
        truncated = core.max_episode_steps is not None and w.t[0] >= core.max_episode_steps
        return w.obs[0].copy(), float(w.rew[0]), terminated, bool(truncated), self._info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        from walker.render import render_rgb

        s, w = self._w.states[0], self._w
        trail = np.array(self._trail) if self._trail else None
        legs = command_legs(int(w.requested[0]), self.core.n) if w.t[0] > 0 else None
        return render_rgb(s, self.core.geometry, trail=trail, step=int(w.t[0]),
                          distance=float(s[CX] - w.start[0, CX]), size=self.render_size, leg=legs or None)


def EuplotesJointEnv(geometry: Geometry | None = None, params: WalkerParams | None = None,
                     rules: GaitRules | None = None, **kwargs) -> EuplotesEnv:
    """``walker/EuplotesJoint-v0``, kept as an alias: :class:`EuplotesEnv` with up to every leg per
    command (when ``rules`` are not given) and forbidden commands projected on their largest legal
    subset (``illegal="project"``), as the joint env had them."""
    if rules is None and kwargs.get("max_legs") is None:
        kwargs["max_legs"] = (geometry or default_geometry()).n_cirri
    kwargs.setdefault("illegal", "project")
    return EuplotesEnv(geometry, params, rules, **kwargs)
