"""Planner comparison on one horizon: random, greedy, beam, MCTS (and a trained DQN), several seeds each.

The study compared MCTS with DQN and random steps by eye; :func:`run_compare` runs every
(planner, seed) cell in parallel (the cell engine of :mod:`gait_search.cells`) and
:func:`write_compare` writes

* ``compare.csv``: one row per (planner, seed): distance, fraction of the best beam result,
  search time and the planner's settings (JSON);
* ``compare_summary.csv``: one row per planner: distance mean, sd (sample), min, max, fraction of
  the best beam result (mean), search time (mean);
* ``compare.png``: bar charts of the same (distance mean +- sd, fraction of best, search time).

"Best" is the larger of the best distance any beam run reached in this comparison and the best
known distance for the default problem (:mod:`gait_search.reference`, wide beam searches). As in
``sweep.csv``, everything but the timing columns is reproducible from the seeds.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walker import io
from walker.errors import WalkerInputError
from gait_search import registry
from gait_search.cells import run_cells_or_fault
from gait_search.registry import HORIZON
from gait_search.stats import sample_sd

DEFAULT_PLANNERS = ("random", "greedy", "beam", "mcts")
COLORS = {"random": "#8c8c8c", "greedy": "#2a7a3a", "beam": "#1f5fa8", "mcts": "#e8731a", "dqn": "#7a3a9a"}


@dataclass
class CompareResult:
    """Rows per (planner, seed) and the per-planner summary; ``best`` is the yardstick of fractions."""

    steps: int
    planners: list[str]
    seeds: list[int]
    settings: dict[str, dict]
    rows: list[dict]
    best: float | None
    best_source: str | None
    interrupted: bool
    wall_seconds: float
    summary: list[dict] = field(default_factory=list)
    resumed: int = 0  # runs taken from the journal of an earlier, killed or interrupted, run
    problem: object = None  # the gait_search.domain.Problem every planner ran on (its layout and rules title the figure)


def parse_planners(text: str) -> list[str]:
    names = [p.strip().lower() for p in str(text).split(",") if p.strip()]
    if not names:
        raise WalkerInputError("--planners: no planner given")
    for p in names:
        registry.get(p, "--planners: planner")
    if "dqn" in names:
        raise WalkerInputError("--planners: give the DQN as --dqn MODEL")
    return list(dict.fromkeys(names))  # each once, in the order given


def planner_settings(planners, overrides: dict[str, dict] | None = None) -> dict[str, dict]:
    """Defaults of each planner updated by ``overrides[planner]`` (text or typed values), checked."""
    overrides = overrides or {}
    for p in overrides:
        if p not in planners:
            raise WalkerInputError(f"--set {p}.NAME=...: {p} is not among the compared planners ({', '.join(planners)})")
    out = {}
    for p in planners:
        spec = registry.get(p)
        s = spec.defaults()
        for name, value in overrides.get(p, {}).items():
            name = name.replace("-", "_")
            if name == HORIZON:
                raise WalkerInputError("--set: the horizon is --steps, for every planner at once")
            s[name] = spec.convert(name, value, "--set")
        spec.make(**s)  # refused here, before any cell runs
        out[p] = s
    return out


JOURNAL_NAME = "cells.jsonl"


def _signature(steps: int, settings: dict, problem) -> str:
    """The first line of a journal: everything a run's result depends on but its planner and seed."""
    import walker

    return json.dumps({"journal": "walker-compare/1", "version": walker.__version__, "steps": int(steps),
                       "settings": settings, "geometry": problem.geometry.digest, "params": problem.params.to_dict(),
                       "rules": problem.rules.to_dict()}, sort_keys=True)


