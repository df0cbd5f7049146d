"""Option groups shared by the commands (geometry and physics, gait rules, run outputs).

A group is a decorator that adds its options to a command's signature and hands the command the
object they build instead: ``@physics_options`` gives ``geometry`` and ``params``; ``@rules_options``
gives ``rules``. Commands then declare only their own options.
"""

import functools
import inspect
from enum import Enum
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer


class DetachmentRule(str, Enum):
    commanded = "commanded"
    all = "all"


class OutputFormat(str, Enum):
    text = "text"
    json = "json"


def choice_enum(name: str, values) -> type[Enum]:
    """A str Enum of ``values`` for a typer option; give the option ``**choice_of(enum, what)``."""
    return Enum(name, {v: v for v in values}, type=str)


def choice_of(enum: type[Enum], what: str) -> dict:
    """``typer.Option`` arguments that check a choice ourselves: typer's own check words it in
    pydantic's terms ("Value error, ...") and suggests nothing; ours says "did you mean ...?"."""
    values = [e.value for e in enum]

    def parse(text):
        from gait_search.setting_fields import check_choice

        if isinstance(text, enum):
            return text
        try:
            check_choice(text, values, what)
        except Exception as exc:  # WalkerInputError -> typer's one-line usage error
            raise typer.BadParameter(str(exc)) from None
        return enum(text)

    return {"parser": parse, "metavar": "|".join(values)}


def _option_group(options: dict[str, tuple], provides: tuple[str, ...], build: Callable[[dict], dict]):
    """Decorator factory: add ``options`` (name -> (annotation, default)) and pass ``build(values)``."""

    def decorate(func):
        sig = inspect.signature(func)
        own = [p for p in sig.parameters.values() if p.name not in provides]
        extra = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)
                 for name, (annotation, default) in options.items()]

        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            values = {name: kwargs.pop(name) for name in options}
            kwargs.update(build(values))
            return func(*args, **kwargs)

        own_pos = [p for p in own if p.kind != inspect.Parameter.KEYWORD_ONLY]
        own_kw = [p for p in own if p.kind == inspect.Parameter.KEYWORD_ONLY]
        params = own_pos + own_kw + extra
        del wrapper.__wrapped__
        wrapper.__signature__ = sig.replace(parameters=params)
        wrapper.__annotations__ = {p.name: p.annotation for p in params}
        return wrapper

    return decorate


_PHYSICS = {
    "geometry_file": (Annotated[Optional[Path], typer.Option(
        "--geometry", help="Cirrus layout file (default: Larson's 14-cirrus layout, built in).",
        rich_help_panel="Model")], None),
    "eta": (Annotated[Optional[float], typer.Option(help="Translational friction \\[default: 20].",
                                                    rich_help_panel="Model")], None),
    "spring_constant": (Annotated[Optional[float], typer.Option(
        help="Hooke constant of attached cirri \\[default: 2].", rich_help_panel="Model")], None),
    "cirrus_force": (Annotated[Optional[float], typer.Option(
        help="Propulsive force of a moving cirrus \\[default: 1].", rich_help_panel="Model")], None),
    "detachment_length": (Annotated[Optional[float], typer.Option(
        help="Stretch beyond which an attached cirrus lets go \\[default: 0.5].", rich_help_panel="Model")], None),
    "detachment": (Annotated[DetachmentRule, typer.Option(
        help="Stretch-release rule: only the commanded cirrus, or all.", rich_help_panel="Model",
        **choice_of(DetachmentRule, "the detachment rule"))],
        DetachmentRule.commanded),
    "p_switch": (Annotated[float, typer.Option(help="Probability that a commanded toggle succeeds.",
                                               rich_help_panel="Model")], 1.0),
    "allow_unstable": (Annotated[bool, typer.Option(
        "--allow-unstable", help="Run a parameter set whose explicit step is unstable (N·k/eta >= 2: the cell "
                                 "flies off), to see the blow-up; refused by default.", rich_help_panel="Model")],
        False),
}


