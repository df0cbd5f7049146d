"""The settings of every planner, as frozen dataclasses (numba-free, so the CLI can import them).

Each field is made with :func:`gait_search.setting_fields.setting`: its default, its help text (the
``--help`` of the option generated from it) and, for text settings, its choices. Each dataclass
checks itself in ``__post_init__``; the planners, the CLI, ``walker sweep --vary/--set`` and
``walker compare --set`` all build settings through these classes, so a setting is described and
validated once. The planner registry (:mod:`gait_search.registry`) maps names to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from walker.errors import WalkerInputError
from gait_search.setting_fields import check_choice, setting

LEAF_MODES = ("zero", "committed", "rollout", "greedy", "learned")
FINAL_CHOICES = ("visits", "value", "best")
BACKUPS = ("mean", "max")
PLAN_COMPLETIONS = ("greedy", "none")
GREEDY_SCORES = ("lagged", "immediate")
TIE_RULES = ("random", "lowest")


def _at_least(value, low, what: str) -> None:
    if value < low:
        raise WalkerInputError(f"{what} must be >= {low}, not {value}")


@dataclass(frozen=True)
class MCTSConfig:
    """Settings of the rolling-horizon MCTS. The defaults were chosen by sweeps on the default layout
    at the study's budget (depth 4, 100 simulations per step); see the README.

    ``leaf`` values: ``zero`` (the study's), ``committed`` (the displacement the forces in place will
    still produce: exact, as a command acts two steps later), ``rollout`` (``rollout_depth`` random
    legal commands, then the committed part) or ``greedy`` (the lag-aware greedy policy down to the
    depth limit plus ``rollout_depth`` steps: every leaf valued over the same span; slower, the
    strongest) or ``learned`` (the committed part plus the steps left times a value network trained
    offline on larson14, :mod:`gait_search.value`; one-leg commands, no chance nodes). ``exploration`` is the UCB1 constant on sibling-normalised values (free of the
    reward scale); large values make the search nearly breadth-first, which suits this
    deterministic, deceptive objective. The ``max`` backup suits a deterministic model: a good
    path is not averaged away.

    ``plan_completion``: ``greedy`` (the default) keeps an incumbent complete plan, started as the
    lag-aware greedy gait; after each search every root child's best stored path, completed greedily
    to the horizon, replaces it if its exact return is larger, and the incumbent's first command is
    executed (Bertsekas' fortified rollout: never worse than greedy, and more simulations only add
    candidates). ``none`` executes the root choice of the depth-limited search (``final``), the
    behaviour before; more simulations then optimise the window and can make the gait worse.
    """

    depth: int = setting(4, "Search depth (commands looked ahead).")
    simulations: int = setting(100, "Simulations per step.")
    time_budget: Optional[float] = setting(None, "Seconds of search per step (instead of --simulations).")
    exploration: float = setting(4.0, "UCB1 constant on normalised values.")
    gamma: float = setting(1.0, "Discount inside the tree.")
    leaf: str = setting("committed", "Leaf evaluation.", choices=LEAF_MODES)
    rollout_depth: int = setting(4, "Rollout length (leaf rollout/greedy).")
    final: str = setting("best", "Root choice: most visits, best mean, best return.", choices=FINAL_CHOICES)
    backup: str = setting("max", "Node value: mean or max of the returns through it.", choices=BACKUPS)
    reuse: bool = setting(True, "Keep the subtree below the command taken.")
    plan_completion: str = setting("greedy", "greedy: execute the best complete plan (search paths completed "
                                   "greedily); none: the root choice alone.", choices=PLAN_COMPLETIONS)
    candidates: int = setting(6, "Root children (best first) whose paths are completed per step; 0: all.")
    chance: bool = setting(False, "Chance nodes for the toggle outcomes when 0 < p_switch < 1: a command's value is "
                           "the expectation over its toggle succeeding or failing.")

    def __post_init__(self) -> None:
        _at_least(self.depth, 1, "depth")
        if self.time_budget is None:
            _at_least(self.simulations, 1, "simulations")
        elif not self.time_budget > 0:
            raise WalkerInputError(f"time budget must be > 0 seconds, not {self.time_budget}")
        _at_least(self.exploration, 0, "exploration")
        if not 0 < self.gamma <= 1:
            raise WalkerInputError(f"gamma must lie in (0, 1], not {self.gamma}")
        check_choice(self.leaf, LEAF_MODES, "leaf evaluation")
        check_choice(self.final, FINAL_CHOICES, "final choice")
        check_choice(self.backup, BACKUPS, "backup")
        check_choice(self.plan_completion, PLAN_COMPLETIONS, "plan completion")
        _at_least(self.candidates, 0, "candidates")
        _at_least(self.rollout_depth, 0, "rollout depth")


@dataclass(frozen=True)
class BeamConfig:
    """Beam search: keep the ``width`` best command sequences at every step.

    The default width depends on the cap on legs per command: :data:`BEAM_WIDTH` sequences with one
    leg per step, :data:`JOINT_BEAM_WIDTH` when a command may hold several, where every state has up
    to 2^14 children (width 10 already reaches the best known joint gaits on larson14; see the README).
    """

    width: Optional[int] = setting(None, "Sequences kept per step [default: 1000 for one-leg commands, 10 with --max-legs > 1].")

    def __post_init__(self) -> None:
        if self.width is not None and self.width < 1:
            raise WalkerInputError(f"beam width must be >= 1, not {self.width}")

    def resolved_width(self, rules) -> int:
        """The width used under ``rules`` (:class:`walker.gait.GaitRules`): as given, or by default
        wide for one leg per command and narrow for sets of legs, whose children are far more."""
        if self.width is not None:
            return self.width
        return BEAM_WIDTH if rules.one_leg else JOINT_BEAM_WIDTH


BEAM_WIDTH, JOINT_BEAM_WIDTH = 1000, 10


@dataclass(frozen=True)
class GreedyConfig:
    """One-step greedy: ``lagged`` ranks a command by the displacement it causes (two steps later);
    ``immediate`` by the step's own reward, the study's planner (with ``ties=lowest``)."""

    score: str = setting("lagged", "lagged: the displacement the command causes; immediate: the study's.",
                         choices=GREEDY_SCORES)
    ties: str = setting("random", "Tie-breaking: random (from the seed) or lowest leg.", choices=TIE_RULES)

    def __post_init__(self) -> None:
        check_choice(self.score, GREEDY_SCORES, "greedy score")
        check_choice(self.ties, TIE_RULES, "tie rule")


@dataclass(frozen=True)
class RandomConfig:
    """A uniformly random legal command at every step (no settings)."""


@dataclass(frozen=True)
class DQNPlayConfig:
    """A trained DQN (``walker train-dqn``) rolled out greedily."""

    model: str = setting("", "The model.pt of a trained DQN.")


COVARIANCES = ("diagonal", "full")


@dataclass(frozen=True)
class CMAESConfig:
    """CMA-ES (pycma) over the whole gait: a T x N matrix of per-step leg preferences, decoded by the
    legal argmax (the most preferred command the gait rules allow at each step).

    ``covariance``: ``diagonal`` (separable CMA-ES, pycma's ``CMA_diagonal``: cost linear in the
    T x N dimensions, the fast default) or ``full`` (the full covariance matrix: its
    eigendecompositions dominate beyond ~100 dimensions, i.e. from about 8 steps on).
    """

    population: int = setting(50, "Candidate gaits per generation (pycma's popsize).")
    evaluations: int = setting(10000, "Gait evaluations in all, in whole generations (pycma's maxfevals).")
    covariance: str = setting("diagonal", "diagonal: separable CMA-ES (fast); full: the full covariance.",
                              choices=COVARIANCES)

    def __post_init__(self) -> None:
        _at_least(self.population, 2, "population")
        _at_least(self.evaluations, self.population, "evaluations (at least one generation)")
        check_choice(self.covariance, COVARIANCES, "covariance")
