"""CMA-ES (pycma) on the 20-step problem, seeds 0-4: the baseline of the MCTS thesis.

    python benchmarks/bench_cmaes.py [--seeds 5] [--steps 20]

Prints, for the default settings and a few budgets: distance mean +- sample sd, fraction of the
best known gait (2.6454 for 20 steps), evaluations, mean search seconds (kernels already loaded),
and the wall time of one whole ``walker cmaes --steps 20`` command in a fresh process (imports,
kernel loading, search and the result folder with its GIF). Last, the closed loop with unreliable
commands: p_switch 0.8, 100 steps, seeds 0-4, each run checked against ``walker simulate --p-switch
0.8 --seed S`` (the replay).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gait_search.cmaes import cmaes_plan
from gait_search.configs import CMAESConfig
from gait_search.domain import Problem
from gait_search.reference import BEST_KNOWN
from gait_search.stats import sample_sd
from walker.model import simulate
from walker.params import WalkerParams

BUDGETS = (2700, 10000, 30000)  # 2,700: the reference budget; 10,000: the default


def command_seconds(steps: int) -> float:
    """Wall time of ``walker cmaes --steps STEPS`` (with the animation) in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).parent / "walker"), "cmaes", "--steps", str(steps), "--out",
                        str(Path(tmp) / "run")], check=True, capture_output=True)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    args = ap.parse_args()
    problem = Problem.make(args.steps)
    best = BEST_KNOWN.get(args.steps)
    cmaes_plan(Problem.make(4), CMAESConfig(population=4, evaluations=8))  # load the kernels, untimed
    print(f"| budget (evaluations) | distance (mean ± sd, seeds 0-{args.seeds - 1}) | fraction of best | "
          "search time |")
    print("|---:|---:|---:|---:|")
    for budget in BUDGETS:
        plans = [cmaes_plan(problem, CMAESConfig(evaluations=budget), seed) for seed in range(args.seeds)]
        d = np.array([p.distance_x for p in plans])
        frac = f"{d.mean() / best:.2%}" if best else "-"
        mark = " (default)" if budget == CMAESConfig().evaluations else ""
        print(f"| {plans[0].extras['evaluations']:,}{mark} | {d.mean():.4f} ± {sample_sd(d):.4f} | {frac} | "
              f"{np.mean([p.search_seconds for p in plans]):.2f} s |")
    print(f"\nwhole command `walker cmaes --steps {args.steps}` (fresh process, with the GIF): "
          f"{command_seconds(args.steps):.2f} s")
    closed_loop()


def closed_loop(p_switch: float = 0.8, steps: int = 100, seeds: int = 5) -> None:
    problem = Problem.make(steps, params=WalkerParams(p_switch=p_switch))
    plans = [cmaes_plan(problem, CMAESConfig(), seed) for seed in range(seeds)]
    d = np.array([p.distance_x for p in plans])
    replayed = all(simulate(p.legs, problem.geometry, problem.params, seed=s).distance_x == p.distance_x
                   for s, p in enumerate(plans))
    print(f"closed loop, p_switch {p_switch}, {steps} steps, seeds 0-{seeds - 1}: {d.mean():.4f} ± {sample_sd(d):.4f} "
          f"(min {d.min():.4f}, max {d.max():.4f}), {np.mean([p.extras['replans'] for p in plans]):.1f} re-plans, "
          f"{np.mean([p.search_seconds for p in plans]):.1f} s per run; replayed by simulate: {replayed}")


if __name__ == "__main__":
    main()