def build_model(values: dict) -> dict:
    from walker.geometry import load_geometry
    from walker.params import WalkerParams

    geometry = load_geometry(values.pop("geometry_file"))
    detachment = values.pop("detachment", DetachmentRule.commanded)
    allow_unstable = values.pop("allow_unstable", False)
    given = {k: v for k, v in values.items() if v is not None}
    params = WalkerParams(detachment=getattr(detachment, "value", detachment), **given)
    why = params.check_model(geometry, allow_unstable)  # refused unless --allow-unstable
    if why:
        from gait_search.cli import warn

        warn(f"unstable parameters (--allow-unstable): {why}")
    return {"geometry": geometry, "params": params}


def physics_options(func=None, *, extra: dict | None = None, without: tuple[str, ...] = ()):
    """Add ``--geometry`` and the physics options; the command receives ``geometry`` and ``params``.

    ``extra`` adds more ``WalkerParams`` fields as options (e.g. the noisy walker's P10/P01);
    ``without`` leaves some out (the noisy walker has no ``detachment``: its rule is always ``all``).
    A command that declares an ``allow_unstable`` parameter receives ``--allow-unstable`` too (a
    sweep checks its swept model values with it).
    """
    options = {k: v for k, v in dict(_PHYSICS, **(extra or {})).items() if k not in without}

    def deco(f):
        if "allow_unstable" not in inspect.signature(f).parameters:
            return _option_group(options, ("geometry", "params"), build_model)(f)

        def build(values):
            flag = values.get("allow_unstable", False)
            return dict(build_model(values), allow_unstable=flag)

        return _option_group(options, ("geometry", "params", "allow_unstable"), build)(f)

    return deco(func) if func is not None else deco


_RULES = {
    "min_attached": (Annotated[int, typer.Option(
        help="Gait rule: at least this many cirri stay attached after every command (0 = off).",
        rich_help_panel="Gait rules")], 3),
    "repeat": (Annotated[bool, typer.Option(
        "--allow-repeat/--no-repeat", help="Gait rule: may the same leg be commanded twice in a row?",
        rich_help_panel="Gait rules")], False),
    "max_legs": (Annotated[int, typer.Option(
        help="Gait rule: at most this many cirri commanded in one step (1 = the study's one leg per step; "
             "K > 1 allows joint commands, and the empty command, 1..N).", rich_help_panel="Gait rules")], 1),
}


def build_rules(values: dict) -> dict:
    from walker.errors import WalkerInputError
    from walker.gait import GaitRules

    if values["min_attached"] < 0:
        raise WalkerInputError(f"--min-attached must be >= 0, not {values['min_attached']}")
    if values["max_legs"] < 1:
        raise WalkerInputError(f"--max-legs must be >= 1, not {values['max_legs']}")
    return {"rules": GaitRules(values["min_attached"], not values["repeat"], values["max_legs"])}


def check_rules_fit(rules, geometry) -> None:
    """Refuse rules the layout cannot meet (``--max-legs`` above its number of cirri)."""
    from walker.errors import WalkerInputError

    if rules.max_legs > geometry.n_cirri:
        raise WalkerInputError(f"--max-legs must be 1..{geometry.n_cirri} for layout {geometry.name} "
                               f"({geometry.n_cirri} cirri), not {rules.max_legs}")


def rules_options(func):
    """Add the gait-rule options; the command receives ``rules``. Under ``@physics_options`` the
    rules are checked against the loaded layout before the command runs."""

    @functools.wraps(func)
    def checked(*args, **kwargs):
        if kwargs.get("geometry") is not None:
            check_rules_fit(kwargs["rules"], kwargs["geometry"])
        return func(*args, **kwargs)

    return _option_group(_RULES, ("rules",), build_rules)(checked)


def parse_int_list(text: str, what: str) -> list[int]:
    """``"12,3, 2 14"`` -> ``[12, 3, 2, 14]`` (commas or whitespace; a trailing comma is allowed).
    An empty field before another comma (``12,,3``, ``,12``) is refused: it is a typo, not a leg."""
    from walker.errors import WalkerInputError

    fields = text.split(",")
    empty = [i + 1 for i, field in enumerate(fields[:-1]) if not field.strip()]
    if empty:
        raise WalkerInputError(f"{what}: comma-separated field {empty[0]} of {len(fields)} is empty "
                               "(a doubled or stray comma?)")
    parts = text.replace(",", " ").split()
    values = []
    for p in parts:
        try:
            values.append(int(p))
        except ValueError:
            raise WalkerInputError(f"{what}: {p!r} is not an integer") from None
    return values


MAX_SEED = 2**63 - 1


