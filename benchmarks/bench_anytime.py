"""The anytime property and unreliable commands: the figures of issue 10.

    python benchmarks/bench_anytime.py sims [--record runs.jsonl] [--plot docs/anytime.png] [--sims 100,1000,10000]
    python benchmarks/bench_anytime.py unreliable [--seeds 10] [--beam-seeds 10] [--p-switch 0.8] [--steps 100]
    python benchmarks/bench_anytime.py budget [--budgets 0.002,0.02,0.2] [--steps 20] [--seeds 5]

``sims``: mean distance of the old default MCTS (``plan_completion=none``) and the new one
(``greedy``: the fortified rollout) against simulations per step, 20 steps (seeds 0-4) and 100
steps (seeds 0-2), with the best known gait. Each run is appended to ``--record`` as one JSON line
as soon as it ends and runs already recorded are not repeated, so a long sweep can be stopped and
resumed (10,000 simulations at 100 steps take ~1-1.5 s per seed here); the table and the plot are
drawn from the records.

``budget``: the same comparison with ``--time-budget`` seconds of search per step instead of a
simulation count, run as ``walker sweep --vary time_budget=...`` runs it (``gait_search.sweep.run_sweep``,
one process), old against new default; the mean distance and the mean simulations per step at each budget.
A time budget makes the search depend on the clock, so these figures move a little from run to run.

``unreliable``: each planner's distance per seed at ``p_switch < 1`` (all closed loop), the mean and
the mean search time. Every distance is checked against ``walker.model.simulate(legs, seed=seed)``
(what ``walker simulate --legs ... --p-switch P --seed S`` prints). Beam re-plans from scratch after
every failed toggle, so width 1000 is slow (tens of seconds per run): ``--beam-seeds`` runs it on
fewer seeds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from walker.model import simulate
from walker.params import WalkerParams
from gait_search.beam import beam_search, greedy_plan
from gait_search.domain import Problem
from gait_search.mcts import MCTSConfig, mcts_plan
from gait_search.reference import BEST_KNOWN

HORIZON_SEEDS = {20: 5, 100: 3}  # steps -> seeds 0..n-1 (the table)
COMPLETIONS = {"none": "old default (root choice)", "greedy": "new default (fortified rollout)"}


def sims(args) -> None:
    record = Path(args.record)
    done = {}
    if record.exists():
        for line in record.read_text().splitlines():
            r = json.loads(line)
            done[(r["completion"], r["steps"], r["simulations"], r["seed"])] = r
    mcts_plan(Problem.make(3), MCTSConfig(), 0)  # load the kernels outside the timings
    budgets = [int(s) for s in args.sims.split(",")]
    for steps, n_seeds in HORIZON_SEEDS.items():
        for sims_per_step in budgets:
            for completion in args.completions.split(","):
                for seed in range(n_seeds):
                    key = (completion, steps, sims_per_step, seed)
                    if key in done:
                        continue
                    config = MCTSConfig(simulations=sims_per_step, plan_completion=completion)
                    plan = mcts_plan(Problem.make(steps), config, seed)
                    done[key] = {"completion": completion, "steps": steps, "simulations": sims_per_step,
                                 "seed": seed, "distance": plan.distance_x, "search_seconds": plan.search_seconds}
                    with record.open("a") as f:
                        f.write(json.dumps(done[key]) + "\n")
    table(done, budgets)
    if args.plot:
        plot(done, budgets, args.plot)


def curve(done, completion, steps, budgets):
    """(budget, mean distance) for the budgets whose every seed finished."""
    out = []
    for b in budgets:
        d = [done[(completion, steps, b, s)]["distance"] for s in range(HORIZON_SEEDS[steps])
             if (completion, steps, b, s) in done]
        if len(d) == HORIZON_SEEDS[steps]:
            out.append((b, float(np.mean(d))))
    return out


def table(done, budgets) -> None:
    print("| planner | steps | seeds | " + " | ".join(f"{b:,} sims" for b in budgets) + " | best known |")
    print("|---|---:|---|" + "---:|" * (len(budgets) + 1))
    for steps, n_seeds in HORIZON_SEEDS.items():
        for completion, name in COMPLETIONS.items():
            means = dict(curve(done, completion, steps, budgets))
            cells = [f"{means[b]:.4f}" if b in means else "-" for b in budgets]
            print(f"| {name} | {steps} | 0-{n_seeds - 1} | " + " | ".join(cells) + f" | {BEST_KNOWN[steps]:.4f} |")
    print("\nmean search time per plan (s):")
    for steps in HORIZON_SEEDS:
        for completion in COMPLETIONS:
            times = {b: np.mean([r["search_seconds"] for k, r in done.items() if k[:3] == (completion, steps, b)])
                     for b in budgets if any(k[:3] == (completion, steps, b) for k in done)}
            print(f"  {completion:6s} {steps:3d} steps: " + ", ".join(f"{b}: {t:.3f}" for b, t in times.items()))


def plot(done, budgets, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(HORIZON_SEEDS), figsize=(10, 4))
    for ax, (steps, n_seeds) in zip(axes, HORIZON_SEEDS.items()):
        for completion, name in COMPLETIONS.items():
            pts = curve(done, completion, steps, budgets)
            if pts:
                ax.plot(*zip(*pts), marker="o", label=name)
        ax.axhline(BEST_KNOWN[steps], color="k", ls="--", lw=1, label="best known before (wide beam)")
        ax.set_xscale("log")
        ax.set_xlabel("simulations per step")
        ax.set_ylabel("distance x(T) - x(0) (layout units)")
        ax.set_title(f"{steps} steps, mean of seeds 0-{n_seeds - 1}")
        ax.legend(fontsize=8)
    fig.suptitle("walker mcts: distance against simulations per step, old vs new default")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def unreliable(args) -> None:
    problem = Problem.make(args.steps, params=WalkerParams(p_switch=args.p_switch))
    planners = {
        "greedy, lagged (default)": (lambda s: greedy_plan(problem, seed=s), args.seeds),
        f"beam, width {args.beam_width}": (lambda s: beam_search(problem, args.beam_width, s), args.beam_seeds),
        "MCTS default (fortified rollout)": (lambda s: mcts_plan(problem, MCTSConfig(), s), args.seeds),
        "MCTS, plan_completion=none (old)": (
            lambda s: mcts_plan(problem, MCTSConfig(plan_completion="none"), s), args.seeds),
    }
    greedy_plan(Problem.make(3, params=problem.params), seed=0)  # load the kernels outside the timings
    mcts_plan(Problem.make(3, params=problem.params), MCTSConfig(), 0)
    print(f"p_switch {args.p_switch}, {args.steps} steps")
    print("| planner | seeds | distances | mean | search time |")
    print("|---|---|---|---:|---:|")
    for name, (fn, seeds) in planners.items():
        if seeds == 0:
            continue
        plans = [fn(seed) for seed in range(seeds)]
        for p in plans:
            replay = simulate(p.legs, problem.geometry, problem.params, seed=p.seed)
            assert replay.distance_x == p.distance_x, (name, p.seed)
        d = np.array([p.distance_x for p in plans])
        print(f"| {name} | 0-{seeds - 1} | {' '.join(f'{x:.3f}' for x in d)} | {d.mean():.3f} | "
              f"{np.mean([p.search_seconds for p in plans]):.2f} s |", flush=True)


def budget(args) -> None:
    import tempfile

    from gait_search.sweep import run_sweep

    budgets = [float(b) for b in args.budgets.split(",")]
    print(f"| {args.steps} steps, seeds 0-{args.seeds - 1} | " + " | ".join(f"{b:g} s per step" for b in budgets) + " |")
    print("|---|" + "---:|" * len(budgets))
    for completion in ("none", "greedy"):
        with tempfile.TemporaryDirectory() as tmp:
            result = run_sweep("mcts", "time_budget", budgets, range(args.seeds), args.steps,
                               {"plan_completion": completion}, out_dir=tmp, workers=1)
        means = {s["value"]: s["distance_mean"] for s in result.summary()}
        print(f"| {COMPLETIONS[completion]} | " + " | ".join(f"{means[b]:.4f}" for b in budgets) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="part", required=True)
    s = sub.add_parser("sims")
    s.add_argument("--record", default="anytime_runs.jsonl")
    s.add_argument("--sims", default="100,1000,10000")
    s.add_argument("--completions", default="greedy,none")
    s.add_argument("--plot", default=None)
    u = sub.add_parser("unreliable")
    u.add_argument("--seeds", type=int, default=10)
    u.add_argument("--beam-seeds", type=int, default=10)
    u.add_argument("--beam-width", type=int, default=1000)
    u.add_argument("--p-switch", type=float, default=0.8)
    u.add_argument("--steps", type=int, default=100)
    b = sub.add_parser("budget")
    b.add_argument("--budgets", default="0.002,0.02,0.2")
    b.add_argument("--steps", type=int, default=20)
    b.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    {"sims": sims, "unreliable": unreliable, "budget": budget}[args.part](args)


if __name__ == "__main__":
    main()
