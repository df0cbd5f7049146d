"""Running a sweep: every (value, seed) cell not yet in ``sweep.csv``, through the cell engine."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walker.errors import WalkerInputError
from walker.io import append_durably, remove_temporaries
from gait_search import registry
from gait_search.cells import check_backend, run_cells_or_fault
from gait_search.registry import HORIZON
from gait_search.setting_fields import type_of
from gait_search.stats import sample_sd
from gait_search.sweep.resume import _csv_text, _diff, _row_line, read_rows, sweep_columns
from gait_search.sweep.values import _sort_key, format_value

CSV_NAME = "sweep.csv"
FIGURE_NAME = "sweep.png"


def model_variables() -> list[str]:
    """The model parameters a sweep may vary: the fields of :class:`walker.params.WalkerParams`."""
    from walker.params import WalkerParams

    return [f.name for f in dataclasses.fields(WalkerParams)]


def sweep_variables(planner: str) -> list[str]:
    """Every name ``--vary`` accepts for ``planner``: its settings, ``steps``, then the model parameters."""
    return registry.get(planner, "--planner").settings() + [HORIZON] + model_variables()


def convert_value(planner: str, variable: str, value, what: str = "--vary"):
    """``value`` (text or typed) as the type of ``variable``: a planner setting, ``steps`` or a model
    parameter (typed from ``WalkerParams``'s field; its validation, e.g. a probability in [0, 1], applies)."""
    from walker.params import WalkerParams

    if variable not in model_variables():
        return registry.get(planner, "--planner").convert(variable, value, what)
    typed = registry.typed_value(type_of(WalkerParams, variable), variable, value, what)
    try:
        WalkerParams(**{variable: typed})
    except WalkerInputError as exc:
        raise WalkerInputError(f"{what}: {exc}") from None
    return typed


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
            value = convert_value(self.planner, self.variable, r[self.variable])
            if format_value(value) in want and int(r["seed"]) in seeds:
                out.append({"value": value, "seed": int(r["seed"]), "distance_x": float(r["distance_x"]),
                            "search_seconds": float(r["search_seconds"])})
        return out

    def summary(self) -> list[dict]:
        """Per value: ``n``, ``distance_mean``/``sd``/``min``/``max``, ``seconds_mean``/``sd`` (sample sd)."""
        return summarize(self.cells(), self.values)


def summarize(cells: list[dict], values) -> list[dict]:
    out = []
    for v in values:
        sel = [c for c in cells if format_value(c["value"]) == format_value(v)]
        if not sel:
            continue
        d = np.array([c["distance_x"] for c in sel])
        s = np.array([c["search_seconds"] for c in sel])
        out.append({"value": v, "n": len(sel), "distance_mean": float(d.mean()), "distance_sd": sample_sd(d),
                    "distance_min": float(d.min()), "distance_max": float(d.max()),
                    "seconds_mean": float(s.mean()), "seconds_sd": sample_sd(s)})
    return out


@dataclass
class SweepPlan:
    """A sweep checked and laid out, before any cell runs: its typed values and seeds, each value's
    settings and problem, the CSV header and the columns every row of it must share."""

    planner: str
    variable: str
    values: list
    seeds: list[int]
    per_value: dict
    header: list[str]
    fixed_cols: dict
    settings: dict

    def key(self, row: dict) -> tuple[str, int]:
        return format_value(convert_value(self.planner, self.variable, row[self.variable])), int(row["seed"])

    def resumable(self, path: Path) -> dict[tuple[str, int], dict]:
        """The rows of ``path`` (a ``sweep.csv``) by cell, if it holds cells of this very sweep;
        else :class:`WalkerInputError` saying how it differs."""
        old_header, old_rows, _ = read_rows(path)
        if old_header is not None and old_header != self.header:
            if old_header and old_header[0] != self.variable:
                why = f"it sweeps {old_header[0]!r}, this run sweeps {self.variable!r}"
            else:
                why = f"its columns differ ({_diff(old_header, self.header)})"
            raise WalkerInputError(f"{path}: holds another sweep ({why}); choose another --out or pass --overwrite")
        rows: dict[tuple[str, int], dict] = {}
        for r in old_rows:
            for col, want in self.fixed_cols.items():
                if r[col] != want:
                    raise WalkerInputError(f"{path}: holds a sweep with {col}={r[col]} (this run: {col}={want}); "
                                           "choose another --out or pass --overwrite")
            rows.setdefault(self.key(r), r)
        return rows

    def ordered(self, rows: dict) -> list[dict]:
        return [rows[k] for k in sorted(rows, key=lambda k: (_sort_key(convert_value(self.planner, self.variable,
                                                                                      k[0])), k[1]))]


def plan_sweep(planner: str = "mcts", variable: str = "depth", values=range(1, 11), seeds=range(10),
               steps: int = 15, settings: dict | None = None, geometry=None, params=None, rules=None,
               allow_unstable: bool = True) -> SweepPlan:
    """Check a sweep's arguments (those of :func:`run_sweep`) and lay it out; nothing runs or is written.
    A swept model parameter whose value makes the explicit step unstable is refused unless
    ``allow_unstable`` (:meth:`walker.params.WalkerParams.check_model`)."""
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams
    from gait_search.domain import Problem

    spec = registry.get(planner, "--planner")
    geometry = geometry or default_geometry()
    params = params or WalkerParams()
    rules = rules or GaitRules()
    variable = variable.replace("-", "_")
    names = spec.settings() + [HORIZON]
    if variable not in sweep_variables(planner):
        raise WalkerInputError(f"--vary: {planner} has no setting {variable!r}; valid names: "
                               f"{', '.join(sweep_variables(planner))}")
    is_model = variable in model_variables()
    typed_values, seen = [], set()
    for v in values:
        tv = convert_value(planner, variable, v, "--vary")
        if format_value(tv) not in seen:
            seen.add(format_value(tv))
            typed_values.append(tv)
    if not typed_values:
        raise WalkerInputError("--vary: no values given")
    seeds = sorted({int(s) for s in seeds})
    if not seeds:
        raise WalkerInputError("--seeds: at least one seed is needed")
    fixed = spec.defaults()
    fixed[HORIZON] = int(steps)
    for name, value in (settings or {}).items():
        name = name.replace("-", "_")
        if name == variable:
            raise WalkerInputError(f"--set {name}: {name} is the swept variable")
        fixed[name] = spec.convert(name, value, "--set")
    own = {k: v for k, v in fixed.items() if k != HORIZON}
    per_value = {}
    for v in typed_values:
        s = dict(own)
        horizon = fixed[HORIZON]
        model = params
        if variable == HORIZON:
            horizon = v
        elif is_model:
            model = dataclasses.replace(params, **{variable: v})
            try:
                model.check_model(geometry, allow_unstable)
            except WalkerInputError as exc:
                raise WalkerInputError(f"--vary {variable}={format_value(v)}: {exc}") from None
        else:
            s[variable] = v
        if horizon < 1:
            raise WalkerInputError(f"steps must be >= 1, not {horizon}")
        spec.make(**s)  # the planner would refuse these settings: refuse them before any cell runs
        per_value[format_value(v)] = (s, Problem(geometry, model, rules, int(horizon)))

    header = sweep_columns(planner, names, variable, params, rules)
    fixed_cols = {"planner": planner, "geometry": geometry.name, "geometry_digest": geometry.digest}
    fixed_cols.update({k: format_value(v) for k, v in fixed.items() if k != variable})
    fixed_cols.update({k: format_value(v) for k, v in params.to_dict().items() if k != variable})
    fixed_cols.update({k: format_value(v) for k, v in rules.to_dict().items()})
    return SweepPlan(planner, variable, typed_values, seeds, per_value, header, fixed_cols,
                     {k: v for k, v in fixed.items() if k != variable})


def run_sweep(planner: str = "mcts", variable: str = "depth", values=range(1, 11), seeds=range(10),
              steps: int = 15, settings: dict | None = None, geometry=None, params=None, rules=None,
              out_dir: str | Path = ".", workers: int | None = None, overwrite: bool = False,
              progress=None, scheduler: str | None = None, allow_unstable: bool = True) -> SweepResult:
    """Run every (value, seed) cell not yet in ``out_dir/sweep.csv``; see the module docstring.

    Args:
        planner: a planner of the registry (``mcts``, ``beam``, ``greedy``, ``random``, ``cmaes``).
        variable: the swept setting: any setting of the planner, ``steps`` (the horizon), or a model
            parameter of :class:`walker.params.WalkerParams` (``p_switch``, ``eta``, ...: it replaces
            that field of ``params`` in every cell).
        values: its values (text or typed).
        seeds: the seeds of every value.
        steps: the horizon (unless ``variable == "steps"``).
        settings: fixed planner settings that differ from the defaults (name -> value).
        geometry: the layout of the problem (default: Larson's 14 cirri).
        params: the model parameters (default: the study's); a swept model parameter replaces its field.
        rules: the gait rules (default: the study's).
        out_dir: the folder of ``sweep.csv`` (created, and claimed: a second sweep on it is refused).
        workers: worker processes (default ``os.cpu_count()``; 1 = in this process).
        overwrite: discard the rows already in ``sweep.csv`` instead of resuming.
        progress: ``progress(done, total)`` after every finished cell.
        scheduler: a Dask scheduler address (``tcp://HOST:PORT``) to run the cells on instead of
            the local pool (:func:`gait_search.cells.run_cells`).
        allow_unstable: run swept model values whose explicit step is unstable (the CLI passes
            ``--allow-unstable``).
    """
    from walker.folders import claim
    from walker.io import write_text

    t0 = time.perf_counter()
    plan = plan_sweep(planner, variable, values, seeds, steps, settings, geometry, params, rules, allow_unstable)
    variable, header, fixed_cols = plan.variable, plan.header, plan.fixed_cols
    check_backend(workers, scheduler)  # a bad pool size or scheduler is refused before any output
    out = Path(out_dir)
    claim(out, create=True)
    out.mkdir(parents=True, exist_ok=True)
    remove_temporaries(out)  # the unfinished writes of a killed run
    path = out / CSV_NAME
    rows = {} if overwrite else plan.resumable(path)
    write_text(path, _csv_text(header, plan.ordered(rows)))
    tasks = []
    for v in plan.values:
        fv = format_value(v)
        s, problem = plan.per_value[fv]
        for seed in plan.seeds:
            if (fv, seed) not in rows:
                tasks.append(((fv, seed), planner, s, problem, seed))
    total = len(plan.values) * len(plan.seeds)
    skipped = total - len(tasks)
    done = [skipped]
    if progress is not None:
        progress(skipped, total)
    interrupted = False
    fh = open(path, "a", encoding="utf-8", newline="")
    try:
        def on_done(key, res):
            if key in rows:  # a cell delivered twice (a cluster worker lost after finishing it) counts once
                return
            fv, seed = key
            row = dict(fixed_cols)
            row.update({variable: fv, "seed": str(seed), "distance_x": repr(res["distance_x"]),
                        "search_seconds": f"{res['search_seconds']:.6f}"})
            rows[key] = row
            append_durably(fh, path, _row_line(header, row))
            done[0] += 1
            if progress is not None:
                progress(done[0], total)

        interrupted = run_cells_or_fault(tasks, workers, on_done, scheduler,
                                         lambda: f"{done[0]} of {total} cells are kept in {path}")
    finally:
        try:
            fh.close()
        except OSError:
            pass  # the rows that made it are whole lines; a torn last one is dropped on reading
        write_text(path, _csv_text(header, plan.ordered(rows)))
    return SweepResult(path, planner, variable, plan.values, plan.seeds, header, plan.ordered(rows),
                       done[0] - skipped, skipped, interrupted, time.perf_counter() - t0, plan.settings)
