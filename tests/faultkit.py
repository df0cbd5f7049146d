"""Helpers of the fault tests (issue 17): run ``walker`` as a real process, kill it, read what it left,
and record the figures of the README's "What survives what" table.

Every fault test calls :func:`record` with what it injected and what it found; with
``WALKER_FAULT_LOG=FILE`` set, the rows are appended to FILE (JSON lines), and
``python tests/faultkit.py FILE`` prints the table (one row per fault kind, summed).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the console script's own entry (its one-line Ctrl-C while loading, its exit without teardown)
WALKER = [sys.executable, "-c", "import sys; from gait_search.entry_point import main; sys.exit(main(sys.argv[1:]))"]


def env() -> dict:
    e = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    e.pop("WALKER_FAULT_LOG", None)
    return e


def start(argv, cwd, file_limit: int | None = None) -> subprocess.Popen:
    """``walker ARGV`` as a process of its own session (so its workers can be found by group);
    ``file_limit`` caps every file it writes (RLIMIT_FSIZE: writing beyond fails with EFBIG)."""
    def limit():
        if file_limit is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the kernel kills it instead of failing the write
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_limit, file_limit))

    return subprocess.Popen([*WALKER, *map(str, argv)], cwd=cwd, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=limit)


def run(argv, cwd, timeout: float = 300, file_limit: int | None = None) -> tuple[int, str, str]:
    p = start(argv, cwd, file_limit)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def group_members(pgid: int) -> list[int]:
    """The live processes of process group ``pgid`` (zombies excluded)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(d.name))
    return pids


def kill_at(argv, cwd, after_s: float, settle_s: float = 10.0) -> dict:
    """Start ``walker ARGV``, SIGKILL it (the main process only, as ``kill -9 PID``) after ``after_s``
    seconds, then wait for its workers to go. Returns ``stderr``, ``finished`` (it ended before the
    kill), ``left`` (processes of its group still alive after ``settle_s``; they are then killed)
    and ``stop_s`` (from the kill until no process of the group was left)."""
    p = start(argv, cwd)
    try:
        p.wait(timeout=after_s)
        finished = True
    except subprocess.TimeoutExpired:
        finished = False
        p.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    _, err = p.communicate()
    left = group_members(p.pid)
    while left and time.monotonic() - t0 < settle_s:
        time.sleep(0.05)
        left = group_members(p.pid)
    stop_s = time.monotonic() - t0
    for pid in left:  # ours: started by this test
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return {"stderr": err, "finished": finished, "left": left, "stop_s": stop_s, "rc": p.returncode}


def record(kind: str, injected: int, checked: str, lost: int = 0, taken_whole: int = 0, tracebacks: int = 0,
           slowest_stop_s: float | None = None) -> None:
    """One row of the fault table (appended to ``$WALKER_FAULT_LOG`` when set)."""
    row = {"kind": kind, "injected": injected, "checked": checked, "lost": lost, "taken_whole": taken_whole,
           "tracebacks": tracebacks, "slowest_stop_s": slowest_stop_s}
    print(f"fault figures: {json.dumps(row)}")
    log = os.environ.get("WALKER_FAULT_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row) + "\n")


def table(path: str) -> str:
    """The markdown table of a fault log: one row per kind, counts summed, the slowest stop kept."""
    rows: dict[str, dict] = {}
    for line in Path(path).read_text().splitlines():
        r = json.loads(line)
        t = rows.setdefault(r["kind"], dict(r, injected=0, lost=0, taken_whole=0, tracebacks=0, slowest_stop_s=None,
                                            checks=[]))
        if r["checked"] not in t["checks"]:
            t["checks"].append(r["checked"])
            t["checked"] = "; ".join(t["checks"])
        for k in ("injected", "lost", "taken_whole", "tracebacks"):
            t[k] += r[k]
        if r["slowest_stop_s"] is not None:
            t["slowest_stop_s"] = max(t["slowest_stop_s"] or 0.0, r["slowest_stop_s"])
    out = ["| fault | injected | checked | results lost | half-written taken as whole | tracebacks | slowest clean stop |",
           "|---|---:|---|---:|---:|---:|---:|"]
    for t in rows.values():
        stop = "–" if t["slowest_stop_s"] is None else f"{t['slowest_stop_s']:.2f} s"
        out.append(f"| {t['kind']} | {t['injected']} | {t['checked']} | {t['lost']} | {t['taken_whole']} | "
                   f"{t['tracebacks']} | {stop} |")
    return "\n".join(out)


if __name__ == "__main__":
    print(table(sys.argv[1]))
