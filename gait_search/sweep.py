"""Parameter sweeps of a planner: every (value, seed) cell in parallel, resumable, one CSV and a figure.

The study chose its MCTS depth from a sweep (depth 1-10, 15 steps, distance against depth: its
Figure 2). :func:`run_sweep` runs such a sweep for any planner setting:

>>> result = run_sweep("mcts", "depth", [1, 2], seeds=[0, 1], steps=6, out_dir=tmp, workers=1)  # doctest: +SKIP

Cells and workers
-----------------
A *cell* is one planner run: one value of the swept variable, one seed, every other setting fixed.
Cells run in worker processes (``concurrent.futures.ProcessPoolExecutor`` on the ``forkserver``
context where the platform has it, else ``spawn``; ``workers`` defaults to ``os.cpu_count()``).
The numba kernels are cached on disk, and each worker loads them once at start (a tiny warm-up
plan), so no cell pays for compilation or cache loading and ``search_seconds`` measures the
search alone. ``workers=1`` runs the cells in this process (no pool).

``sweep.csv``
-------------
One row per cell: the swept variable, ``seed``, ``distance_x``, ``search_seconds``, then every
setting (planner, horizon, all planner settings, layout, model parameters, gait rules), so a row
says how to reproduce itself. Rows are sorted by (value, seed). Every column but
``search_seconds`` is a pure function of the settings and the seed (``time_budget`` sweeps
excepted: a time budget makes the search itself depend on the clock), so the same cells give
byte-identical files apart from that timing column.

Resume: a sweep started again on a folder whose ``sweep.csv`` holds cells of the *same* settings
skips those cells and computes only the missing ones (a new value or seed extends the sweep).
Each finished cell is appended to the CSV at once (flushed and fsync'ed), so Ctrl-C, a crash or a
kill keeps every finished cell; a torn last line is dropped on reading. The file is rewritten
sorted (atomically) at the start and at the end of every run. A CSV of other settings is refused
(use another folder, or ``overwrite=True`` to start afresh).
"""

from __future__ import annotations

import csv
import io as _io
import math
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walker.errors import WalkerInputError
from gait_search.options import PLANNERS

HORIZON = "steps"  # the one setting every planner has
RESULT_COLUMNS = ("seed", "distance_x", "search_seconds")
CSV_NAME = "sweep.csv"
FIGURE_NAME = "sweep.png"

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


# -- planner settings ---------------------------------------------------------------------------------

def planner_defaults(planner: str) -> dict:
    """The settings of ``planner`` and their defaults (the names ``--vary``/``--set`` accept, with ``steps``)."""
    if planner == "mcts":
        from dataclasses import asdict

        from gait_search.mcts import MCTSConfig
        return asdict(MCTSConfig())
    if planner == "beam":
        return {"width": 1000}
    if planner == "greedy":
        return {"score": "lagged", "ties": "random"}
    if planner == "random":
        return {}
    if planner == "dqn":
        return {"model": ""}
    raise WalkerInputError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")


def setting_names(planner: str) -> list[str]:
    """Every name that can be swept or set for ``planner``: its settings, then ``steps``."""
    return list(planner_defaults(planner)) + [HORIZON]


_OPTIONAL_FLOATS = {"time_budget"}


def convert_setting(planner: str, name: str, value, what: str = "--vary"):
    """``value`` (text or already typed) as the type of setting ``name``; unknown names are refused."""
    defaults = planner_defaults(planner)
    if name == HORIZON:
        default = 1
    elif name in defaults:
        default = defaults[name]
    else:
        raise WalkerInputError(f"{what}: {planner} has no setting {name!r}; valid names: "
                               f"{', '.join(setting_names(planner))}")
    if not isinstance(value, str):
        text = None
    else:
        text = value.strip()
    try:
        if name in _OPTIONAL_FLOATS:
            if value is None or (text is not None and text.lower() in ("", "none")):
                return None
            return float(text if text is not None else value)
        if isinstance(default, bool):
            if text is None:
                return bool(value)
            if text.lower() in _TRUE:
                return True
            if text.lower() in _FALSE:
                return False
            raise ValueError
        if isinstance(default, int):
            if text is None:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                return int(value)
            return int(text)
        if isinstance(default, float):
            out = float(text if text is not None else value)
            if not math.isfinite(out):
                raise ValueError
            return out
        return str(value).strip()
    except (TypeError, ValueError):
        if name in _OPTIONAL_FLOATS:
            kind = "a number or none"
        elif isinstance(default, bool):
            kind = "true or false"
        else:
            kind = {int: "an integer", float: "a number"}.get(type(default), "a string")
        raise WalkerInputError(f"{what}: {name} must be {kind}, not {value!r}") from None


