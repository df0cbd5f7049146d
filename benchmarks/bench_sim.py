"""Simulator speed: scalar and batched kernels, snapshot cost, whole-command times.

    python benchmarks/bench_sim.py [--processes K [--code OTHER_CHECKOUT ...]]

Prints one figure per line. Everything runs on one core (numba kernels are single-threaded).

A kernel's speed differs from one process to the next on a shared machine by far more than between
versions (the same machine code measured 178-284 ns per batched step in alternating processes of a
2-core VM): ``--processes K`` measures the kernels in K fresh processes per checkout, alternating
between this checkout and each ``--code`` one, and prints their mean and sample standard deviation.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

from walker import physics
from walker.geometry import default_geometry
from walker.layout import HEADER
from walker.model import Walker
from walker.params import WalkerParams

STUDY_US_PER_STEP = 49.0  # the study's Python port of Larson's model, on this machine
BATCHES = (256, 1024, 8192)  # walkers per call of the batched kernel
ROOT = Path(__file__).resolve().parent.parent


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def kernel_speeds() -> dict[str, float]:
    """ns per step of the scalar kernel (a 1 M-step rollout, every state recorded) and of the batched
    kernel at each of :data:`BATCHES`."""
    g = default_geometry()
    prm = WalkerParams().kernel_vector(g.span)
    rng = np.random.default_rng(0)
    s0 = physics.initial_state(g.bases)
    n = g.n_cirri

    # scalar: one walker, a long random command sequence, the whole loop in numba
    T = 1_000_000
    legs = rng.integers(0, n, T)
    us = np.zeros(T)
    xyt, modes = np.empty((T + 1, HEADER)), np.empty((T + 1, n), np.uint8)  # x, y, theta per step
    physics.rollout_inplace(s0.copy(), legs[:10], us[:10], prm, xyt[:11], modes[:11])
    speeds = {"scalar": best_of(lambda: physics.rollout_inplace(s0.copy(), legs, us, prm, xyt, modes), 3) / T * 1e9}

    # batched: B walkers, B commands per call
    for B in BATCHES:
        states = np.tile(s0, (B, 1))
        blegs = rng.integers(-1, n, (50, B))
        bus = np.zeros(B)
        rewards = np.empty(B)
        physics.step_batch(states, blegs[0], bus, prm, rewards)

        def run():
            for row in blegs:
                physics.step_batch(states, row, bus, prm, rewards)

        speeds[f"batched B={B}"] = best_of(run, 5) / blegs.size * 1e9
    return speeds


def kernels_in_processes(checkouts: list[Path], processes: int) -> None:
    """The kernel speeds of each checkout, measured in ``processes`` fresh processes each (alternating)."""
    from gait_search.stats import sample_sd

    runs = {code: [] for code in checkouts}
    scratch = tempfile.mkdtemp()  # the children's working folder: no checkout's code comes first there
    for _ in range(processes):
        for code in checkouts:
            env = dict(os.environ, PYTHONPATH=str(code) + os.pathsep + os.environ.get("PYTHONPATH", ""))
            child = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--kernels-json"], env=env,
                                   cwd=scratch, capture_output=True, text=True, check=True)
            runs[code].append(json.loads(child.stdout.splitlines()[-1]))
    names = list(runs[checkouts[0]][0])
    print(f"kernels, ns per step, mean ± sample sd of {processes} processes per checkout (alternating):")
    for code, measured in runs.items():
        cells = [f"{name} {np.mean([m[name] for m in measured]):.0f} ± {sample_sd([m[name] for m in measured]):.0f}"
                 for name in names]
        print(f"  {code}: " + "; ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--processes", type=int, default=1, help="measure the kernels in this many fresh processes")
    ap.add_argument("--code", action="append", default=[], help="with --processes: another checkout beside this one")
    ap.add_argument("--kernels-json", action="store_true", help=argparse.SUPPRESS)  # a child of --processes
    args = ap.parse_args()
    if args.kernels_json:
        print(json.dumps(kernel_speeds()))
        return
    if args.processes > 1:
        kernels_in_processes([ROOT, *map(Path, args.code)], args.processes)
        return
    speeds = kernel_speeds()
    print(f"scalar kernel (rollout, recording every state): {1e3 / speeds['scalar']:.2f} M steps/s  "
          f"({speeds['scalar']:.0f} ns/step)")
    for B in BATCHES:
        ns = speeds[f"batched B={B}"]
        print(f"batched kernel, B={B:5d}: {1e3 / ns:.2f} M steps/s  ({ns:.0f} ns/step)")

    # snapshots
    w = Walker()
    for leg in (12, 3, 2, 14, 5):
        w.step(leg)
    k = 200_000
    t_copy = min(timeit.repeat(w.snapshot, number=k, repeat=5)) / k
    snap = w.snapshot()
    t_restore = min(timeit.repeat(lambda: w.restore(snap), number=k, repeat=5)) / k
    print(f"snapshot (copy of the {snap.size}-float state): {t_copy * 1e6:.2f} us; restore: {t_restore * 1e6:.2f} us")
    t_step = min(timeit.repeat(lambda: w.step(3), number=k, repeat=5)) / k
    print(f"Walker.step from Python (one call, dispatch included): {t_step * 1e6:.2f} us")
    print(f"the study's port: {STUDY_US_PER_STEP:.0f} us/step -> scalar kernel is "
          f"{STUDY_US_PER_STEP * 1e3 / speeds['scalar']:.0f}x faster")

    # command-line start-up, in fresh processes (numba cache warm after the first)
    legs20 = "2,3,12,7,9,8,11,1,8,2,7,14,8,1,9,2,11,14,13,9"
    scratch = tempfile.mkdtemp()
    for label, argv in (("walker --help", ["--help"]),
                        ("walker simulate --legs <20 legs>", ["simulate", "--legs", legs20, "--format", "json"]),
                        ("walker mcts --depth 4 --steps 20 --no-animation",
                         ["mcts", "--depth", "4", "--steps", "20", "--no-animation", "--overwrite", "--out", scratch]),
                        ("walker mcts --depth 4 --steps 20 (with the GIF)",
                         ["mcts", "--depth", "4", "--steps", "20", "--overwrite", "--out", scratch])):
        cmd = [sys.executable, "-c", "import sys; from gait_search.cli import main; sys.exit(main(sys.argv[1:]))", *argv]
        subprocess.run(cmd, capture_output=True, check=True)
        t = best_of(lambda: subprocess.run(cmd, capture_output=True, check=True), 5)
        print(f"{label}: {t:.2f} s (fresh process, best of 5)")


if __name__ == "__main__":
    main()
