"""Benchmark of the research workflows; prints the numbers the README quotes.

1. The default depth sweep, end to end (``walker sweep --depths 1-10 --steps 15 --seeds 10``:
   100 MCTS runs at the study's 100 simulations per step), with the machine's load, the table and
   the figure's path. Target: <= 180 s on a 2-core machine, goal <= 60 s.
2. The analysis of the best 100-step beam gait (``beam_search(Problem.make(100), 3000, seed=0)``):
   its period and steady speed against its own distance per step over its last 50 steps
   (target: within 2 %).
3. The front-to-back index of the best gaits found (beam 100 and 200 steps, width 3000; MCTS 100
   steps, default settings), with narrower beams for context.

Run: ``python benchmarks/bench_sweep.py`` (``--quick`` skips the 200-step beam).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def load() -> str:
    try:
        one, five, _ = os.getloadavg()
        return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"
    except OSError:  # pragma: no cover
        return "load average unavailable"


def bench_sweep() -> None:
    print("== 1. default sweep: walker sweep --depths 1-10 --steps 15 --seeds 10 ==")
    print("before:", load())
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sweep"
        cmd = [sys.executable, "-c", "import sys; from gait_search.cli import main; sys.exit(main())",
               "sweep", "--depths", "1-10", "--steps", "15", "--seeds", "10", "--out", str(out)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        print(proc.stdout.rstrip())
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            raise SystemExit(proc.returncode)
        print(f"end to end (process start to exit): {wall:.2f} s   [target <= 180 s, goal <= 60 s]")
        t0 = time.perf_counter()
        again = subprocess.run(cmd, capture_output=True, text=True)
        print(f"started again on the same --out (all 100 cells resumed): {time.perf_counter() - t0:.2f} s "
              f"-> {again.stdout.strip().splitlines()[-1]}")
        keep = Path("outputs") / "bench_sweep.png"
        keep.parent.mkdir(exist_ok=True)
        keep.write_bytes((out / "sweep.png").read_bytes())
        print("figure:", keep)
    print("after:", load())


def describe(label: str, plan) -> dict:
    from gait_search.analysis import analyze_plan

    a = analyze_plan(plan)
    f = a["front_to_back"]
    idx = "none (no periodic tail)" if f["index"] is None else f"{f['index']:+.3f} ({f['direction']})"
    order = " ".join(f"{n}(x={x:g})" for n, x in
                     ((n, plan.problem.geometry.bases[plan.problem.geometry.names.index(n), 0]) for n in f["release_order"]))
    print(f"{label:28s} distance {plan.distance_x:9.5f}  period {a['period']}  front-to-back {idx}"
          + (f"\n{'':28s} cycle legs {a['cycle_legs']}; releases {order}" if a["period"] else ""))
    return a


def bench_analysis(quick: bool) -> None:
    from gait_search.analysis import tail_speed
    from gait_search.beam import beam_search
    from gait_search.domain import Problem
    from gait_search.mcts import MCTSConfig, mcts_plan

    print("\n== 2. analysis of the best 100-step beam gait: beam_search(Problem.make(100), 3000, seed=0) ==")
    t0 = time.perf_counter()
    best = beam_search(Problem.make(100), 3000, seed=0)
    print(f"beam search {time.perf_counter() - t0:.2f} s, distance {best.distance_x:.6f}")
    a = describe("beam 100 steps, width 3000", best)
    last50 = tail_speed(best.trajectory, 50)
    rel = (a["steady_speed"] - last50) / last50
    print(f"period {a['period']} (gait cycle {a['cycle']}), transient {a['transient_steps']} commands, "
          f"periodic fraction {a['periodic_fraction']:.2f}")
    print(f"steady speed {a['steady_speed']:.6f} per step (window x[{a['steady_window'][0]}]..x[{a['steady_window'][1]}])"
          f" vs last-50-step speed {last50:.6f}: {rel:+.4%}   [target within 2 %]")
    duty = {c["name"]: round(c["steady_duty_factor"], 2) for c in a["cirri"] if c["commands_per_cycle"]}
    print(f"cirri in the cycle and their steady duty factors: {duty}")

    print("\n== 3. front-to-back index of the best gaits (+1 = released strictly front to back) ==")
    if not quick:
        describe("beam 200 steps, width 3000", beam_search(Problem.make(200), 3000, seed=0))
    for seed in (0, 1, 2):
        describe(f"mcts 100 steps, seed {seed}", mcts_plan(Problem.make(100), MCTSConfig(), seed))
    print("narrower beams, for context:")
    for width in (100, 1000):
        describe(f"beam 100 steps, width {width}", beam_search(Problem.make(100), width, seed=0))


def main() -> None:
    quick = "--quick" in sys.argv[1:]
    bench_sweep()
    bench_analysis(quick)


if __name__ == "__main__":
    main()