def format_value(value) -> str:
    """How a setting is written in the CSV (and compared on resume)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _sort_key(value):
    if value is None:
        return (1, 0.0, "")
    if isinstance(value, (bool, int, float)):
        return (0, float(value), "")
    return (2, 0.0, str(value))


def check_settings(planner: str, settings: dict) -> None:
    """Raise :class:`WalkerInputError` if the planner would refuse ``settings``."""
    if planner == "mcts":
        from gait_search.mcts import MCTSConfig
        MCTSConfig(**settings)
    elif planner == "beam":
        if settings["width"] < 1:
            raise WalkerInputError(f"beam width must be >= 1, not {settings['width']}")
    elif planner == "greedy":
        from gait_search.beam import GREEDY_SCORES, TIE_RULES
        if settings["score"] not in GREEDY_SCORES:
            raise WalkerInputError(f"greedy score must be one of {', '.join(GREEDY_SCORES)}, not {settings['score']!r}")
        if settings["ties"] not in TIE_RULES:
            raise WalkerInputError(f"tie rule must be one of {', '.join(TIE_RULES)}, not {settings['ties']!r}")


def make_plan(planner: str, settings: dict, problem, seed):
    """Run ``planner`` with ``settings`` (its own settings, no ``steps``) on ``problem``: a Plan."""
    if planner == "mcts":
        from gait_search.mcts import MCTSConfig, mcts_plan
        return mcts_plan(problem, MCTSConfig(**settings), seed)
    if planner == "beam":
        from gait_search.beam import beam_search
        return beam_search(problem, settings["width"], seed)
    if planner == "greedy":
        from gait_search.beam import greedy_plan
        return greedy_plan(problem, settings["score"], settings["ties"], seed)
    if planner == "random":
        from gait_search.baselines import random_plan
        return random_plan(problem, seed)
    if planner == "dqn":
        play = dqn_play()
        return play(settings["model"], problem, seed)
    raise WalkerInputError(f"unknown planner {planner!r}")


def dqn_play():
    """``gait_search.dqn.play``; :class:`WalkerInputError` if torch is not installed."""
    try:
        from gait_search.dqn import play
    except ModuleNotFoundError as exc:
        if exc.name == "torch":
            raise WalkerInputError("--dqn needs torch (pip install torch==2.13.0)") from None
        raise
    return play


def parse_list(text: str, what: str) -> list[str]:
    """``"a,b, c"`` -> ``["a", "b", "c"]``; integer ranges ``"1-10"`` expand (``"1-4,8"`` too)."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        if sep and lo.strip().isdigit() and hi.strip().isdigit():
            a, b = int(lo), int(hi)
            if b < a:
                raise WalkerInputError(f"{what}: range {part!r} runs backwards")
            out += [str(v) for v in range(a, b + 1)]
        else:
            out.append(part)
    if not out:
        raise WalkerInputError(f"{what}: no values given")
    return out


def parse_seeds(text) -> list[int]:
    """``"10"`` -> seeds 0..9; ``"3-7"`` or ``"1,5,9"`` -> exactly those seeds."""
    text = str(text).strip()
    if text.isdigit():
        n = int(text)
        if n < 1:
            raise WalkerInputError("--seeds: at least one seed is needed")
        return list(range(n))
    seeds = []
    for v in parse_list(text, "--seeds"):
        try:
            seeds.append(int(v))
        except ValueError:
            raise WalkerInputError(f"--seeds: {v!r} is not an integer") from None
    if any(s < 0 for s in seeds):
        raise WalkerInputError("--seeds: seeds must be >= 0")
    return sorted(set(seeds))


