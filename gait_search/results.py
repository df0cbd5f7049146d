"""The planners' result folder: its format, how it is written, loaded and replayed.

A result folder holds ``result.json``, ``sequence.txt``, ``coordinates.csv``, ``analysis.json``,
``trajectory.png``, ``gait_diagram.png`` and ``animation.gif``. The data files come first, so a run
interrupted while its animation renders keeps them. Every file is written atomically
(:mod:`walker.io`) and the folder is built whole, beside its place, then renamed into it
(:mod:`walker.folders`; where it goes: :mod:`gait_search.out_dirs`). For a given seed every file is byte-identical from run to run, except the
measured ``search_seconds`` in ``result.json``. ``result.json`` is self-contained (it embeds the
layout), so any saved result can be replayed or re-rendered without the files that made it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import walker
from walker import io
from walker.commands import (command_legs, commands_as_lists, commands_from_legs, commands_from_lists,
                             format_command, one_leg_view)
from walker.errors import WalkerInputError
from walker.gait import encode
from walker.geometry import Geometry, parse_geometry
from gait_search.analysis import analyze_plan
from gait_search.plan import Plan
from gait_search.reference import reference_record

from gait_search.out_dirs import (DEFAULT_OUTPUT_ROOT, RESULT_FILES, check_creatable, clear_leftover,  # noqa: F401
                                  prepare_out_dir, replaces, write_beside)
RESULT_KEYS = ("distance_x", "x", "y", "theta", "planner", "settings", "rules", "params", "geometry",
               "seed", "version", "search_seconds")

# -- sequence.txt (the study's format) -------------------------------------------------------------

def format_sequence(planner: str, legs, modes, x, y, commands=None) -> str:
    """``Trajectory MCTS:``, one ``State: [...], Action: legK`` line per step (the state before the
    action), a blank line, ``Coordinates:`` and one ``(x, y)`` line per state (T+1, index 0 the start)
    relative to the start, six decimals. With joint ``commands`` (bitmasks) the action is
    ``leg1+leg2+leg5``, or ``none`` for the empty command."""
    n = len(modes[0])
    actions = [f"leg{int(leg)}" for leg in legs] if commands is None else [format_command(int(c), n) for c in commands]
    lines = [f"Trajectory {planner.upper()}:"]
    for t, action in enumerate(actions):
        state = ", ".join(str(int(m)) for m in modes[t])
        lines.append(f"State: [{state}], Action: {action}")
    lines += ["", "Coordinates:"]
    x0, y0 = float(x[0]), float(y[0])
    lines += [f"({float(xi) - x0:.6f}, {float(yi) - y0:.6f})" for xi, yi in zip(x, y)]
    return "\n".join(lines) + "\n"


_STATE_LINE = re.compile(r"^State:\s*\[([0-9,\s]*)\],\s*Action:\s*(leg\d+(?:\+leg\d+)*|none)\s*$")
_COORD_LINE = re.compile(r"^\(\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\)\s*$")


def parse_sequence(text: str, source: str = "sequence.txt") -> dict:
    """Parse ``sequence.txt`` back: ``planner``, ``states`` (mode lists), ``commands`` (a list per step
    of 1-based legs, ``[]`` for ``none``), ``legs`` (the leg of each step, or ``None`` when some
    step is not exactly one leg) and ``coordinates``."""
    lines = text.splitlines()
    if not lines or not lines[0].startswith("Trajectory ") or not lines[0].endswith(":"):
        raise WalkerInputError(f"{source}:1: expected a 'Trajectory NAME:' line")
    planner = lines[0][len("Trajectory "):-1]
    states, commands, coords = [], [], []
    i = 1
    while i < len(lines) and lines[i].strip():
        m = _STATE_LINE.match(lines[i].strip())
        if m is None:
            raise WalkerInputError(f"{source}:{i + 1}: expected 'State: [...], Action: legK' (or leg1+leg2, none)")
        states.append([int(v) for v in m.group(1).split(",") if v.strip()])
        action = m.group(2)
        commands.append([] if action == "none" else [int(a[3:]) for a in action.split("+")])
        i += 1
    i += 1
    if i >= len(lines) or lines[i].strip() != "Coordinates:":
        raise WalkerInputError(f"{source}:{i + 1}: expected 'Coordinates:'")
    for j in range(i + 1, len(lines)):
        if not lines[j].strip():
            continue
        m = _COORD_LINE.match(lines[j].strip())
        if m is None:
            raise WalkerInputError(f"{source}:{j + 1}: expected '(x, y)'")
        coords.append((float(m.group(1)), float(m.group(2))))
    legs = [c[0] for c in commands] if all(len(c) == 1 for c in commands) else None
    return {"planner": planner, "states": states, "commands": commands, "legs": legs, "coordinates": coords}


# -- coordinates.csv -------------------------------------------------------------------------------

COMMAND_COLUMN = "command_into_row"  # coordinates.csv's last column: the command that led into the row


def format_coordinates_csv(legs, x, y, theta, gait_states, commands=None, n: int | None = None) -> str:
    """One row per state t = 0..T: ``step, x, y, theta, gait_state, command_into_row``.

    Row t is the state after step t, and its last column is the command of step t, the one that
    led *into* that row (``sequence.txt`` pairs a state with the command *after* it): a 1-based
    leg (``10``), or with joint ``commands`` (bitmasks of ``n`` cirri) the legs joined by ``+``
    (``1+2+5``); ``0`` for the empty command and on row 0. Coordinates are absolute, at full
    precision."""
    cells = [str(int(v)) for v in legs] if commands is None else \
        ["+".join(map(str, command_legs(int(c), n))) or "0" for c in commands]
    rows = [f"step,x,y,theta,gait_state,{COMMAND_COLUMN}"]
    for t in range(len(x)):
        what = cells[t - 1] if t > 0 else "0"
        rows.append(f"{t},{float(x[t])!r},{float(y[t])!r},{float(theta[t])!r},{int(gait_states[t])},{what}")
    return "\n".join(rows) + "\n"


# -- result.json -------------------------------------------------------------------------------------

def load_result(path: str | Path) -> dict:
    """Read and check a ``result.json``; errors name the file and the missing or bad key."""
    data = io.read_json(path)
    if not isinstance(data, dict):
        raise WalkerInputError(f"{path}: a result file holds a JSON object")
    for key in RESULT_KEYS:
        if key not in data:
            raise WalkerInputError(f"{path}: missing key {key!r}")

    def numbers(v) -> bool:
        return isinstance(v, list) and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v)

    if "legs" not in data and "commands" not in data:
        raise WalkerInputError(f"{path}: missing key 'commands' (or 'legs')")
    if "legs" in data and (not isinstance(data["legs"], list) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in data["legs"])):
        raise WalkerInputError(f"{path}: 'legs' must be a list of integers")
    if "commands" in data and (not isinstance(data["commands"], list) or not all(
            isinstance(c, list) for c in data["commands"])):
        raise WalkerInputError(f"{path}: 'commands' must be a list with one list of legs per step")
    for key in ("x", "y", "theta"):
        if not numbers(data[key]):
            raise WalkerInputError(f"{path}: {key!r} must be a list of numbers")
    if not isinstance(data["params"], dict):
        raise WalkerInputError(f"{path}: 'params' must be an object of model parameters")
    seed = data["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise WalkerInputError(f"{path}: 'seed' must be an integer or null")
    return data


def result_commands(result: dict, n: int, source: str = "result.json") -> list[int]:
    """A loaded result's commands as bitmasks (from ``commands``, or ``legs`` in older files); a
    file holding both must have them agree."""
    try:
        if "commands" not in result:
            return commands_from_legs(result["legs"], n)
        commands = commands_from_lists(result["commands"], n, "'commands'")
        if "legs" in result and commands_from_legs(result["legs"], n) != commands:
            raise WalkerInputError("'legs' and 'commands' disagree")
        return commands
    except WalkerInputError as exc:
        raise WalkerInputError(f"{source}: {exc}") from None


def result_path(path: str | Path) -> Path:
    """``path`` itself, or the ``result.json`` inside it when it is a result folder; the unfinished
    folder of a killed run (``.NAME.partial``, :mod:`walker.folders`) is refused."""
    from walker.folders import is_partial

    path = Path(path)
    if is_partial(path.absolute()):
        raise WalkerInputError(f"{path}: is the unfinished folder of a run that was killed (or is still "
                               "running), not a result")
    return path / "result.json" if path.is_dir() else path


def replay_result(path: str | Path):
    """Load a ``result.json`` (or the folder holding it) and re-simulate it: ``(result, geometry,
    params, states)``.

    ``states`` is the (T+1, S) array of :func:`walker.commands.simulate_commands` of the file's
    commands (``commands``, or ``legs`` in older files). The replayed centre
    must match the stored ``x`` to 1e-9 (relative for large values), else the file was made by
    another model; every problem raises :class:`WalkerInputError` naming the file.
    """
    from walker.commands import simulate_commands
    from walker.params import WalkerParams

    path = result_path(path)
    result = load_result(path)
    geometry = result_geometry(result, str(path))
    try:
        params = WalkerParams(**result["params"])
    except (TypeError, WalkerInputError) as exc:
        raise WalkerInputError(f"{path}: 'params': {exc}") from None
    commands = result_commands(result, geometry.n_cirri, str(path))
    try:
        states = simulate_commands(commands, geometry, params, seed=result["seed"])
    except WalkerInputError as exc:
        raise WalkerInputError(f"{path}: {exc}") from None
    from walker.layout import CX, CY, THETA

    for key, column in (("x", CX), ("y", CY), ("theta", THETA)):
        stored = np.asarray(result[key], dtype=np.float64)
        if stored.shape[0] != states.shape[0]:
            raise WalkerInputError(f"{path}: {key!r} holds {stored.shape[0]} values but the {len(commands)} commands "
                                   f"give {states.shape[0]} states")
        replayed = states[:, column]
        if not np.isfinite(replayed).all():
            raise WalkerInputError(f"{path}: the replayed trajectory is not finite")
        err = np.abs(replayed - stored)
        tol = 1e-9 * np.maximum(1.0, np.abs(stored))
        if not np.all(err <= tol):  # a NaN in the file fails here too
            t = int(np.argmax(np.where(np.isnan(err), np.inf, err - tol)))
            raise WalkerInputError(f"{path}: replaying the commands does not reproduce the stored {key} (at step {t} "
                                   f"{key} is {float(replayed[t])!r}, the file says {float(stored[t])!r}); the file "
                                   "was edited, or made by another model")
    return result, geometry, params, states


def replayed_trajectory(result: dict, states: np.ndarray):
    """The :class:`walker.model.Trajectory` of a replayed result (``states`` from :func:`replay_result`);
    its ``legs`` are 0 on steps that are not exactly one leg (as :class:`gait_search.plan.Plan`'s)."""
    from walker.model import Trajectory

    legs = result["legs"] if "legs" in result else [c[0] if len(c) == 1 else 0 for c in result["commands"]]
    return Trajectory.from_states(states, legs)


def result_geometry(result: dict, source: str = "result.json") -> Geometry:
    """The layout embedded in a result file."""
    g = result.get("geometry")
    if not isinstance(g, dict) or "text" not in g:
        raise WalkerInputError(f"{source}: 'geometry' has no embedded layout text")
    return parse_geometry(g["text"], f"{source}[geometry]", g.get("name"))


def geometry_record(geometry: Geometry) -> dict:
    """How a layout is recorded in result files (with its text, so results are self-contained)."""
    return {"name": geometry.name, "digest": geometry.digest, "n_cirri": geometry.n_cirri,
            "names": list(geometry.names), "text": geometry.to_text()}


# -- writing a plan's folder ----------------------------------------------------------------------

def plan_commands(plan: Plan) -> list[int]:
    """A plan's commands as bitmasks, as Python ints."""
    return [int(c) for c in plan.commands]


def plan_one_leg(plan: Plan) -> list[int] | None:
    """The legs of a plan whose every command is exactly one leg, else None: the format rule by
    which such a plan's files are the one-leg ones (``legs`` in result.json, ``Action: legK``)."""
    return one_leg_view(plan.commands, plan.problem.n_cirri)


def plan_record(plan: Plan, beam_best: float | None = None) -> dict:
    """The ``result.json`` object of a plan: ``commands`` always (a list per step of 1-based legs,
    ``[]`` for none), ``legs`` only when every command is exactly one leg."""
    traj, problem = plan.trajectory, plan.problem
    one_leg = plan_one_leg(plan)
    commanded = {"legs": one_leg} if one_leg is not None else {}
    commanded["commands"] = commands_as_lists(plan_commands(plan), problem.n_cirri)
    return {
        "planner": plan.planner,
        "settings": plan.settings,
        "seed": plan.seed,
        "version": walker.__version__,
        "search_seconds": plan.search_seconds,
        "steps": int(len(plan.legs)),
        **commanded,
        "distance_x": traj.distance_x,
        "x": io.as_float_list(traj.x),
        "y": io.as_float_list(traj.y),
        "theta": io.as_float_list(traj.theta),
        "gait_states": [encode(m) for m in traj.modes],
        "rules": problem.rules.to_dict(),
        "params": problem.params.to_dict(),
        "geometry": geometry_record(problem.geometry),
        "reference": reference_record(problem, traj.distance_x, beam_best),
        "interrupted": bool(plan.extras.get("interrupted", False)),
        "extras": {k: v for k, v in plan.extras.items() if k != "interrupted"},
    }


class WriteInterrupted(KeyboardInterrupt):
    """Ctrl-C while a result folder was written: ``kept`` the files complete, ``missing`` the rest
    (never a half-written file: every file is written atomically)."""

    def __init__(self, folder: Path, kept: list[str], missing: list[str]):
        super().__init__(f"interrupted while writing {folder}")
        self.folder, self.kept, self.missing = folder, kept, missing


def write_plan(plan: Plan, out_dir: str | Path, *, animation: bool = True, fps: int = 10,
               beam_best: float | None = None, progress=None, frames=None, pictures=None) -> dict[str, Path]:
    """Write the whole result folder of ``plan``; returns the paths written, by kind.

    ``progress(i, total)`` is called while the animation renders; ``frames`` (``"A:B"``) the
    steps the pictures show (:func:`walker.render.canvas.frame_window`: by default all, or the last
    200 of a longer walk); ``pictures`` a :class:`~gait_search.picture_worker.PictureWorker` to
    draw the still pictures (default: drawn here). The folder is built in a hidden
    sibling and renamed into place when whole (:func:`walker.folders.building`); with
    ``--overwrite`` it replaces the previous run atomically, so it holds this run's files only.
    On Ctrl-C the files already written are put in place, ``result.json`` rewritten to say so
    (``interrupted: true`` and ``missing_files``), and :class:`WriteInterrupted` is raised.
    """
    from walker import folders

    final = Path(out_dir)
    try:
        with folders.building(final, replaces(final), stale=RESULT_FILES) as out:
            return _write_plan_files(plan, out, final, animation, fps, beam_best, progress, frames, pictures)
    finally:
        folders.release(final)


def _write_plan_files(plan: Plan, out: Path, final: Path, animation: bool, fps: int, beam_best, progress, frames=None,
                      pictures=None):
    traj = plan.trajectory
    record = plan_record(plan, beam_best)
    joint = None if "legs" in record else plan_commands(plan)  # None: the one-leg files (plan_record's rule)
    planned = ["result.json", "sequence.txt", "coordinates.csv", "analysis.json", "trajectory.png",
               "gait_diagram.png"] + (["animation.gif"] if animation else [])
    paths: dict[str, Path] = {}
    try:
        paths["result"] = io.write_json(out / "result.json", record)
        paths["sequence"] = io.write_text(out / "sequence.txt",
                                          format_sequence(plan.planner, plan.legs, traj.modes, traj.x, traj.y,
                                                          joint))
        paths["coordinates"] = io.write_text(out / "coordinates.csv",
                                             format_coordinates_csv(plan.legs, traj.x, traj.y, traj.theta,
                                                                    record["gait_states"], joint, plan.problem.n_cirri))
        paths["analysis"] = io.write_json(out / "analysis.json", analyze_plan(plan))
        draw_plan(plan, out, animation=animation, fps=fps, progress=progress, written=paths, frames=frames,
                  pictures=pictures)
    except KeyboardInterrupt:
        done = {path.name for path in paths.values()}
        kept = [name for name in planned if name in done]
        missing = [name for name in planned if name not in kept]
        if "result.json" in kept:
            record.update(interrupted=True, missing_files=missing)
            io.write_json(out / "result.json", record)
        raise WriteInterrupted(final, kept, missing) from None
    return {kind: final / path.name for kind, path in paths.items()}


def draw_plan(plan: Plan, out: Path, *, animation: bool = True, fps: int = 10, progress=None,
              written: dict | None = None, frames=None, pictures=None) -> dict[str, Path]:
    """The pictures of a plan: trajectory, gait diagram and (optionally) the animation, added to
    ``written`` (and returned) one by one, so an interrupted caller knows which exist; all three
    show the steps ``frames`` (default: all, or the last 200 of a longer walk). ``pictures`` (a
    :class:`~gait_search.picture_worker.PictureWorker`) draws the first two where it can."""
    from walker import render
    from walker.commands import simulate_commands

    from gait_search.picture_worker import still_png

    problem = plan.problem
    paths = {} if written is None else written
    states = simulate_commands(plan.commands, problem.geometry, problem.params, seed=plan.seed)
    if plan_one_leg(plan) is not None:  # the format rule: a gait of one leg per step is drawn as legs
        drawn = {"legs": plan.legs}
    else:
        drawn = {"commands": commands_as_lists(plan.commands, problem.n_cirri)}
    title = result_title(plan.planner, len(plan.legs), plan.distance_x, problem.geometry.name, problem.rules.max_legs)
    stills = {"trajectory": ("trajectory_figure", (states, problem.geometry), dict(title=title, frames=frames, **drawn)),
              "gait_diagram": ("gait_diagram_figure", (plan.trajectory.modes,),
                               dict(geometry=problem.geometry, title=title, frames=frames, **drawn))}
    drawn_elsewhere = pictures.receive() if pictures is not None and pictures.send(stills) else None
    for name, figure in stills.items():
        data = drawn_elsewhere[name] if drawn_elsewhere is not None else still_png(figure)
        paths[name] = io.write_bytes(out / f"{name}.png", data)
    if animation:
        paths["animation"] = render.save_animation(states, problem.geometry, out / "animation.gif", fps=fps,
                                                   title=title, progress=progress, frames=frames, **drawn)
    return paths


def result_title(planner: str, steps: int, distance_x: float, layout: str, max_legs: int) -> str:
    """The title of a result's pictures (the planner's own, ``walker render``'s and ``walker view``'s):
    the planner, the problem (layout and leg cap) and the outcome,
    ``mcts on larson14, 1 cirrus per step: 20 steps, distance 2.6440``."""
    from gait_search.naming import problem_phrase

    return f"{planner} on {problem_phrase(layout, max_legs)}: {steps} steps, distance {distance_x:.4f}"


def record_title(record: dict, steps: int, distance_x: float) -> str:
    """:func:`result_title` of a loaded ``result.json`` (files older than joint commands have no
    ``max_legs``: they are one leg per step)."""
    layout = (record.get("geometry") or {}).get("name", "custom")
    max_legs = int((record.get("rules") or {}).get("max_legs", 1))
    return result_title(record["planner"], steps, distance_x, layout, max_legs)
