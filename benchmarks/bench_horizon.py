"""Long walks: search per step against the horizon, time budgets, whole-command time and peak memory.

    python benchmarks/bench_horizon.py [--sizes 200,1000,10000,100000] [--only mcts,budget,greedy,beam]
                                       [--budget 0.001] [--beam-width 100] [--keep DIR]

Every figure comes from a real ``walker`` command run as a child process (``python -c "from
gait_search.cli import main ..."``, this checkout's code), kernels already in the cache (one warm-up
run first, not counted): its ``search_seconds`` from ``result.json``, the whole command's wall time
and its peak resident memory (the child's own VmHWM, which it writes as it exits, plus that of the
processes that draw its still pictures: :func:`peak_bytes`).

* ``mcts``: ``walker mcts --steps T --no-animation`` at each size: search per step and its ratio to
  the smallest size's (the goal: within 1.5x at every size), the distance per step (the best
  one-leg cycle's steady speed is 0.2183; it turns the cell, see docs/pages/results.md).
* ``budget``: ``walker mcts --steps T --time-budget S --no-animation`` at the largest size: total
  search against ``1.1 x T x S`` (the bound the driver keeps, plus the first plan).
* ``greedy``: ``walker greedy --steps T`` with its default pictures (the animation of the last 200
  steps) at the largest size: whole command (goal <= 60 s) and peak memory (goal <= 1 GB).
* ``beam``: ``walker beam --steps T --width W --no-animation`` at each size from 1,000: search per
  step (linear when it stays flat).
* ``first`` (only when asked: ``--only first [--code OTHER_CHECKOUT]``): the first ``walker mcts`` and
  ``walker greedy`` on an empty kernel cache, and the warm ``walker mcts`` (:func:`first_runs`).
* ``warm`` (only when asked: ``--only warm [--code OTHER_CHECKOUT]``): the warm whole ``walker mcts
  --no-animation`` of each checkout, runs alternating (:func:`warm_runs`): a minute. numba imports
  SciPy, where it is installed, when it loads its first kernel (0.2-0.5 s with the exit); the README's
  install has none, the test extras do: ``--without-scipy`` runs the children as that install would
  (a folder first on their path whose ``scipy`` cannot be imported).
* ``heading``: why greedy walks less far on long walks: the best 100-step gait's cycle repeated for
  10,000 steps (``walker simulate``'s kernel) turns the cell; greedy's distance per step and final
  heading at 2,000 and 10,000 steps (``walker greedy --no-animation``, and in closed loop with
  ``--p-switch 0.8``).

The full run (100,000 steps) takes about half an hour on a 2-core machine; ``--sizes 200,1000,2000``
is a quick look.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEST_CYCLE_SPEED = 0.2183  # the best one-leg cycle's steady speed (docs/pages/results.md, gait analysis)


# walker as a child that reports its peak memory, and that of its picture processes (the long-walk memory
# test runs it too)
CHILD = (Path(__file__).resolve().parent / "measured_walker.py").read_text()


def peak_bytes(peak_file: Path) -> int:
    """The peak memory a :data:`CHILD` run wrote to ``peak_file``: its own plus that of each of its
    picture processes (a sum of peaks, so an upper bound of the peak of them all at once; it counts
    twice the pages a fork shares with its parent)."""
    pictures = sorted(peak_file.parent.glob(f"{peak_file.name}.*"))
    total = sum(int(p.read_text()) for p in [peak_file, *pictures]) * 1024
    for p in pictures:
        p.unlink()
    return total


HIDDEN: list[str] = []  # folders put after the checkout on the children's path (--without-scipy)


def hide_scipy(base: Path) -> None:
    """The children import no SciPy, as in the README's install: a ``scipy`` that raises ImportError."""
    shadow = base / "without_scipy"
    (shadow / "scipy").mkdir(parents=True, exist_ok=True)
    (shadow / "scipy" / "__init__.py").write_text('raise ImportError("hidden by bench_horizon --without-scipy")\n')
    HIDDEN.append(str(shadow))