def parse_assignment(text: str, what: str) -> tuple[str, str]:
    """``"name=value"`` -> ``(name, value)`` (names may use ``-`` for ``_``)."""
    name, sep, value = str(text).partition("=")
    if not sep or not name.strip():
        raise WalkerInputError(f"{what}: expected NAME=VALUE, not {text!r}")
    return name.strip().replace("-", "_"), value.strip()


# -- the cell engine (shared with gait_search.compare) -------------------------------------------------

_WARM: set[str] = set()


def warm_up(planners) -> None:
    """Load every numba kernel the planners use (from the on-disk cache) with tiny plans."""
    from gait_search.domain import Problem

    tiny = Problem.make(4)
    small = {"mcts": {"depth": 2, "simulations": 8}, "beam": {"width": 4}}
    for planner in planners:
        if planner in _WARM or planner == "dqn":
            continue
        settings = dict(planner_defaults(planner), **small.get(planner, {}))
        make_plan(planner, settings, tiny, 0)
        _WARM.add(planner)


def _init_worker(planners) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's business
    warm_up(planners)


def run_cell(planner: str, settings: dict, problem, seed) -> dict:
    """One planner run: ``distance_x``, ``search_seconds``, ``legs`` and ``interrupted``."""
    plan = make_plan(planner, settings, problem, seed)
    return {"distance_x": float(plan.distance_x), "search_seconds": float(plan.search_seconds),
            "legs": [int(v) for v in plan.legs], "interrupted": bool(plan.extras.get("interrupted", False))}


def _context():
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # workers fork from a server that has numba and the planners imported already
        ctx.set_forkserver_preload(["gait_search.sweep", "gait_search.mcts", "gait_search.beam",
                                    "gait_search.baselines"])
        return ctx
    return mp.get_context("spawn")


def _main_importable() -> bool:
    """False when ``__main__`` names a file that does not exist (``python -`` reading stdin): the
    workers would fail to re-import it, so the cells run in this process instead."""
    import sys

    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    return main_file is None or os.path.exists(main_file)


def default_workers() -> int:
    return os.cpu_count() or 1


def run_cells(tasks: list[tuple], workers: int | None, on_done) -> bool:
    """Run ``tasks`` = ``[(key, planner, settings, problem, seed), ...]``; ``on_done(key, result)`` each.

    Returns ``True`` if interrupted (Ctrl-C): cells finished so far have been handed to
    ``on_done``, the others are dropped. A planner error stops the run and is raised.
    """
    if not tasks:
        return False
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise WalkerInputError(f"--workers must be >= 1, not {workers}")
    planners = sorted({t[1] for t in tasks})
    if workers == 1 or len(tasks) == 1 or not _main_importable():
        try:
            warm_up(planners)
            for key, planner, settings, problem, seed in tasks:
                res = run_cell(planner, settings, problem, seed)
                if res["interrupted"]:  # the planner caught Ctrl-C: its partial plan is no result
                    return True
                on_done(key, res)
        except KeyboardInterrupt:
            return True
        return False

    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(min(workers, len(tasks)), mp_context=_context(), initializer=_init_worker,
                               initargs=(planners,))
    interrupted = False
    try:
        pending = {pool.submit(run_cell, planner, settings, problem, seed): (i, key)
                   for i, (key, planner, settings, problem, seed) in enumerate(tasks)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: pending[f][0]):  # a fixed order within one wake-up
                _, key = pending.pop(fut)
                on_done(key, fut.result())
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        _terminate(pool)
        raise
    finally:
        if interrupted:
            _terminate(pool)
        pool.shutdown(wait=not interrupted, cancel_futures=True)
    return interrupted


def _terminate(pool) -> None:
    """Stop the workers now (they ignore SIGINT; a long cell would otherwise run on)."""
    for p in list(getattr(pool, "_processes", {}).values()):
        try:
            p.terminate()
        except Exception:  # pragma: no cover - already gone
            pass


# -- sweep.csv -------------------------------------------------------------------------------------------

def sweep_columns(planner: str, variable: str, params, rules) -> list[str]:
    fixed = ["planner"] + [n for n in setting_names(planner) if n != variable]
    fixed += ["geometry", "geometry_digest"] + list(params.to_dict()) + list(rules.to_dict())
    return [variable, *RESULT_COLUMNS, *fixed]


