"""CMA-ES (pycma) on the 20-step problem, seeds 0-4: the baseline of the MCTS thesis.

    python benchmarks/bench_cmaes.py [--seeds 5] [--steps 20] [--joint-only]

Prints, for the default settings and a few budgets: distance mean +- sample sd, fraction of the
best known gait (2.6454 for 20 steps), evaluations, mean search seconds (kernels already loaded),
and the wall time of one whole ``walker cmaes --steps 20`` command in a fresh process (imports,
kernel loading, search and the result folder with its GIF). Last, the closed loop with unreliable
commands: p_switch 0.8, 100 steps, seeds 0-4, each run checked against ``walker simulate --p-switch
0.8 --seed S`` (the replay). Then joint commands: ``walker cmaes --max-legs K --steps 20`` for K = 14
(best known 7.1233) and K = 3 (5.810), seeds 0-4, at the default budget and 30,000 evaluations, with
the whole command's wall time (``--joint-only`` prints only these).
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
from walker.gait import GaitRules
from walker.model import simulate
from walker.params import WalkerParams
from bench_joint import BEST_KNOWN as JOINT_BEST, CAPPED_BEST

BUDGETS = (2700, 10000, 30000)  # 2,700: the reference budget; 10,000: the default
JOINT_BUDGETS = (10000, 30000)


def command_seconds(steps: int, *options: str) -> float:
    """Wall time of ``walker cmaes --steps STEPS [OPTIONS]`` (with the animation) in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).parent / "walker"), "cmaes", "--steps", str(steps), *options,
                        "--out", str(Path(tmp) / "run")], check=True, capture_output=True)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--joint-only", action="store_true", help="only the joint-command (--max-legs) figures")
    args = ap.parse_args()
    if args.joint_only:
        return joint(args.seeds)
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
    joint(args.seeds)


def closed_loop(p_switch: float = 0.8, steps: int = 100, seeds: int = 5) -> None:
    problem = Problem.make(steps, params=WalkerParams(p_switch=p_switch))
    plans = [cmaes_plan(problem, CMAESConfig(), seed) for seed in range(seeds)]
    d = np.array([p.distance_x for p in plans])
    replayed = all(simulate(p.legs, problem.geometry, problem.params, seed=s).distance_x == p.distance_x
                   for s, p in enumerate(plans))
    print(f"closed loop, p_switch {p_switch}, {steps} steps, seeds 0-{seeds - 1}: {d.mean():.4f} ± {sample_sd(d):.4f} "
          f"(min {d.min():.4f}, max {d.max():.4f}), {np.mean([p.extras['replans'] for p in plans]):.1f} re-plans, "
          f"{np.mean([p.search_seconds for p in plans]):.1f} s per run; replayed by simulate: {replayed}")


def joint(seeds: int, steps: int = 20) -> None:
    """``walker cmaes --max-legs K``: the best-subset decoding, against the best known joint gaits."""
    cmaes_plan(Problem.make(4, rules=GaitRules(max_legs=3)), CMAESConfig(population=4, evaluations=8))  # kernels
    print(f"\njoint commands, {steps} steps, seeds 0-{seeds - 1}:\n")
    print("| --max-legs | budget (evaluations) | distance (mean ± sd) | min - max | fraction of best known | "
          "search time |")
    print("|---:|---:|---:|---:|---:|---:|")
    for cap, best in ((14, JOINT_BEST[20]), (3, CAPPED_BEST[3])):
        problem = Problem.make(steps, rules=GaitRules(max_legs=cap))
        for budget in JOINT_BUDGETS:
            plans = [cmaes_plan(problem, CMAESConfig(evaluations=budget), seed) for seed in range(seeds)]
            d = np.array([p.distance_x for p in plans])
            mark = " (default)" if budget == CMAESConfig().evaluations else ""
            print(f"| {cap} | {budget:,}{mark} | {d.mean():.4f} ± {sample_sd(d):.4f} | "
                  f"{d.min():.4f} - {d.max():.4f} | {d.mean() / best:.2%} of {best:.4f} | "
                  f"{np.mean([p.search_seconds for p in plans]):.2f} s |")
    for cap in (14, 3):
        print(f"whole command `walker cmaes --max-legs {cap} --steps {steps}` (fresh process, with the GIF): "
              f"{command_seconds(steps, '--max-legs', str(cap)):.2f} s")


if __name__ == "__main__":
    main()
