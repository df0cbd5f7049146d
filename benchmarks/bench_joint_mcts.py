"""Joint-command MCTS (issue 9): quality and speed with several cirri per step.

    python benchmarks/bench_joint_mcts.py [--seeds 10] [--seeds-100 3]

Prints a markdown table: larson14 with ``--max-legs 14`` at 20 steps (seeds 0..seeds-1: mean +- sample
sd, fraction of the best known 7.1233, median search seconds) and at 100 steps (fraction of 38.196),
then a 63-cirrus layout (a 9 x 7 grid over larson14's bounding box) with ``--max-legs 63`` at 20
steps against one-leg MCTS there, with the wall time of the whole plan (kernel loading included).
Every run uses the default MCTS settings (depth 4, 100 simulations per step).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from walker.gait import GaitRules
from walker.geometry import Geometry, default_geometry
from gait_search.configs import MCTSConfig
from gait_search.domain import Problem
from gait_search.mcts import mcts_plan
from gait_search.mcts.joint import joint_mcts_plan
from gait_search.stats import sample_sd

BEST_KNOWN = {20: 7.1233, 100: 38.196}  # issue 9: larson14, every leg may move, independent beam search


def grid_layout(n_cols: int = 9, n_rows: int = 7) -> Geometry:
    """``n_cols * n_rows`` cirri on a grid over larson14's bounding box (63 by default)."""
    bases = default_geometry().bases
    lo, hi = bases.min(axis=0), bases.max(axis=0)
    xs, ys = np.linspace(lo[0], hi[0], n_cols), np.linspace(lo[1], hi[1], n_rows)
    return Geometry(tuple(f"c{i + 1}" for i in range(n_cols * n_rows)),
                    np.array([(x, y) for y in ys for x in xs]), f"grid{n_cols * n_rows}")


def larson14_row(steps: int, seeds: int) -> str:
    problem = Problem.make(steps, rules=GaitRules(3, True, 14))
    plans = [joint_mcts_plan(problem, MCTSConfig(), seed=s) for s in range(seeds)]
    x = [p.distance_x for p in plans]
    legs = np.mean([np.mean([bin(c).count("1") for c in p.commands.tolist()]) for p in plans])
    return (f"| larson14, `--max-legs 14`, {steps} steps, seeds 0-{seeds - 1} | {np.mean(x):.4f} +- "
            f"{sample_sd(x):.4f} (min {min(x):.4f}) | {np.mean(x) / BEST_KNOWN[steps]:.2%} of {BEST_KNOWN[steps]} | "
            f"{np.median([p.search_seconds for p in plans]):.3f} s | {legs:.1f} legs per command |")


def grid_rows(steps: int = 20) -> list[str]:
    geometry = grid_layout()
    rows = []
    for label, run, rules in (("joint MCTS, `--max-legs 63`", joint_mcts_plan, GaitRules(3, True, 63)),
                              ("one-leg MCTS", mcts_plan, GaitRules())):
        start = time.perf_counter()
        plan = run(Problem.make(steps, geometry=geometry, rules=rules), MCTSConfig(), 0)
        wall = time.perf_counter() - start
        rows.append(f"| {geometry.name} ({geometry.n_cirri} cirri), {label}, {steps} steps, seed 0 | "
                    f"{plan.distance_x:.6g} | | {plan.search_seconds:.3f} s (whole plan {wall:.1f} s) | |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seeds-100", type=int, default=3)
    args = ap.parse_args()
    # load (or compile) every kernel once, so that no row pays for it
    joint_mcts_plan(Problem.make(3, rules=GaitRules(3, True, 14)), MCTSConfig(simulations=4), seed=0)
    print("| problem | distance x | of best known | median search | |")
    print("|---|---:|---:|---:|---|")
    print(larson14_row(20, args.seeds))
    print(larson14_row(100, args.seeds_100))
    for row in grid_rows():
        print(row)


if __name__ == "__main__":
    main()
