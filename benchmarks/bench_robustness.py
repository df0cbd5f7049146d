"""Robustness to unreliable commands: distance against ``p_switch``, one line per planner (issue 10).

    python benchmarks/bench_robustness.py [--steps 100] [--seeds 5] [--p-switch 0.5,0.6,0.7,0.8,0.9,1.0]
        [--width 100] [--plot docs/robustness.png] [--out outputs/bench_robustness] [--workers 2]
    python benchmarks/bench_robustness.py beam1000 [--seeds 10] [--p-switch 0.8]
    python benchmarks/bench_robustness.py chance [--seeds 10] [--p-switch 0.8]

The default run is ``walker sweep --planner P --vary p_switch=... --steps 100 --seeds 5`` for every
planner (mcts, beam at width 100, greedy, random, cmaes; their other settings at the defaults),
through :func:`gait_search.sweep.run_sweep`: each planner's ``sweep.csv`` lands in ``--out/P`` (so a
stopped run resumes), the table prints mean ± sample sd per (planner, p_switch), and the plot is
``docs/robustness.png``. Every planner runs closed loop: it re-plans from the real outcome when a
toggle fails (cmaes re-runs its evolution for the steps left).

``chance``: MCTS at p_switch 0.8, 100 steps, seeds 0-9, with and without chance nodes (``chance``),
for the default fortified search and for the root choice alone (``plan_completion=none``).

``beam1000``: beam at its default width 1000, 100 steps, seeds 0-9 (the issue's target: mean >= 18.0
at p_switch 0.8). It re-plans after every failed toggle, so it takes minutes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gait_search.stats import sample_sd
from gait_search.sweep import parse_list, run_sweep

PLANNERS = ("mcts", "beam", "greedy", "random", "cmaes")
COLOURS = {"mcts": "#1f5fa8", "beam": "#2a9d3f", "greedy": "#e8731a", "random": "#888888", "cmaes": "#9b3fb5"}
X_LABEL = "probability that a command succeeds (p_switch)"
Y_LABEL = "distance in 100 steps (layout units)"


def planner_settings(planner: str, width: int) -> dict:
    return {"width": width} if planner == "beam" else {}


def sweep_planner(planner: str, args, settings: dict, out: Path):
    return run_sweep(planner, "p_switch", parse_list(args.p_switch, "--p-switch"), range(args.seeds), args.steps,
                     settings, out_dir=out, workers=args.workers)


def robustness(args) -> None:
    results = {}
    for planner in PLANNERS:
        res = sweep_planner(planner, args, planner_settings(planner, args.width), Path(args.out) / planner)
        results[planner] = (res.summary(), res.cells())
        for s in results[planner][0]:
            print(f"{planner:7s} p_switch={s['value']:.1f}  distance {s['distance_mean']:8.4f} ± "
                  f"{s['distance_sd']:.4f}  (n={s['n']}, min {s['distance_min']:.4f}, max {s['distance_max']:.4f}, "
                  f"search {s['seconds_mean']:.3f} s)", flush=True)
    if args.plot:
        plot(results, args)
        print(f"plot: {args.plot}")


def plot(results: dict, args) -> None:
    """Top: distance (mean ± sample sd) per planner. Bottom: each closed-loop planner's distance minus
    greedy's on the same seed (the same toggle draws), where the top panel's lines overlap."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from walker.io import save_figure

    fig = Figure(figsize=(7.5, 7.0), dpi=100)
    FigureCanvasAgg(fig)
    ax, low = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    greedy = {(c["value"], c["seed"]): c["distance_x"] for c in results["greedy"][1]}
    for planner, (summary, cells) in results.items():
        label = planner + (f" (width {args.width})" if planner == "beam" else "")
        xs = [s["value"] for s in summary]
        ax.errorbar(xs, [s["distance_mean"] for s in summary], yerr=[s["distance_sd"] for s in summary],
                    color=COLOURS[planner], marker="o", ms=4, lw=1.4, capsize=3, label=label)
        if planner in ("mcts", "beam"):
            gaps = [[c["distance_x"] - greedy[(c["value"], c["seed"])] for c in cells if c["value"] == x] for x in xs]
            low.errorbar(xs, [sum(g) / len(g) for g in gaps], yerr=[sample_sd(g) if len(g) > 1 else 0.0 for g in gaps],
                         color=COLOURS[planner], marker="o", ms=4, lw=1.4, capsize=3, label=f"{label} − greedy")
    steps_label = Y_LABEL if args.steps == 100 else f"distance in {args.steps} steps (layout units)"
    ax.set_ylabel(steps_label)
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax.set_title(f"Distance against command reliability: {args.steps} steps, seeds 0-{args.seeds - 1}, "
                 "mean ± sample sd", fontsize=10)
    low.axhline(0.0, color="#e8731a", lw=1.0, ls="--")
    low.set_ylabel("minus greedy, same seed\n(layout units)")
    low.set_xlabel(X_LABEL)
    low.legend(loc="best", fontsize=8, framealpha=0.85)
    for a in (ax, low):
        a.grid(True, lw=0.4, color="#dddddd")
    fig.tight_layout()
    save_figure(fig, args.plot)


def beam1000(args) -> None:
    res = sweep_planner("beam", args, {"width": 1000}, Path(args.out) / "beam1000")
    for s in res.summary():
        print(f"beam width 1000, p_switch={s['value']}, {args.steps} steps, seeds 0-{args.seeds - 1}: mean "
              f"{s['distance_mean']:.4f} ± {s['distance_sd']:.4f} (min {s['distance_min']:.4f}, "
              f"max {s['distance_max']:.4f}), search {s['seconds_mean']:.1f} s per run")


def chance(args) -> None:
    for completion in ("greedy", "none"):
        for with_chance in (False, True):
            settings = {"chance": with_chance, "plan_completion": completion}
            res = sweep_planner("mcts", args, settings, Path(args.out) / f"chance_{with_chance}_{completion}")
            for s in res.summary():
                print(f"mcts plan_completion={completion} chance={str(with_chance).lower()}: p_switch={s['value']}, "
                      f"{args.steps} steps, seeds 0-{args.seeds - 1}: mean {s['distance_mean']:.4f} ± "
                      f"{s['distance_sd']:.4f}, search {s['seconds_mean']:.2f} s per run", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", nargs="?", default="robustness", choices=("robustness", "beam1000", "chance"))
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default 5; beam1000: 10)")
    ap.add_argument("--p-switch", default=None, help="default 0.5-1.0 in 0.1 steps (beam1000: 0.8)")
    ap.add_argument("--width", type=int, default=100, help="beam width of the robustness sweep")
    ap.add_argument("--plot", default="docs/robustness.png")
    ap.add_argument("--out", default="outputs/bench_robustness")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    if args.what in ("beam1000", "chance"):
        args.seeds = args.seeds or 10
        args.p_switch = args.p_switch or "0.8"
        (beam1000 if args.what == "beam1000" else chance)(args)
    else:
        args.seeds = args.seeds or 5
        args.p_switch = args.p_switch or "0.5,0.6,0.7,0.8,0.9,1.0"
        robustness(args)


if __name__ == "__main__":
    main()