def read_journal(path: Path, signature: str) -> dict[tuple[str, int], dict] | None:
    """The finished runs in a journal of this very comparison, by ``(planner, seed)``; ``None`` if
    it is another comparison's. A torn last line (the kill came mid-write) is dropped."""
    from walker.io import read_text

    if not path.exists():
        return {}
    lines = read_text(path, what="comparison journal").split("\n")
    if not lines or lines[0] != signature:
        return None
    done = {}
    for i, line in enumerate(lines[1:], start=2):
        if not line:
            continue
        try:
            cell = json.loads(line)
            done[(str(cell["planner"]), int(cell["seed"]))] = {"distance_x": float(cell["distance_x"]),
                                                               "search_seconds": float(cell["search_seconds"])}
        except (ValueError, KeyError, TypeError):
            if i == len(lines):  # the last line, without its newline: torn by the kill
                continue
            raise WalkerInputError(f"{path}:{i}: not a finished run of this comparison") from None
    return done


def run_compare(steps: int = 20, seeds=range(10), planners=DEFAULT_PLANNERS, settings: dict[str, dict] | None = None,
                dqn_model: str | Path | None = None, geometry=None, params=None, rules=None,
                workers: int | None = None, progress=None, scheduler: str | None = None,
                journal: str | Path | None = None) -> CompareResult:
    """Run every planner on the same ``steps``-command problem for every seed.

    Args:
        planners: any of ``random``, ``greedy``, ``beam``, ``mcts`` (in the order of the table).
        settings: per planner, the settings that differ from the defaults (``{"mcts": {"depth": 6}}``).
        dqn_model: a trained DQN (``walker train-dqn``): adds the ``dqn`` planner
            (``gait_search.dqn.play(model, problem, seed)``).
        workers: worker processes (default ``os.cpu_count()``; 1 = in this process).
        progress: ``progress(done, total)`` after every finished cell.
        scheduler: a Dask scheduler address (``tcp://HOST:PORT``) to run the cells on instead of
            the local pool (:func:`gait_search.cells.run_cells`).
        journal: a file to append every finished run to at once (flushed and fsync'ed); the runs
            already in it, if it is this comparison's, are not run again (``resumed`` counts them).
    """
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams
    from gait_search.domain import Problem
    from gait_search.reference import best_reference

    t0 = time.perf_counter()
    if steps < 1:
        raise WalkerInputError(f"--steps must be >= 1, not {steps}")
    planners = list(planners)
    for p in planners:
        if p == "dqn" or not registry.get(p).command:
            raise WalkerInputError(f"unknown planner {p!r}; choose from {', '.join(registry.names(True))}")
    all_settings = planner_settings(planners, settings)
    if dqn_model is not None:
        model = Path(dqn_model)
        if not model.exists():
            raise WalkerInputError(f"--dqn {model}: no such file")
        registry.require_torch()  # the DQN must be loadable before any work starts
        planners.append("dqn")
        all_settings["dqn"] = {"model": str(model)}
    seeds = sorted({int(s) for s in seeds})
    if not seeds:
        raise WalkerInputError("--seeds: at least one seed is needed")
    problem = Problem(geometry or default_geometry(), params or WalkerParams(), rules or GaitRules(), int(steps))
    results: dict[tuple[str, int], dict] = {}
    fh = None
    if journal is not None:
        journal = Path(journal)
        signature = _signature(steps, all_settings, problem)
        found = read_journal(journal, signature)
        if found is None or not journal.exists():  # none yet, or another comparison's: start it afresh
            found = {}
            io.write_text(journal, signature + "\n")
        results.update((k, v) for k, v in found.items() if k[0] in planners and k[1] in seeds)
        fh = open(journal, "a", encoding="utf-8")
    resumed = len(results)
    tasks = [((p, s), p, all_settings[p], problem, s) for p in planners for s in seeds if (p, s) not in results]
    total = len(tasks) + resumed
    if progress is not None:
        progress(resumed, total)

    def on_done(key, res):
        if key in results:  # delivered twice (a lost cluster worker): counted once
            return
        results[key] = res
        if fh is not None:
            cell = {"planner": key[0], "seed": key[1], "distance_x": res["distance_x"],
                    "search_seconds": res["search_seconds"]}
            io.append_durably(fh, journal, json.dumps(cell, sort_keys=True) + "\n")
        if progress is not None:
            progress(len(results), total)

    try:
        interrupted = run_cells_or_fault(tasks, workers, on_done, scheduler,
                                         lambda: f"{len(results)} of {total} runs are kept in {journal or 'no file'}")
    finally:
        if fh is not None:
            try:
                fh.close()
            except OSError:
                pass
    beam = [r["distance_x"] for (p, _), r in results.items() if p == "beam"]
    best, source = best_reference(problem, max(beam) if beam else None) or (None, None)
    rows = []
    for p in planners:
        for s in seeds:
            r = results.get((p, s))
            if r is None:
                continue
            rows.append({"planner": p, "seed": s, "steps": int(steps), "distance_x": r["distance_x"],
                         "fraction_of_best": None if best is None else r["distance_x"] / best,
                         "search_seconds": r["search_seconds"], "settings": all_settings[p]})
    out = CompareResult(int(steps), planners, seeds, all_settings, rows, best, source, interrupted,
                        time.perf_counter() - t0, problem=problem)
    out.summary = summarize(out)
    return out


