"""The planner registry: name -> settings dataclass -> run.

Every planner the tool knows is one :class:`Planner` entry below. The entry names its settings
dataclass (:mod:`gait_search.configs`: defaults, help text, validation) and the function that
runs it, ``run(problem, config, seed, progress) -> Plan``, as ``"module:function"`` so that
nothing heavy is imported until a plan is made. From these entries come the planner commands of
the CLI (``walker mcts``, ``walker beam``, ...: one option per setting), the names and types that
``walker sweep --vary/--set`` and ``walker compare --set`` accept, and the cells that sweeps and
comparisons run. Adding a planner means adding its settings class and one entry here.

>>> get("beam").make(width="300")
BeamConfig(width=300)
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import typing
from dataclasses import dataclass, field
from typing import Callable

from walker.errors import WalkerInputError
from gait_search import configs
from gait_search.setting_fields import type_of

HORIZON = "steps"  # the one setting every planner has; it belongs to the problem, not the planner

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


@dataclass(frozen=True)
class Planner:
    """One planner: its name, settings class, run function and how its result folder is labelled.

    Attributes:
        name: the command and registry name.
        summary: one line for ``walker --help`` and the command's help.
        config: the settings dataclass.
        run: ``"module:function"``; the function is ``f(problem, config, seed, progress) -> Plan``.
        label: result-folder label from the settings and the problem
            (``mcts_larson14_k1_<label>_steps20_seed0``, :func:`gait_search.naming.folder_name`).
        command: whether the CLI offers it as ``walker NAME`` (the DQN has its own commands).
        warm_up: small settings that load every kernel the planner uses (sweeps call it in each worker).
    """

    name: str
    summary: str
    config: type
    run: str
    label: Callable[[object, object], str]
    command: bool = True
    warm_up: dict = field(default_factory=dict)

    def settings(self) -> list[str]:
        """The names of the planner's own settings, in declaration order."""
        return [f.name for f in dataclasses.fields(self.config)]

    def defaults(self) -> dict:
        return dataclasses.asdict(self.config())

    def convert(self, name: str, value, what: str = "--set"):
        """``value`` (text or typed) as the type of setting ``name``; unknown names are refused."""
        if name == HORIZON:
            return typed_value(int, name, value, what)
        if name not in self.settings():
            raise WalkerInputError(f"{what}: {self.name} has no setting {name!r}; valid names: "
                                   f"{', '.join(self.settings() + [HORIZON])}")
        return typed_value(type_of(self.config, name), name, value, what)

    def make(self, **settings):
        """The validated settings object; values may be text (converted by type) or typed."""
        typed = {k: self.convert(k, v) for k, v in settings.items()}
        return self.config(**typed)

    def plan(self, problem, config=None, seed: int | None = 0, progress=None):
        """Run the planner on ``problem`` (``config`` an instance of its settings class or a dict)."""
        if config is None:
            config = self.config()
        elif isinstance(config, dict):
            config = self.make(**config)
        module, _, function = self.run.partition(":")
        return getattr(importlib.import_module(module), function)(problem, config, seed, progress)


def typed_value(kind, name: str, value, what: str):
    """``value`` (text or already typed) as ``kind`` (``int``, ``float``, ``bool``, ``str`` or an
    ``Optional`` of one): how sweeps and ``--set`` read every setting and model parameter."""
    optional = typing.get_origin(kind) is typing.Union and type(None) in typing.get_args(kind)
    if optional:
        kind = next(a for a in typing.get_args(kind) if a is not type(None))
    text = value.strip() if isinstance(value, str) else None
    if optional and (value is None or (text is not None and text.lower() in ("", "none"))):
        return None
    try:
        if kind is bool:
            if text is None:
                return bool(value)
            if text.lower() in _TRUE:
                return True
            if text.lower() in _FALSE:
                return False
            raise ValueError
        if kind is int:
            if text is None and isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(text if text is not None else value)
        if kind is float:
            out = float(text if text is not None else value)
            if not math.isfinite(out):
                raise ValueError
            return out
        return str(value).strip()
    except (TypeError, ValueError):
        noun = {bool: "true or false", int: "an integer", float: "a number"}.get(kind, "a string")
        raise WalkerInputError(f"{what}: {name} must be {noun + (' or none' if optional else '')}, "
                               f"not {value!r}") from None


REGISTRY: dict[str, Planner] = {p.name: p for p in (
    Planner("mcts", "Rolling-horizon, depth-limited MCTS: the gait that carries the cell farthest in x.",
            configs.MCTSConfig, "gait_search.mcts.driver:mcts_plan", lambda c, p: f"depth{c.depth}",
            warm_up={"depth": 2, "simulations": 8}),
    Planner("beam", "Beam search (batched physics): the optimality yardstick.",
            configs.BeamConfig, "gait_search.beam:beam_plan", lambda c, p: f"width{c.resolved_width(p.rules)}",
            warm_up={"width": 4}),
    Planner("greedy", "One-step greedy planner.", configs.GreedyConfig, "gait_search.beam:greedy_plan",
            lambda c, p: c.score),
    Planner("random", "A uniformly random legal gait.", configs.RandomConfig, "gait_search.random_gait:random_plan",
            lambda c, p: "legal"),
    Planner("cmaes", "CMA-ES (pycma) over per-step leg preferences, decoded by the legal argmax.",
            configs.CMAESConfig, "gait_search.cmaes:cmaes_plan", lambda c, p: f"evals{c.evaluations}",
            warm_up={"population": 4, "evaluations": 8}),
    Planner("dqn", "A trained DQN, rolled out greedily.", configs.DQNPlayConfig, "gait_search.registry:play_dqn",
            lambda c, p: "model", command=False),
)}


def names(commands_only: bool = False) -> list[str]:
    return [n for n, p in REGISTRY.items() if p.command or not commands_only]


def get(name: str, what: str = "planner") -> Planner:
    """The registry entry of ``name``; an unknown name is refused with the nearest known one."""
    if name in REGISTRY:
        return REGISTRY[name]
    import difflib

    near = difflib.get_close_matches(str(name), list(REGISTRY), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise WalkerInputError(f"unknown {what} {name!r}: choose one of {', '.join(REGISTRY)}{hint}")


def require_torch():
    """``gait_search.dqn.play`` (the DQN imports torch); a clear error if torch is not installed."""
    try:
        from gait_search.dqn import play
    except ModuleNotFoundError as exc:
        if exc.name == "torch":
            raise WalkerInputError("--dqn needs torch: pip install torch==2.13.0 (see the README)") from None
        raise
    return play


def play_dqn(problem, config: configs.DQNPlayConfig, seed: int | None = 0, progress=None):
    """The ``dqn`` entry's run: the greedy rollout of ``config.model`` on ``problem``."""
    plan = require_torch()(config.model, problem, seed)
    if progress is not None:
        progress(problem.steps, problem.steps)
    return plan
