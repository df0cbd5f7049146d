"""The learned leaf value against the committed leaf: MCTS means at 100 and 1,000 simulations per step.

    python benchmarks/bench_value.py [--sims 100,1000]

20 steps over seeds 0-4 and 100 steps over seeds 0-2, the default fortified MCTS with
``leaf=committed`` (the default) and ``leaf=learned`` (:mod:`gait_search.value`).
"""

from __future__ import annotations

import argparse

import numpy as np

from gait_search.configs import MCTSConfig
from gait_search.domain import Problem
from gait_search.mcts import mcts_plan

CASES = ((20, 5), (100, 3))  # (steps, seeds)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sims", default="100,1000")
    args = ap.parse_args()
    print("| steps (seeds) | simulations | leaf committed | leaf learned | search s (committed / learned) |")
    print("|---|---:|---:|---:|---:|")
    for steps, seeds in CASES:
        for sims in map(int, args.sims.split(",")):
            row = []
            for leaf in ("committed", "learned"):
                plans = [mcts_plan(Problem.make(steps), MCTSConfig(simulations=sims, leaf=leaf), seed)
                         for seed in range(seeds)]
                row.append((np.mean([p.distance_x for p in plans]), np.mean([p.search_seconds for p in plans])))
            print(f"| {steps} (0-{seeds - 1}) | {sims:,} | {row[0][0]:.4f} | {row[1][0]:.4f} | "
                  f"{row[0][1]:.2f} / {row[1][1]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
