"""The best-known table of gait_search/reference.py, searched again: wide beam against the default MCTS.

    python benchmarks/bench_reference.py [--seeds 5] [--width 3000]

For every horizon of the table it prints the table's value, the best of a width-``--width`` beam and of the
default MCTS over seeds 0..``--seeds``-1, and the gait that did best when it beats the table (1-based legs, as
``reference.BEST_GAITS`` lists them), so the table can be checked and extended by anyone.
"""

from __future__ import annotations

import argparse

from gait_search.beam import beam_search
from gait_search.domain import Problem
from gait_search.mcts import mcts_plan
from gait_search.reference import BEST_KNOWN


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--width", type=int, default=3000)
    args = ap.parse_args()
    print("| steps | table | beam | MCTS (best seed) | better gait |")
    print("|---:|---:|---:|---:|---|")
    for steps, known in sorted(BEST_KNOWN.items()):
        problem = Problem.make(steps)
        beam = beam_search(problem, args.width, 0)
        mcts = max((mcts_plan(problem, None, s) for s in range(args.seeds)), key=lambda p: p.distance_x)
        best = max((beam, mcts), key=lambda p: p.distance_x)
        better = ",".join(map(str, best.legs)) if best.distance_x > known else ""
        print(f"| {steps} | {known!r} | {beam.distance_x!r} | {mcts.distance_x!r} | {better} |", flush=True)


if __name__ == "__main__":
    main()
