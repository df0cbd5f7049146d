"""Simulator speed: scalar and batched kernels, snapshot cost, whole-command times.

    python benchmarks/bench_sim.py

Prints one figure per line. Everything runs on one core (numba kernels are single-threaded).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np

from walker import physics
from walker.geometry import default_geometry
from walker.layout import HEADER
from walker.model import Walker
from walker.params import WalkerParams

STUDY_US_PER_STEP = 49.0  # the study's Python port of Larson's model, on this machine


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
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
    t = best_of(lambda: physics.rollout_inplace(s0.copy(), legs, us, prm, xyt, modes), 3)
    print(f"scalar kernel (rollout, recording every state): {T / t / 1e6:.2f} M steps/s  ({t / T * 1e9:.0f} ns/step)")

    # batched: B walkers, B commands per call
    for B in (256, 1024, 8192):
        states = np.tile(s0, (B, 1))
        blegs = rng.integers(-1, n, (50, B))
        bus = np.zeros(B)
        rewards = np.empty(B)
        physics.step_batch(states, blegs[0], bus, prm, rewards)

        def run():
            for row in blegs:
                physics.step_batch(states, row, bus, prm, rewards)

        t = best_of(run, 5)
        steps = blegs.size
        print(f"batched kernel, B={B:5d}: {steps / t / 1e6:.2f} M steps/s  ({t / steps * 1e9:.0f} ns/step)")

    # snapshots
    w = Walker()
    for leg in (12, 3, 2, 14, 5):
        w.step(leg)
    k = 200_000
    t_copy = min(timeit.repeat(w.snapshot, number=k, repeat=5)) / k
    snap = w.snapshot()
    t_restore = min(timeit.repeat(lambda: w.restore(snap), number=k, repeat=5)) / k
    print(f"snapshot (copy of the {s0.size}-float state): {t_copy * 1e6:.2f} us; restore: {t_restore * 1e6:.2f} us")
    t_step = min(timeit.repeat(lambda: w.step(3), number=k, repeat=5)) / k
    print(f"Walker.step from Python (one call, dispatch included): {t_step * 1e6:.2f} us")
    print(f"the study's port: {STUDY_US_PER_STEP:.0f} us/step -> scalar kernel is "
          f"{STUDY_US_PER_STEP * 1e-6 / (best_of(lambda: physics.rollout_inplace(s0.copy(), legs, us, prm, xyt, modes), 1) / T):.0f}x faster")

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