def walker(args: list[str], out: Path, code: Path = ROOT, cache: Path | None = None) -> dict:
    """Run ``walker ARGS --out OUT`` as a child (the checkout ``code``; numba's cache root ``cache``, by
    default the user's); its result.json, wall time and peak memory."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(code), *HIDDEN, os.environ.get("PYTHONPATH", "")]))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out.parent.mkdir(parents=True, exist_ok=True)
    peak_file = out.parent / f".{out.name}.peak_kb"
    started = time.perf_counter()
    # cwd: not a checkout, whose code ``python -c`` would import before PYTHONPATH's (sys.path[0] is "")
    child = subprocess.run([sys.executable, "-c", CHILD, str(peak_file), *args, "--out", str(out), "--overwrite"],
                           env=env, capture_output=True, text=True, cwd=out.parent)
    wall = time.perf_counter() - started
    if child.returncode != 0:
        raise SystemExit(f"walker {' '.join(args)} failed ({child.returncode}): {child.stderr.strip()[-500:]}")
    result = json.loads((out / "result.json").read_text())
    peak = peak_bytes(peak_file)
    return {"result": result, "wall": wall, "peak": peak, "stdout": child.stdout.strip(), "stderr": child.stderr.strip()}


def line(cells, widths) -> str:
    return "| " + " | ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths))) + " |"


def table(header, rows) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    sep = "|" + "|".join(("-" * (w + 1) + ":") if i else ("-" * (w + 2)) for i, w in enumerate(widths)) + "|"
    return "\n".join([line(header, widths), sep, *(line(r, widths) for r in rows)])


def main() -> None:
    global WARM_RUNS
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="200,1000,10000,100000", help="horizons (steps), comma-separated")
    ap.add_argument("--only", default="mcts,budget,greedy,beam,heading", help="which tables")
    ap.add_argument("--budget", type=float, default=0.001, help="--time-budget seconds per step")
    ap.add_argument("--beam-width", type=int, default=100)
    ap.add_argument("--keep", help="keep the result folders here (default: a temporary folder)")
    ap.add_argument("--code", action="append", default=[], help="tables 'first' and 'warm': another checkout to time "
                    "beside this one (repeatable)")
    ap.add_argument("--runs", type=int, default=WARM_RUNS, help="tables 'first' and 'warm': warm runs per checkout")
    ap.add_argument("--without-scipy", action="store_true", help="the children cannot import SciPy (the README's "
                    "install): numba then skips it")
    args = ap.parse_args()
    WARM_RUNS = args.runs
    sizes = [int(s) for s in args.sizes.split(",")]
    only = set(args.only.split(","))
    base = Path(args.keep or tempfile.mkdtemp(prefix="bench_horizon_"))
    base.mkdir(parents=True, exist_ok=True)
    if args.without_scipy:
        hide_scipy(base)
    if "first" in only:  # before the warm-up below: each checkout compiles into a cache of its own
        first_runs(base, [ROOT, *map(Path, args.code)])
    if "warm" in only:
        checkouts = [ROOT, *map(Path, args.code)]
        print("warm walker mcts --no-animation, the user's kernel cache" +
              (", SciPy hidden (the README's install)" if args.without_scipy else "") + "\n")
        print(table(["checkout", f"whole command (n={WARM_RUNS}, alternating)"],
                    [[str(c), w] for c, w in zip(checkouts, warm_runs(base, checkouts, [None] * len(checkouts)))])
              + "\n")
    walker(["mcts", "--steps", "5", "--no-animation"], base / "warm")  # kernels into the cache, not counted
    walker(["beam", "--steps", "5", "--no-animation"], base / "warm")
    largest = max(sizes)
    if "mcts" in only:
        rows, first = [], None
        for steps in sizes:
            run = walker(["mcts", "--steps", str(steps), "--no-animation"], base / f"mcts{steps}")
            per_step = run["result"]["search_seconds"] / steps
            first = first or per_step
            speed = run["result"]["distance_x"] / steps
            rows.append([f"{steps:,}", f"{run['result']['search_seconds']:.1f} s", f"{per_step * 1e3:.2f} ms",
                         f"{per_step / first:.2f}x", f"{speed:.4f} ({speed / BEST_CYCLE_SPEED:.1%})",
                         f"{run['wall']:.1f} s", f"{run['peak'] / 2**30:.2f} GB"])
            print(f"mcts {steps}: {rows[-1]}", file=sys.stderr, flush=True)
        print("walker mcts --no-animation (default: 100 simulations per step)\n")
        print(table(["steps", "search", "per step", "vs first", "distance per step (of 0.2183)", "whole command",
                     "peak memory"], rows) + "\n")
    if "budget" in only:
        run = walker(["mcts", "--steps", str(largest), "--time-budget", str(args.budget), "--no-animation"],
                     base / "budget")
        bound = 1.1 * largest * args.budget
        search = run["result"]["search_seconds"]
        print(f"walker mcts --steps {largest} --time-budget {args.budget} --no-animation\n")
        print(table(["steps", "budget per step", "search", "bound 1.1 x T x S", "search / (T x S)", "whole command"],
                    [[f"{largest:,}", f"{args.budget * 1e3:g} ms", f"{search:.1f} s", f"{bound:.1f} s",
                      f"{search / (largest * args.budget):.3f}", f"{run['wall']:.1f} s"]]) + "\n")
    if "greedy" in only:
        run = walker(["greedy", "--steps", str(largest)], base / "greedy")
        speed = run["result"]["distance_x"] / largest
        print(f"walker greedy --steps {largest} (default pictures: the animation shows the last 200 steps)\n")
        print(table(["steps", "search", "whole command", "peak memory", "distance per step"],
                    [[f"{largest:,}", f"{run['result']['search_seconds']:.2f} s", f"{run['wall']:.1f} s",
                      f"{run['peak'] / 2**30:.2f} GB", f"{speed:.4f}"]]) + "\n")
    if "beam" in only:
        rows, first = [], None
        for steps in [s for s in sizes if s >= 1000] or sizes:
            run = walker(["beam", "--steps", str(steps), "--width", str(args.beam_width), "--no-animation"],
                         base / f"beam{steps}")
            per_step = run["result"]["search_seconds"] / steps
            first = first or per_step
            speed = run["result"]["distance_x"] / steps
            rows.append([f"{steps:,}", f"{run['result']['search_seconds']:.1f} s", f"{per_step * 1e3:.3f} ms",
                         f"{per_step / first:.2f}x", f"{speed:.4f} ({speed / BEST_CYCLE_SPEED:.1%})",
                         f"{run['peak'] / 2**30:.2f} GB"])
            print(f"beam {steps}: {rows[-1]}", file=sys.stderr, flush=True)
        print(f"walker beam --width {args.beam_width} --no-animation\n")
        print(table(["steps", "search", "per step", "vs first", "distance per step (of 0.2183)", "peak memory"], rows)
              + "\n")
    if "heading" in only:
        heading(base)


WARM_RUNS = 5  # warm whole-command runs per checkout in tables 'first' and 'warm', alternating between checkouts


def first_runs(base: Path, checkouts: list[Path]) -> None:
    """Table ``first`` (``--only first``; minutes: every kernel compiles): per checkout, in one empty
    kernel cache, the whole first ``walker mcts --no-animation``, then the first ``walker greedy
    --no-animation`` after it (what mcts compiled is shared); then :func:`warm_runs` on those caches."""
    rows, caches = [], []
    for code in checkouts:
        cache = Path(tempfile.mkdtemp(prefix="cold_", dir=base))
        mcts = walker(["mcts", "--no-animation"], base / "first_mcts", code, cache)["wall"]
        greedy = walker(["greedy", "--no-animation"], base / "first_greedy", code, cache)["wall"]
        rows.append([str(code), f"{mcts:.1f} s", f"{greedy:.1f} s"])
        caches.append(cache)
        print(f"first {code}: {rows[-1]}", file=sys.stderr, flush=True)
    warm = warm_runs(base, checkouts, caches)
    print("first runs, one empty kernel cache per checkout (one after the other)\n")
    print(table(["checkout", "first walker mcts", "then first walker greedy",
                 f"then warm walker mcts (n={WARM_RUNS}, alternating)"],
                [row + [w] for row, w in zip(rows, warm)]) + "\n")


def warm_runs(base: Path, checkouts: list[Path], caches: list[Path | None]) -> list[str]:
    """The whole warm ``walker mcts --no-animation`` of each checkout (in its kernel cache, ``None``:
    the user's): :data:`WARM_RUNS` runs each, alternating between the checkouts so that a busier
    moment of the machine falls on all of them; mean and sample standard deviation."""
    for code, cache in zip(checkouts, caches):  # a warm-up each, not counted (it may compile)
        walker(["mcts", "--no-animation"], base / "warm_mcts", code, cache)
    walls = [[] for _ in checkouts]
    for _ in range(WARM_RUNS):
        for wall, code, cache in zip(walls, checkouts, caches):
            wall.append(walker(["mcts", "--no-animation"], base / "warm_mcts", code, cache)["wall"])
    from gait_search.stats import sample_sd

    return [f"{sum(w) / len(w):.2f} ± {sample_sd(w):.2f} s" for w in walls]


def heading(base: Path) -> None:
    """The turning of the best cycle, and greedy's drift (see the module docstring)."""
    import numpy as np

    from gait_search.reference import BEST_GAITS
    from walker.commands import commands_from_legs, simulate_commands
    from walker.geometry import default_geometry
    from walker.layout import CX, THETA
    from walker.params import WalkerParams

    gait = BEST_GAITS[100]
    prefix, cycle = list(gait[:10]), list(gait[10:20])  # its 10-command transient, then its period
    steps = 10_000
    legs = prefix + cycle * ((steps - len(prefix)) // len(cycle))
    states = simulate_commands(np.array(commands_from_legs(legs, 14)), default_geometry(), WalkerParams())
    x, theta = states[:, CX], states[:, THETA]
    rows = [["best 100-step gait's cycle, repeated", f"{len(legs):,}", f"{(x[1000] - x[0]) / 1000:.4f}",
             f"{(x[-1] - x[0]) / len(legs):.4f}", f"{theta[1000]:.3f} rad", f"{theta[-1]:.3f} rad"]]
    for extra in ([], ["--p-switch", "0.8"]):  # and in closed loop, re-planning a window after failed toggles
        for steps in (2000, 10_000):
            run = walker(["greedy", "--steps", str(steps), "--no-animation", *extra], base / f"greedy{steps}")
            r = run["result"]
            rows.append([" ".join(["walker greedy", *extra]), f"{steps:,}", f"{(r['x'][1000] - r['x'][0]) / 1000:.4f}",
                         f"{r['distance_x'] / steps:.4f}", f"{r['theta'][1000]:.3f} rad", f"{r['theta'][-1]:.3f} rad"])
    print("the heading on long walks\n")
    print(table(["walk", "steps", "x per step, first 1,000", "x per step, all", "heading at 1,000", "heading at the end"],
                rows))


if __name__ == "__main__":
    main()
