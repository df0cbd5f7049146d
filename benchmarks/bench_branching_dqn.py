"""The action-branching DQN on joint commands (``max_legs = 14``, larson14): time and greedy distance.

    python benchmarks/bench_branching_dqn.py [--seeds 0,1,2] [--episodes N]

The issue's targets (issue 9): greedy 100-step distance >= 30.56 (80% of the best known joint
gait, 38.196) in <= 10 min on 2 cores; goal >= 34.38 (90%) in <= 3 min. Trains through the Python
API (:func:`gait_search.dqn.start_training` and :func:`~gait_search.dqn.train_dqn` with
``DQNConfig.for_head("branching")``, what ``walker train-dqn --max-legs 14`` runs: the one DQN loop with
its branching head), one fresh process per seed so each pays its own kernel loading, and
prints, as markdown: the wall time of the whole process (imports, numba kernels, training, the
replayed plan), its user CPU time, the training loop's own time, the greedy distance of the
best-evaluated network, its fraction of 38.196, the episode of that evaluation and the legs per
command of the plan; then the mean and sample sd over the seeds. Other processes sharing the CPU
inflate wall times; the user CPU time is what the run itself used.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np

from gait_search.stats import sample_sd

BEST_JOINT_100 = 38.196  # issue 9: independent beam search, larson14, empty command legal

_CHILD = """
import json, sys
from gait_search.domain import Problem
from gait_search.dqn import DQNConfig, start_training, train_dqn
from gait_search.dqn.config import BRANCHING_HEAD
from gait_search.dqn.model_io import greedy_rollout
from walker.gait import GaitRules
seed, overrides = int(sys.argv[1]), json.loads(sys.argv[2])
state = start_training(Problem.make(100, rules=GaitRules(max_legs=14)), DQNConfig.for_head(BRANCHING_HEAD, **overrides), seed)
result = train_dqn(state)
state.online.load_state_dict(state.best_state)
commands, distance, _ = greedy_rollout(state.online, state.head, state.problem, 100, False, seed=seed)
sizes = [int(c).bit_count() for c in commands]
print(json.dumps({"distance": distance, "train_s": result.seconds, "best_episode": result.best_episode,
                  "legs_per_command": sum(sizes) / len(sizes)}))
"""


def run_seed(seed: int, overrides: dict) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _CHILD, str(seed), json.dumps(overrides)], check=True,
                         capture_output=True, text=True).stdout
    row = json.loads(out.strip().splitlines()[-1])
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--episodes", type=int, default=None, help="training episodes (default: the branching head's, DQNConfig.for_head)")
    args = ap.parse_args()
    overrides = {} if args.episodes is None else {"episodes": args.episodes}
    seeds = [int(s) for s in args.seeds.split(",")]
    print("| seed | wall (s) | user CPU (s) | training (s) | greedy 100-step distance | of 38.196 | best at episode "
          "| legs per command |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    for seed in seeds:
        r = run_seed(seed, overrides)
        rows.append(r)
        print(f"| {seed} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['train_s']:.1f} | {r['distance']:.4f} | "
              f"{100 * r['distance'] / BEST_JOINT_100:.1f}% | {r['best_episode']} | {r['legs_per_command']:.2f} |",
              flush=True)
    d = np.array([r["distance"] for r in rows])
    wall = max(r["wall_s"] for r in rows)
    sd = f" ± {sample_sd(d):.4f}" if len(d) > 1 else ""
    print(f"\nmean {d.mean():.4f}{sd} ({100 * d.mean() / BEST_JOINT_100:.1f}% of {BEST_JOINT_100}); "
          f"every seed >= 30.56 (80%): {bool((d >= 30.56).all())}, >= 34.38 (90%): {bool((d >= 34.38).all())}; "
          f"slowest run {wall:.1f} s wall (targets: 600 s, goal 180 s)")


if __name__ == "__main__":
    main()
