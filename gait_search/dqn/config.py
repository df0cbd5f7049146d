"""The DQN's hyperparameters: one frozen dataclass, the defaults of ``walker train-dqn`` (no torch here).

The same settings train both heads (:mod:`gait_search.dqn.heads`); five of them have other
defaults for the branching head, :data:`HEAD_DEFAULTS`, which :meth:`DQNConfig.for_head` applies
under whatever is given explicitly. :func:`head_name` names the head from the env's action space
(:func:`walker.env.core.action_space_for`, the one place that reads the leg cap), so the learner never
reads the cap itself.

Every field is made with :func:`gait_search.setting_fields.setting`; its help text is the ``--help`` of
the ``walker train-dqn`` option of the same name (``learning_rate`` is ``--lr``), and
:meth:`DQNConfig.__post_init__` is the one place the values are checked: the messages name the
command-line option, as that is where most values come from.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Optional

from walker.errors import WalkerInputError
from gait_search.setting_fields import setting

# the checks of __post_init__: setting -> smallest valid value (integers) or valid interval (numbers)
_AT_LEAST = {"episodes": 1, "max_steps": 1, "batch_size": 1, "buffer_size": 1, "learning_starts": 0,
             "train_every": 1, "target_update": 1, "n_envs": 1, "eval_every": 1, "eval_steps": 1,
             "checkpoint_every": 1, "threads": 1, "n_step": 1}
_IN_UNIT_INTERVAL = ("gamma", "epsilon_start", "epsilon_end", "random_start", "tau")
_POSITIVE = ("learning_rate", "reward_scale", "tau")
_NOT_NEGATIVE = ("grad_clip", "penalty", "random_heading")

# The defaults that differ for commands of several legs (max_legs > 1, the branching head), tuned by
# benchmarks/bench_branching_dqn.py (37.32 +- 0.21 of the 38.196 joint optimum over 100 steps, seeds
# 0-2, in about 19 s): shorter training of a wider torso, faster exploration decay.
FLAT_HEAD, BRANCHING_HEAD = "flat", "branching"  # the heads' names (gait_search.dqn.heads), as model files record them
HEAD_DEFAULTS = {FLAT_HEAD: {},
                 BRANCHING_HEAD: {"episodes": 200, "max_steps": 100, "epsilon_decay_episodes": 120, "eval_every": 8,
                                  "hidden": (256, 256)}}


def head_name(n_cirri: int, rules) -> str:
    """The head that learns the commands of the env's action space under ``rules``: flat Q over a
    ``Discrete`` space (one leg per command), or one branch per leg over a set of legs."""
    from gymnasium import spaces

    from walker.env.core import action_space_for

    return FLAT_HEAD if isinstance(action_space_for(n_cirri, rules).space, spaces.Discrete) else BRANCHING_HEAD


@dataclass(frozen=True)
class DQNConfig:
    """Every hyperparameter of the DQN trainer (defaults: what ``walker train-dqn`` uses for the flat
    head; for the branching head, ``--max-legs K > 1``, :data:`HEAD_DEFAULTS` replace five of them,
    see :meth:`for_head`).

    The head (flat Q over one-leg commands, or one branch per leg for several) follows the
    problem's ``rules.max_legs``; the settings below mean the same for both, except where a
    line says otherwise.

    Network and learning:
        hidden: sizes of the hidden layers (ReLU); the study's two layers of 128.
        gamma: discount. A command moves the cell two steps later, so gamma must reach a few steps
            ahead. 0.9 with these defaults reaches 20.00-20.03 (seeds 0-2) where 0.7 plateaued near
            19.6; n-step returns (2, 3) and Polyak targets (tau 0.05) scored lower, 19.4-19.5 for
            seed 0 (benchmarks/bench_dqn.py, this machine).
        learning_rate: Adam step size...
        learning_rate_end: ...decayed linearly over the episodes to this one (None: constant), so
            the late greedy policies, among which the best evaluation is kept, change less.
        batch_size: transitions per gradient step (128 reached 20.05, 20.04, 19.98 for seeds 0-2
            where 64 reaches 20.02, 20.00, 20.03: a higher mean, but not every seed at 19.98).
        buffer_size: replay capacity (transitions).
        learning_starts: transitions stored before the first gradient step.
        train_every: environment steps (of all walkers together) per gradient step (seed 0: 4
            with gamma 0.9 gave 19.79 where 8 with 0.7 gave 19.57; 2 is steadier but slower).
        n_step: the TD target sums this many rewards of the episode before bootstrapping (a
            command moves the cell with a lag, so its payoff arrives steps later).
        target_update: gradient steps between updates of the target network...
        tau: ...which moves it this far towards the online network (1: a copy; below 1: Polyak).
        double: Double DQN targets (argmax of the masked online Q, value of the target network);
            False gives the classic max of the masked target Q.
        reward_scale: rewards (raw x-displacements, ~0.2 per step at best) are multiplied by this
            for learning; every distance logged or reported is raw.
        grad_clip: gradient norm clip (0 = none); the loss is Huber.

    Exploration and episodes:
        episodes: training episodes (the study's 500).
        max_steps: steps per training episode.
        epsilon_start, epsilon_end: epsilon-greedy, linear over episodes...
        epsilon_decay_episodes: ...from the first to this episode (None: over all ``episodes``),
            then ``epsilon_end``: the default 300 of 500 leaves a tail of 200 nearly greedy episodes
            in which the decaying learning rate refines the gait. Exploration draws uniformly among
            the legal one-leg commands (flat head), or a random legal command of several legs (the
            branching head decodes uniform random per-leg scores as it decodes its own).
        n_envs: walkers stepped together by the batched vector env (an episode each).
        random_start: probability that an episode starts from random modes (uniform among those
            with ``min_attached`` cirri attached) instead of the standard start.
        random_heading: random episodes also start at a heading uniform in [-a, a] (radians).
        noop: allow the empty command at one leg per step (the no-op action, ``Discrete(N + 1)``);
            with several legs the empty command is allowed by default.
        masked: obey the gait rules (flat head: the action mask, in selection and targets;
            branching head: decode legal commands only). False trains the study's way: no mask,
            rule-breaking commands executed and charged ``penalty``.
        penalty: the study's penalty (used when ``masked`` is False; the study's value is 5).

    Evaluation, logs, speed:
        eval_every: greedy evaluation every this many episodes (distance over ``eval_steps``
            steps from the standard start, gait rules on); the best evaluation's network is kept.
        eval_steps: steps of the greedy evaluation.
        checkpoint_every: checkpoint every this many episodes (and on Ctrl-C).
        threads: torch CPU threads during training (1: fastest for this small net, and reproducible).
    """

    episodes: int = setting(500, "Training episodes.")
    max_steps: int = setting(200, "Steps per training episode.")
    hidden: tuple[int, ...] = setting((128, 128), "Hidden layer sizes (ReLU).")
    gamma: float = setting(0.9, "Discount.")
    learning_rate: float = setting(1e-3, "Adam learning rate.", flag="--lr")
    learning_rate_end: Optional[float] = setting(1e-4, "Final learning rate, reached linearly over the episodes "
                                                       "(equal to --lr: constant).", flag="--lr-end")
    batch_size: int = setting(64, "Transitions per gradient step.")
    buffer_size: int = setting(50_000, "Replay buffer capacity.")
    learning_starts: int = setting(1_000, "Transitions stored before learning starts.")
    train_every: int = setting(4, "Environment steps per gradient step.")
    n_step: int = setting(1, "Rewards summed in the TD target (n-step returns).")
    target_update: int = setting(250, "Gradient steps between target-network updates.")
    tau: float = setting(1.0, "Target update step: 1 copies the online network, below 1 is Polyak averaging.")
    double: bool = setting(True, "Double DQN targets.")
    reward_scale: float = setting(10.0, "Reward multiplier for learning (reports stay raw).")
    grad_clip: float = setting(10.0, "Gradient norm clip (0 = none).")
    epsilon_start: float = setting(1.0, "Initial epsilon.")
    epsilon_end: float = setting(0.02, "Final epsilon.")
    epsilon_decay_episodes: Optional[int] = setting(300, "Episodes of the linear epsilon decay, then --epsilon-end.")
    n_envs: int = setting(8, "Walkers stepped together (batched env).")
    random_start: float = setting(0.5, "Fraction of episodes from random modes.")
    random_heading: float = setting(0.0, "Random episodes start at a heading in [-a, a] (rad).")
    noop: bool = setting(False, "Add the no-op action.")
    masked: bool = setting(True, "Gait rules as an action mask; --unmasked trains the study's way, with --penalty.")
    penalty: float = setting(5.0, "Penalty of a rule-breaking step when --unmasked (study: 5).")
    eval_every: int = setting(10, "Greedy evaluation every this many episodes.")
    eval_steps: int = setting(100, "Steps of the greedy evaluation and of the final rollout.")
    checkpoint_every: int = setting(50, "Checkpoint every this many episodes (and on Ctrl-C).")
    threads: int = setting(1, "Torch CPU threads.")

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name, low in _AT_LEAST.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise WalkerInputError(f"{option(name)} must be an integer, not {v!r}")
            if v < low:
                raise WalkerInputError(f"{option(name)} must be >= {low}, not {v}")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise WalkerInputError(f"--hidden must list one or more positive layer sizes, not "
                                   f"{','.join(map(str, self.hidden))!r}")
        if self.epsilon_decay_episodes is not None and self.epsilon_decay_episodes < 1:
            raise WalkerInputError(f"--epsilon-decay-episodes must be >= 1, not {self.epsilon_decay_episodes}")
        if self.learning_rate_end is not None and not (_is_number(self.learning_rate_end)
                                                       and math.isfinite(self.learning_rate_end)
                                                       and self.learning_rate_end > 0):
            raise WalkerInputError(f"--lr-end must be > 0, not {self.learning_rate_end!r}")
        for name in _IN_UNIT_INTERVAL:
            v = getattr(self, name)
            if not (_is_number(v) and 0.0 <= v <= 1.0):
                raise WalkerInputError(f"{option(name)} must lie in [0, 1], not {v!r}")
        for name in _POSITIVE:
            v = getattr(self, name)
            if not (_is_number(v) and math.isfinite(v) and v > 0):
                raise WalkerInputError(f"{option(name)} must be > 0, not {v!r}")
        for name in _NOT_NEGATIVE:
            v = getattr(self, name)
            if not (_is_number(v) and math.isfinite(v) and v >= 0):
                raise WalkerInputError(f"{option(name)} must be >= 0, not {v!r}")

    @classmethod
    def for_head(cls, head: str, **settings) -> "DQNConfig":
        """The config for training ``head`` (:func:`head_name`): ``settings`` as given, the others at
        that head's defaults (:data:`HEAD_DEFAULTS`)."""
        return cls(**{**HEAD_DEFAULTS[head], **settings})

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @staticmethod
    def from_dict(d: dict) -> "DQNConfig":
        known = {f.name for f in fields(DQNConfig)}
        unknown = set(d) - known
        if unknown:
            raise WalkerInputError(f"unknown DQN setting(s): {', '.join(sorted(unknown))}")
        return DQNConfig(**d)

    def learning_rate_at(self, episode: int) -> float:
        """Adam's step size during 0-based ``episode``: linear from ``learning_rate`` to ``learning_rate_end``."""
        if self.learning_rate_end is None:
            return self.learning_rate
        frac = min(episode / max(self.episodes - 1, 1), 1.0)
        return self.learning_rate + frac * (self.learning_rate_end - self.learning_rate)

    def epsilon(self, episode: int) -> float:
        """Epsilon of 0-based ``episode``: linear from start to end over the decay episodes."""
        span = self.epsilon_decay_episodes or self.episodes
        if span <= 1:
            return self.epsilon_end
        frac = min(episode / (span - 1), 1.0)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)


def option(name: str) -> str:
    """The ``walker train-dqn`` option of setting ``name`` (``learning_rate`` -> ``--lr``)."""
    flag = next(f for f in dataclasses.fields(DQNConfig) if f.name == name).metadata.get("flag")
    return flag or "--" + name.replace("_", "-")


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)