def check_seed(seed: int | None, option: str = "--seed") -> None:
    """Refuse a seed no generator takes (numpy's seeds are >= 0; torch's fit 64 bits)."""
    from walker.errors import WalkerInputError

    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise WalkerInputError(f"{option} must be an integer 0..2^63-1, not {seed}")


def format_seconds(seconds: float) -> str:
    """A measured time for people: ``0.28 ms`` below a second, ``1.52 s`` above."""
    return f"{seconds * 1e3:.2f} ms" if seconds < 1.0 else f"{seconds:.2f} s"


class RunOptions:
    """What every planner command shares: horizon, seed and where the results go."""

    def __init__(self, steps: int, seed: int, out, overwrite: bool, animation: bool, fps: int, frames=None):
        self.steps, self.seed, self.out, self.overwrite, self.animation, self.fps = steps, seed, out, overwrite, \
            animation, fps
        self.frames = frames  # "A:B": the steps the pictures show (None: all, or the last 200 of a longer walk)


_RUN = {
    "steps": (Annotated[int, typer.Option(help="Horizon: number of commands.", rich_help_panel="Run")], 20),
    "seed": (Annotated[int, typer.Option(help="Seed of every random choice (same seed, same files).",
                                         rich_help_panel="Run")], 0),
    "out": (Annotated[Optional[Path], typer.Option(
        help="Result folder \\[default: a new folder under outputs/].", rich_help_panel="Run")], None),
    "overwrite": (Annotated[bool, typer.Option(help="Allow --out to hold a previous run.",
                                               rich_help_panel="Run")], False),
    "no_animation": (Annotated[bool, typer.Option("--no-animation", help="Skip animation.gif (the other files are written).",
                                                  rich_help_panel="Run")], False),
    "fps": (Annotated[int, typer.Option(help="Animation frames per second.", rich_help_panel="Run")], 10),
    "frames": (Annotated[Optional[str], typer.Option(
        help="Steps the pictures show, A:B: frames A to B-1 (frame t = the state after step t; negative counts "
             "from the end) \\[default: all; the last 200 steps of a longer walk].", rich_help_panel="Run")], None),
}


def build_run(values: dict) -> dict:
    from walker.errors import WalkerInputError

    if values["steps"] < 1:
        raise WalkerInputError(f"--steps must be >= 1, not {values['steps']}")
    if values["fps"] < 1:
        raise WalkerInputError(f"--fps must be >= 1, not {values['fps']}")
    check_seed(values["seed"])
    if values["frames"] is not None:  # checked against the horizon before anything is planned or written
        from walker.render.canvas import frame_window

        frame_window(values["frames"], values["steps"] + 1)
    return {"run": RunOptions(values["steps"], values["seed"], values["out"], values["overwrite"],
                              not values["no_animation"], values["fps"], values["frames"])}


run_options = _option_group(_RUN, ("run",), build_run)


def planner_command(func):
    """All option groups of a planner command: run, model, gait rules."""
    return run_options(physics_options(rules_options(func)))


def settings_options(config: type, panel: str = "Planner"):
    """Option group generated from a settings dataclass: one option per field, with the field's help
    text and default (``--name/--no-name`` for booleans, a choice for text fields with choices);
    the command receives ``settings``, an instance of ``config`` (validated by it)."""
    import dataclasses

    from gait_search.setting_fields import type_of

    options = {}
    enums = {}
    for f in dataclasses.fields(config):
        kind = type_of(config, f.name)
        flag = f.metadata.get("flag") or "--" + f.name.replace("_", "-")
        choices = f.metadata.get("choices")
        default = f.default
        if kind is bool:
            decls = (f"{flag}/--no-{flag[2:]}",)
        else:
            decls = (flag,)
        if choices:
            kind = enums[f.name] = choice_enum(f.name.title().replace("_", ""), choices)
            default = kind(default)
        checked = choice_of(kind, f.name.replace("_", " ")) if choices else {}
        options[f.name] = (Annotated[kind, typer.Option(*decls, help=f.metadata.get("help", ""),
                                                        rich_help_panel=panel, **checked)], default)

    def build(values: dict) -> dict:
        plain = {k: getattr(v, "value", v) if k in enums else v for k, v in values.items()}
        return {"settings": config(**plain)}

    return _option_group(options, ("settings",), build)
