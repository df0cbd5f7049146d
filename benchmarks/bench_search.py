"""Planner quality and speed on the default problem, horizons 20 and 100, seeds 0-9.

    python benchmarks/bench_search.py [--seeds 10]

Prints a markdown table: distance mean +- sample sd, fraction of the best known distance for the horizon
(gait_search/reference.py), the mean search time per plan, and the `walker compare` flags that print the
same row.
Search times exclude loading the compiled kernels (numba's disk cache), which every process pays
once (~0.5 s, see bench_sim.py for whole-command times).
"""

from __future__ import annotations

import argparse

import numpy as np

from gait_search.random_gait import random_plan
from gait_search.beam import beam_search, greedy_plan
from gait_search.cmaes import cmaes_plan
from gait_search.configs import CMAESConfig, GreedyConfig
from gait_search.domain import Problem
from gait_search.mcts import MCTSConfig, mcts_plan
from gait_search.reference import BEST_GAITS, BEST_KNOWN, MCTS_SOURCE, SOURCE
from gait_search.stats import sample_sd
from gait_search.cli.common import format_seconds

# name -> (how to run it here, the `walker compare --steps T --seeds 10` flags that print the same row)
PLANNERS = {
    "random legal": (lambda p, s: random_plan(p, seed=s), "--planners random"),
    "greedy, immediate reward (the study's)": (
        lambda p, s: greedy_plan(p, GreedyConfig("immediate", "lowest"), s),
        "--planners greedy --set greedy.score=immediate --set greedy.ties=lowest"),
    "greedy, lagged (default)": (lambda p, s: greedy_plan(p, GreedyConfig("lagged", "random"), s),
                                 "--planners greedy"),
    "beam, width 1000": (lambda p, s: beam_search(p, 1000, s), "--planners beam --width 1000"),
    "CMA-ES (default, 10,000 evaluations)": (lambda p, s: cmaes_plan(p, CMAESConfig(), s), "--planners cmaes"),
    "MCTS, study-like (zero leaf, mean backup, c=1, no plan completion)": (
        lambda p, s: mcts_plan(p, MCTSConfig(leaf="zero", backup="mean", final="value", exploration=1.0,
                                             plan_completion="none"), s),
        "--planners mcts --set mcts.leaf=zero --set mcts.backup=mean --set mcts.final=value "
        "--set mcts.exploration=1 --set mcts.plan_completion=none"),
    "MCTS without plan completion (the 0.1 default)": (
        lambda p, s: mcts_plan(p, MCTSConfig(plan_completion="none"), s),
        "--planners mcts --set mcts.plan_completion=none"),
    "MCTS default (depth 4, 100 sims, committed leaf, max backup, plan completion)": (
        lambda p, s: mcts_plan(p, MCTSConfig(), s), "--planners mcts"),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--horizons", default="20,100")
    ap.add_argument("--no-sweeps", action="store_true", help="only the table")
    args = ap.parse_args()
    for fn, _ in PLANNERS.values():  # load every kernel once, outside the timings
        fn(Problem.make(3), 0)
    print("| planner | steps | distance (mean ± sd) | fraction of best | search time | `walker compare --steps T --seeds 10` |")
    print("|---|---:|---:|---:|---:|---|")
    for steps in map(int, args.horizons.split(",")):
        problem = Problem.make(steps)
        best = BEST_KNOWN[steps]
        for name, (fn, flags) in PLANNERS.items():
            plans = [fn(problem, seed) for seed in range(args.seeds)]
            d = np.array([p.distance_x for p in plans])
            t = np.array([p.search_seconds for p in plans])
            print(f"| {name} | {steps} | {d.mean():.4f} ± {sample_sd(d):.4f} | {d.mean() / best:.2%} | "
                  f"{format_seconds(t.mean())} | `{flags}` |", flush=True)
        print(f"| best known ({MCTS_SOURCE if steps in BEST_GAITS else SOURCE}) | {steps} | {best:.4f} | 100% | | |")
    if not args.no_sweeps:
        sweeps()


def sweeps() -> None:
    """The sweeps the results page quotes: the exploration constant (MCTS without plan completion, the
    0.1 default, where it mattered), and depth under the study's settings (also without plan completion)."""
    print("\nexploration constant, MCTS without plan completion, 100 steps, seeds 0-9 (mean distance):")
    problem = Problem.make(100)
    for c in (0.5, 1.0, 2.0, 4.0, 8.0):
        d = [mcts_plan(problem, MCTSConfig(exploration=c, plan_completion="none"), s).distance_x for s in range(10)]
        print(f"  c = {c:<4}  {np.mean(d):.4f}")
    print("\ndepth, study-like MCTS (zero leaf, mean backup, mean-value choice, c = 1, no plan completion), "
          "15 steps, seeds 0-9:")
    problem = Problem.make(15)
    for depth in range(1, 11):
        config = MCTSConfig(depth=depth, leaf="zero", backup="mean", final="value", exploration=1.0,
                            plan_completion="none")
        d = np.array([mcts_plan(problem, config, s).distance_x for s in range(10)])
        print(f"  depth {depth:2d}  {d.mean():.4f} ± {sample_sd(d):.4f}")
    print("\nbeam width 3000:")
    for steps in (20, 100):
        plan = beam_search(Problem.make(steps), 3000, 0)
        print(f"  {steps} steps: {plan.distance_x:.4f} in {plan.search_seconds:.2f} s")


if __name__ == "__main__":
    main()