def summarize(result: CompareResult) -> list[dict]:
    """Per planner: ``n``, distance ``mean``/``sd``/``min``/``max``, ``fraction_mean``/``sd``, ``seconds_mean``."""
    out = []
    for p in result.planners:
        sel = [r for r in result.rows if r["planner"] == p]
        if not sel:
            continue
        d = np.array([r["distance_x"] for r in sel])
        t = np.array([r["search_seconds"] for r in sel])
        frac = None if result.best is None else d / result.best
        out.append({"planner": p, "n": len(sel), "distance_mean": float(d.mean()), "distance_sd": sample_sd(d),
                    "distance_min": float(d.min()), "distance_max": float(d.max()),
                    "fraction_mean": None if frac is None else float(frac.mean()),
                    "fraction_sd": None if frac is None else sample_sd(frac),
                    "seconds_mean": float(t.mean())})
    return out


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def compare_csv(result: CompareResult) -> str:
    header = ["planner", "seed", "steps", "distance_x", "fraction_of_best", "search_seconds", "settings"]
    return io.csv_text([header] + [[r["planner"], r["seed"], r["steps"], _fmt(r["distance_x"]),
                                    _fmt(r["fraction_of_best"]), f"{r['search_seconds']:.6f}",
                                    json.dumps(r["settings"], sort_keys=True)] for r in result.rows])


def summary_csv(result: CompareResult) -> str:
    keys = ["planner", "n", "distance_mean", "distance_sd", "distance_min", "distance_max", "fraction_mean",
            "fraction_sd", "seconds_mean"]
    return io.csv_text([keys + ["best", "best_source"]]
                       + [[_fmt(s[k]) if k != "seconds_mean" else f"{s[k]:.6f}" for k in keys]
                          + [_fmt(result.best), result.best_source or ""] for s in result.summary])


def time_label(seconds: float) -> str:
    """A time in plain numbers of a fitting unit: ``120 ms``, ``1.5 s``, ``0.28 ms``, ``35 µs``."""
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs")):
        if seconds >= scale or unit == "µs":
            v = seconds / scale
            return f"{v:.0f} {unit}" if v >= 10 else f"{v:.1f} {unit}" if v >= 1 else f"{v:.2f} {unit}"
    raise AssertionError("unreachable")