def read_rows(path: Path) -> tuple[list[str] | None, list[dict], int]:
    """``(header, rows, dropped)`` of a sweep CSV; a torn last line is dropped (and counted)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, [], 0
    except (OSError, UnicodeDecodeError) as exc:
        raise WalkerInputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    lines = text.splitlines(keepends=True)
    if not lines:
        return None, [], 0
    torn_tail = not lines[-1].endswith("\n")
    parsed = list(csv.reader(lines))
    if not parsed or not parsed[0]:
        return None, [], 0
    header = parsed[0]
    if torn_tail and len(parsed) == 1:  # even the header is incomplete
        return None, [], 1
    rows, dropped = [], 0
    for i, rec in enumerate(parsed[1:], start=2):
        last = i == len(parsed)
        ok = len(rec) == len(header)
        if ok:
            row = dict(zip(header, rec))
            try:
                float(row["distance_x"]), float(row["search_seconds"]), int(row["seed"])
            except (KeyError, ValueError):
                ok = False
        if not ok:
            if last:
                dropped += 1
                continue
            raise WalkerInputError(f"{path}:{i}: malformed row (expected {len(header)} fields)")
        if last and torn_tail:
            dropped += 1  # the final newline never made it: the row may be cut short
            continue
        rows.append(row)
    return header, rows, dropped


def _csv_text(header: list[str], rows: list[dict]) -> str:
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([r[c] for c in header])
    return buf.getvalue()


def _row_line(header: list[str], row: dict) -> str:
    buf = _io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in header])
    return buf.getvalue()


# -- the sweep -------------------------------------------------------------------------------------------

@dataclass
class SweepResult:
    """What :func:`run_sweep` did: ``rows`` are every row now in the CSV (strings, sorted)."""

    path: Path
    planner: str
    variable: str
    values: list
    seeds: list[int]
    header: list[str]
    rows: list[dict]
    computed: int
    skipped: int
    interrupted: bool
    wall_seconds: float
    settings: dict = field(default_factory=dict)

    def cells(self) -> list[dict]:
        """The rows of the requested (value, seed) cells, typed: ``value``, ``seed``, ``distance_x``, ``search_seconds``."""
        want = {format_value(v) for v in self.values}
        seeds = set(self.seeds)
        out = []
        for r in self.rows:
            value = convert_setting(self.planner, self.variable, r[self.variable])
            if format_value(value) in want and int(r["seed"]) in seeds:
                out.append({"value": value, "seed": int(r["seed"]), "distance_x": float(r["distance_x"]),
                            "search_seconds": float(r["search_seconds"])})
        return out

    def summary(self) -> list[dict]:
        """Per value: ``n``, ``distance_mean``/``sd``/``min``/``max``, ``seconds_mean``/``sd`` (sample sd)."""
        return summarize(self.cells(), self.values)


def _sd(v) -> float:
    return float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


def summarize(cells: list[dict], values) -> list[dict]:
    out = []
    for v in values:
        sel = [c for c in cells if format_value(c["value"]) == format_value(v)]
        if not sel:
            continue
        d = np.array([c["distance_x"] for c in sel])
        s = np.array([c["search_seconds"] for c in sel])
        out.append({"value": v, "n": len(sel), "distance_mean": float(d.mean()), "distance_sd": _sd(d),
                    "distance_min": float(d.min()), "distance_max": float(d.max()),
                    "seconds_mean": float(s.mean()), "seconds_sd": _sd(s)})
    return out


def run_sweep(planner: str = "mcts", variable: str = "depth", values=range(1, 11), seeds=range(10),
              steps: int = 15, settings: dict | None = None, geometry=None, params=None, rules=None,
              out_dir: str | Path = ".", workers: int | None = None, overwrite: bool = False,
              progress=None) -> SweepResult:
    """Run every (value, seed) cell not yet in ``out_dir/sweep.csv``; see the module docstring.

    Args:
        planner: ``mcts``, ``beam``, ``greedy`` or ``random``.
        variable: the swept setting (any of :func:`setting_names`; ``steps`` sweeps the horizon).
        values: its values (text or typed).
        seeds: the seeds of every value.
        steps: the horizon (unless ``variable == "steps"``).
        settings: fixed planner settings that differ from the defaults (name -> value).
        geometry, params, rules: the problem (defaults: Larson's layout, the study's model and rules).
        out_dir: the folder of ``sweep.csv`` (created).
        workers: worker processes (default ``os.cpu_count()``; 1 = in this process).
        overwrite: discard the rows already in ``sweep.csv`` instead of resuming.
        progress: ``progress(done, total)`` after every finished cell.
    """
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.io import write_text
    from walker.params import WalkerParams
    from gait_search.domain import Problem

    t0 = time.perf_counter()
    if planner not in PLANNERS:
        raise WalkerInputError(f"--planner must be one of {', '.join(PLANNERS)}, not {planner!r}")
    geometry = geometry or default_geometry()
    params = params or WalkerParams()
    rules = rules or GaitRules()
    variable = variable.replace("-", "_")
    if variable not in setting_names(planner):
        raise WalkerInputError(f"--vary: {planner} has no setting {variable!r}; valid names: "
                               f"{', '.join(setting_names(planner))}")
    typed_values, seen = [], set()
    for v in values:
        tv = convert_setting(planner, variable, v, "--vary")
        if format_value(tv) not in seen:
            seen.add(format_value(tv))
            typed_values.append(tv)
    if not typed_values:
        raise WalkerInputError("--vary: no values given")
    seeds = sorted({int(s) for s in seeds})
    if not seeds:
        raise WalkerInputError("--seeds: at least one seed is needed")
    fixed = dict(planner_defaults(planner))
    fixed[HORIZON] = int(steps)
    for name, value in (settings or {}).items():
        name = name.replace("-", "_")
        if name == variable:
            raise WalkerInputError(f"--set {name}: {name} is the swept variable")
        fixed[name] = convert_setting(planner, name, value, "--set")
    own = {k: v for k, v in fixed.items() if k != HORIZON}
    per_value = {}
    for v in typed_values:
        s = dict(own)
        horizon = fixed[HORIZON]
        if variable == HORIZON:
            horizon = v
        else:
            s[variable] = v
        if horizon < 1:
            raise WalkerInputError(f"steps must be >= 1, not {horizon}")
        check_settings(planner, s)
        per_value[format_value(v)] = (s, Problem(geometry, params, rules, int(horizon)))

    header = sweep_columns(planner, variable, params, rules)
    fixed_cols = {"planner": planner, "geometry": geometry.name, "geometry_digest": geometry.digest}
    fixed_cols.update({k: format_value(v) for k, v in fixed.items() if k != variable})
    fixed_cols.update({k: format_value(v) for k, v in params.to_dict().items()})
    fixed_cols.update({k: format_value(v) for k, v in rules.to_dict().items()})

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / CSV_NAME
    rows: dict[tuple[str, int], dict] = {}
    if not overwrite:
        old_header, old_rows, _ = read_rows(path)
        if old_header is not None and old_header != header:
            if old_header and old_header[0] != variable:
                why = f"it sweeps {old_header[0]!r}, this run sweeps {variable!r}"
            else:
                why = f"its columns differ ({_diff(old_header, header)})"
            raise WalkerInputError(f"{path}: holds another sweep ({why}); choose another --out or pass --overwrite")
        for r in old_rows:
            for col, want in fixed_cols.items():
                if r[col] != want:
                    raise WalkerInputError(f"{path}: holds a sweep with {col}={r[col]} (this run: {col}={want}); "
                                           "choose another --out or pass --overwrite")
            key = (format_value(convert_setting(planner, variable, r[variable])), int(r["seed"]))
            rows.setdefault(key, r)

    def ordered() -> list[dict]:
        return [rows[k] for k in sorted(rows, key=lambda k: (_sort_key(convert_setting(planner, variable, k[0])),
                                                             k[1]))]

    write_text(path, _csv_text(header, ordered()))
    tasks = []
    for v in typed_values:
        fv = format_value(v)
        s, problem = per_value[fv]
        for seed in seeds:
            if (fv, seed) not in rows:
                tasks.append(((fv, seed), planner, s, problem, seed))
    total = len(typed_values) * len(seeds)
    skipped = total - len(tasks)
    done = [skipped]
    if progress is not None:
        progress(skipped, total)
    interrupted = False
    fh = open(path, "a", encoding="utf-8", newline="")
    try:
        def on_done(key, res):
            fv, seed = key
            row = dict(fixed_cols)
            row.update({variable: fv, "seed": str(seed), "distance_x": repr(res["distance_x"]),
                        "search_seconds": f"{res['search_seconds']:.6f}"})
            rows[key] = row
            fh.write(_row_line(header, row))
            fh.flush()
            os.fsync(fh.fileno())
            done[0] += 1
            if progress is not None:
                progress(done[0], total)

        interrupted = run_cells(tasks, workers, on_done)
    finally:
        fh.close()
        write_text(path, _csv_text(header, ordered()))
    settings_out = {k: v for k, v in fixed.items() if k != variable}
    return SweepResult(path, planner, variable, typed_values, seeds, header, ordered(), done[0] - skipped,
                       skipped, interrupted, time.perf_counter() - t0, settings_out)


def _diff(old: list[str], new: list[str]) -> str:
    gone = [c for c in old if c not in new]
    added = [c for c in new if c not in old]
    parts = []
    if gone:
        parts.append("only in the file: " + ", ".join(gone))
    if added:
        parts.append("only in this run: " + ", ".join(added))
    return "; ".join(parts) or "same columns in another order"


# -- the figure ------------------------------------------------------------------------------------------

def sweep_figure(result: SweepResult, path: str | Path) -> Path:
    """``sweep.png``: distance mean +- sd against the swept value, search time on a second axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from walker.io import save_figure

    summary = result.summary()
    if not summary:
        raise WalkerInputError("no finished cell to plot")
    fig = Figure(figsize=(7.5, 4.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    numeric = all(isinstance(s["value"], (int, float)) and not isinstance(s["value"], bool) for s in summary)
    xs = [float(s["value"]) for s in summary] if numeric else list(range(len(summary)))
    cells = result.cells()
    pos = {format_value(s["value"]): x for s, x in zip(summary, xs)}
    ax.plot([pos[format_value(c["value"])] for c in cells], [c["distance_x"] for c in cells], ls="", marker=".",
            ms=4, color="#9fb7d6", zorder=1, label="one seed")
    ax.errorbar(xs, [s["distance_mean"] for s in summary], yerr=[s["distance_sd"] for s in summary], color="#1f5fa8",
                marker="o", ms=5, lw=1.6, capsize=4, zorder=3, label="distance (mean ± sd)")
    ax.set_xlabel(result.variable)
    ax.set_ylabel("distance x(T) − x(0)", color="#1f5fa8")
    if not numeric:
        ax.set_xticks(xs)
        ax.set_xticklabels([format_value(s["value"]) for s in summary])
    ax.grid(True, lw=0.4, color="#dddddd")
    ax2 = ax.twinx()
    scale, unit = (1e3, "ms") if max(s["seconds_mean"] for s in summary) < 1.0 else (1.0, "s")
    ax2.errorbar(xs, [scale * s["seconds_mean"] for s in summary], yerr=[scale * s["seconds_sd"] for s in summary],
                 color="#e8731a", marker="s", ms=4, lw=1.2, ls="--", capsize=3, label="search time (mean ± sd)")
    ax2.set_ylabel(f"search time per run ({unit})", color="#e8731a")
    ax2.set_ylim(bottom=0)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="best", fontsize=8, framealpha=0.85)
    steps = result.settings.get(HORIZON)
    n_seeds = len(result.seeds)
    extra = ", ".join(f"{k}={format_value(result.settings[k])}" for k in ("simulations", "width")
                      if k in result.settings)
    title = f"{result.planner}: distance vs {result.variable}"
    sub = f"{steps} steps, {n_seeds} seeds" if steps is not None and result.variable != HORIZON else f"{n_seeds} seeds"
    ax.set_title(f"{title}\n{sub}{', ' + extra if extra else ''}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