def compare_figure(result: CompareResult, path: str | Path) -> Path:
    """``compare.png``: distance mean +- sd, fraction of the best beam result, search time (log); the
    title names the layout and the leg cap, and every bar's label stays inside its plot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from walker.io import save_figure
    from walker.render.canvas import length_label

    summ = result.summary
    names = [s["planner"] for s in summ]
    xs = np.arange(len(summ))
    colors = [COLORS.get(n, "#555555") for n in names]
    fig = Figure(figsize=(11, 4.4), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    labels = []
    ax = axes[0]
    bars = ax.bar(xs, [s["distance_mean"] for s in summ], yerr=[s["distance_sd"] for s in summ], color=colors,
                  capsize=4)
    labels.append(ax.bar_label(bars, labels=[f"{s['distance_mean']:.3f}" for s in summ], fontsize=8, padding=2))
    ax.set_ylabel(length_label("distance x(T) − x(0)"))
    ax.set_title("distance (mean ± sample sd)", fontsize=10)
    ax = axes[1]
    if result.best is not None:
        bars = ax.bar(xs, [s["fraction_mean"] for s in summ], yerr=[s["fraction_sd"] for s in summ], color=colors,
                      capsize=4)
        labels.append(ax.bar_label(bars, labels=[f"{s['fraction_mean']:.1%}" for s in summ], fontsize=8, padding=2))
        ax.set_ylim(0, 1.12)
        ax.axhline(1.0, color="#333333", lw=0.8, ls="--")
        ax.set_title(f"fraction of the best ({result.best:.4f})", fontsize=10)
    else:
        ax.text(0.5, 0.5, "no reference\n(beam not compared)", ha="center", va="center", transform=ax.transAxes)
        ax.set_title("fraction of the best", fontsize=10)
        labels.append([])
    ax.set_ylabel("distance / best")
    ax = axes[2]
    bars = ax.bar(xs, [max(s["seconds_mean"], 1e-6) for s in summ], color=colors)
    labels.append(ax.bar_label(bars, labels=[time_label(s["seconds_mean"]) for s in summ], fontsize=8, padding=2))
    ax.set_yscale("log")
    ax.set_ylabel("search time per run (s, log scale)")
    ax.set_title("search time (mean)", fontsize=10)
    for ax in axes:
        ax.set_xticks(xs)
        ax.set_xticklabels(names, rotation=30, ha="right", rotation_mode="anchor")
        ax.grid(True, axis="y", lw=0.4, color="#dddddd")
        ax.set_axisbelow(True)
    fig.suptitle(f"planners on {compare_problem(result)}: {result.steps} steps, {len(result.seeds)} seeds",
                 fontsize=11)
    fig.tight_layout()
    for ax, texts in zip(axes, labels):
        raise_top_over_labels(ax, texts)
    return save_figure(fig, path)


def compare_problem(result: CompareResult) -> str:
    """The layout and the leg cap of a comparison in words (the default problem's without one)."""
    from gait_search.naming import problem_phrase

    if result.problem is None:
        return problem_phrase("larson14", 1)
    return problem_phrase(result.problem.geometry.name, result.problem.rules.max_legs)


LABEL_MARGIN_PX = 8.0  # room left between a bar's label and the top of its plot


def raise_top_over_labels(ax, texts) -> None:
    """Raise the top of ``ax``'s y axis (linear or log) just enough that every label in ``texts``
    (``bar_label``'s, anchored at a bar's top, a fixed offset above it) lies inside the plot."""
    texts = list(texts)
    if not texts:
        return
    renderer = ax.figure.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    log = ax.get_yscale() == "log"

    def scaled(v):
        return math.log10(v) if log else v

    lo, top = (scaled(v) for v in ax.get_ylim())
    need = top
    for text in texts:
        anchor = float(text.xy[1])
        above = text.get_window_extent(renderer).y1 - ax.transData.transform((0.0, anchor))[1] + LABEL_MARGIN_PX
        room = box.height - above
        if room <= 0:
            continue  # a plot too small for its labels: nothing a higher top can do
        need = max(need, lo + (scaled(anchor) - lo) * box.height / room)
    if need > top:
        ax.set_ylim(top=10.0 ** need if log else need)


def write_compare(result: CompareResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``compare.csv``, ``compare_summary.csv`` and ``compare.png`` into ``out_dir``."""
    from walker.io import write_text

    out = Path(out_dir)
    paths = {"csv": write_text(out / "compare.csv", compare_csv(result)),
             "summary": write_text(out / "compare_summary.csv", summary_csv(result))}
    if result.summary:
        paths["figure"] = compare_figure(result, out / "compare.png")
    return paths
