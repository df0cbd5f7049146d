"""Sweeps and comparisons on a real Dask cluster (``--scheduler``): the same results as the local pool.

One ``distributed.LocalCluster`` of two worker processes on 127.0.0.1 serves the whole module; the tests
that use it are ``slow`` (starting the workers and loading the kernels in them takes a while).
"""

from __future__ import annotations

import csv
from pathlib import Path

import distributed  # the `cluster` extra; part of the `test` extra
import pytest
from conftest import assert_one_line_error

SWEEP = ("sweep", "--depths", "1,2", "--steps", "8", "--seeds", "3", "--simulations", "30", "--no-repeat")


@pytest.fixture(scope="module")
def scheduler():
    from gait_search import cells

    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address
        cells.connect(cluster.scheduler_address).close()


def _rows(path: Path) -> list[dict]:
    """The CSV's rows without the measured-time column (everything else is reproducible)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        assert float(r.pop("search_seconds")) >= 0.0
    return rows


def _on_cluster_and_locally(cli, argv, scheduler, tmp_path, csv_name: str, expect: str):
    """Run ``walker ARGV`` on the cluster and in this process; both tables (cluster's first)."""
    rc, out, err = cli(*argv, "--scheduler", scheduler, "--out", tmp_path / "dask")
    assert rc == 0, err
    assert expect in out
    rc, _, err = cli(*argv, "--workers", "1", "--out", tmp_path / "local")
    assert rc == 0, err
    return _rows(tmp_path / "dask" / csv_name), _rows(tmp_path / "local" / csv_name)


@pytest.mark.slow  # a cluster of two worker processes
def test_sweep_on_the_cluster_equals_the_local_sweep(cli, scheduler, tmp_path):
    dask_rows, local_rows = _on_cluster_and_locally(cli, SWEEP, scheduler, tmp_path, "sweep.csv", "6 computed")
    assert len(dask_rows) == 6
    assert dask_rows == local_rows
    header = (tmp_path / "dask" / "sweep.csv").read_text().splitlines()[0]
    assert header == (tmp_path / "local" / "sweep.csv").read_text().splitlines()[0]
    # resumed on the cluster: nothing is computed again, the file is unchanged
    before = (tmp_path / "dask" / "sweep.csv").read_bytes()
    rc, out, err = cli(*SWEEP, "--scheduler", scheduler, "--out", tmp_path / "dask")
    assert rc == 0, err
    assert "0 computed, 6 already in sweep.csv" in out
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == before


@pytest.mark.slow  # a cluster of two worker processes
def test_interrupted_cluster_sweep_keeps_finished_cells_and_resumes(scheduler, tmp_path):
    from gait_search.sweep import run_sweep

    def ctrl_c_after_two(done, total):  # called after every finished cell, as the CLI's progress bar is
        if done == 2:
            raise KeyboardInterrupt

    args = dict(planner="mcts", variable="depth", values=[1, 2, 3], seeds=[0, 1, 2], steps=8,
                settings={"simulations": 30})
    first = run_sweep(**args, out_dir=tmp_path / "dask", scheduler=scheduler, progress=ctrl_c_after_two)
    assert first.interrupted
    assert first.computed == 2
    assert len(_rows(first.path)) == 2  # the finished cells were written, whole
    resumed = run_sweep(**args, out_dir=tmp_path / "dask", scheduler=scheduler)
    assert not resumed.interrupted and (resumed.computed, resumed.skipped) == (7, 2)
    local = run_sweep(**args, out_dir=tmp_path / "local", workers=1)
    assert _rows(resumed.path) == _rows(local.path)


@pytest.mark.slow  # a cluster of two worker processes
def test_compare_on_the_cluster_equals_the_local_compare(cli, scheduler, tmp_path):
    argv = ("compare", "--steps", "8", "--seeds", "2", "--planners", "random,greedy,beam,mcts", "--width", "20",
            "--simulations", "30")
    dask_rows, local_rows = _on_cluster_and_locally(cli, argv, scheduler, tmp_path, "compare.csv", "8 runs")
    assert [(r["planner"], r["seed"]) for r in dask_rows] == [(p, s) for p in ("random", "greedy", "beam", "mcts")
                                                              for s in ("0", "1")]
    assert dask_rows == local_rows


@pytest.mark.parametrize("address, why", [
    ("nonsense", "not a Dask scheduler address"),
    ("foo://127.0.0.1:8786", "not a Dask scheduler address"),
    ("tcp://127.0.0.1:notaport", "not a Dask scheduler address"),
    ("tcp://127.0.0.1:1", "no Dask scheduler answered within 1 s"),
])
@pytest.mark.parametrize("command", ["sweep", "compare"])
def test_bad_scheduler_fails_in_one_line_before_any_output(cli, tmp_path, monkeypatch, address, why, command):
    from gait_search import cells

    monkeypatch.setattr(cells, "CONNECT_TIMEOUT_S", 1)
    out_dir = tmp_path / "out"
    line = assert_one_line_error(*cli(command, "--steps", "5", "--seeds", "1", "--scheduler", address,
                                      "--out", out_dir))
    assert f"--scheduler {address}: {why}" in line
    assert not out_dir.exists()


def test_workers_and_scheduler_together_are_refused(cli, tmp_path):
    line = assert_one_line_error(*cli("sweep", "--steps", "5", "--seeds", "1", "--workers", "2",
                                      "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path / "out"))
    assert "--workers is for the local pool" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.slow  # a cluster of two worker processes
def test_a_planner_error_on_a_worker_is_raised_here(scheduler):
    from gait_search.cells import run_cells
    from gait_search.domain import Problem

    done = []
    with pytest.raises(Exception, match="unknown planner"):
        run_cells([((0,), "mcts", {"simulations": 10}, Problem.make(4), 0),
                   ((1,), "no-such-planner", {}, Problem.make(4), 0)], None,
                  lambda key, res: done.append(key), scheduler=scheduler)


# -- cluster faults (issue 17): real SIGKILLs of a worker and of the scheduler, other code on a worker ----

def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*argv, pythonpath=None):
    """A ``dask scheduler`` / ``dask worker`` process of its own (ours to kill)."""
    import os
    import subprocess
    import sys

    from faultkit import env

    e = env()
    if pythonpath is not None:
        e["PYTHONPATH"] = str(pythonpath)
    return subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_" + argv[0], *argv[1:]], env=e,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            cwd=pythonpath or os.getcwd())  # `python -m` puts its folder first on sys.path


def _stop(*procs) -> None:
    import signal

    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()


import os  # noqa: E402


@pytest.mark.slow  # a cluster of two worker processes
def test_a_worker_killed_mid_sweep_is_replaced_and_every_cell_counted_once(scheduler, tmp_path):
    import signal

    from faultkit import record
    from gait_search.sweep import run_sweep

    client = distributed.Client(scheduler, set_as_default=False)
    killed = []

    def kill_a_worker(done, total):  # after the second finished cell, SIGKILL one worker process
        if done == 2 and not killed:
            pid = next(iter(client.run(os.getpid).values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    args = dict(planner="mcts", variable="depth", values=[1, 2, 3], seeds=[0, 1, 2, 3], steps=8,
                settings={"simulations": 40})
    try:
        hit = run_sweep(**args, out_dir=tmp_path / "dask", scheduler=scheduler, progress=kill_a_worker)
    finally:
        client.close()
    assert killed and not hit.interrupted and hit.computed == 12
    rows = _rows(hit.path)
    assert len({(r["depth"], r["seed"]) for r in rows}) == len(rows) == 12  # each cell exactly once
    local = run_sweep(**args, out_dir=tmp_path / "local", workers=1)
    assert rows == _rows(local.path)
    record("Dask worker SIGKILLed", 1, "sweep completes, every cell once, == local sweep")


@pytest.mark.slow  # a scheduler and a worker of their own
def test_a_killed_scheduler_stops_the_sweep_in_one_line_and_it_resumes(tmp_path):
    import signal
    import time

    from faultkit import record, run, start
    from gait_search.cells import SCHEDULER_LOST_S

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    sched = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    worker = _dask("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
    argv = ["sweep", "--depths", "1,2,3", "--steps", "10", "--seeds", "6", "--simulations", "150"]
    try:
        time.sleep(3.0)
        p = start([*argv, "--scheduler", address, "--out", tmp_path / "s"], tmp_path)
        csv_path = tmp_path / "s" / "sweep.csv"
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and p.poll() is None:
            if csv_path.exists() and csv_path.read_text().count("\n") >= 3:  # header and two cells
                break
            time.sleep(0.1)
        assert p.poll() is None, p.communicate()
        os.killpg(sched.pid, signal.SIGKILL)
        t0 = time.monotonic()
        _, err = p.communicate(timeout=SCHEDULER_LOST_S + 60)
        stop_s = time.monotonic() - t0
    finally:
        _stop(sched, worker)
    lines = [ln for ln in err.splitlines() if not ln.startswith("walker: compiling")]
    assert p.returncode == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert "stopped answering" in lines[0] and "cells are kept" in lines[0] and "resume" in lines[0]
    kept = int(lines[0].split(" cells are kept")[0].rsplit(" of ", 1)[0].rsplit(" ", 1)[1])
    assert kept >= 2 and stop_s < SCHEDULER_LOST_S + 30
    rc, out, err = run([*argv, "--workers", "1", "--out", tmp_path / "s"], tmp_path)  # resumed locally
    assert rc == 0 and f"{18 - kept} computed, {kept} already" in out, err
    assert run([*argv, "--workers", "1", "--out", tmp_path / "ref"], tmp_path)[0] == 0
    assert _rows(csv_path) == _rows(tmp_path / "ref" / "sweep.csv")
    record("Dask scheduler SIGKILLed", 1, f"one line with the cells kept ({kept}), exit 1; resumed == local",
           slowest_stop_s=stop_s)


def test_unreachable_scheduler_answers_within_the_stated_time(cli, tmp_path, monkeypatch):
    import time

    from faultkit import record
    from gait_search import cells

    monkeypatch.setattr(cells, "CONNECT_TIMEOUT_S", 2)
    t0 = time.monotonic()
    line = assert_one_line_error(*cli("sweep", "--steps", "5", "--seeds", "1", "--scheduler",
                                      f"tcp://127.0.0.1:{_free_port()}", "--out", tmp_path / "o"))
    elapsed = time.monotonic() - t0
    assert "no Dask scheduler answered within 2 s" in line and elapsed < 20  # a hang would not end
    record("unreachable --scheduler", 1, "one line, exit 2, no output", slowest_stop_s=elapsed)


def _other_code(tmp_path, what: str):
    """A copy of the packages whose walker version, or one kernel source, differs from this one's."""
    import shutil

    from faultkit import ROOT

    root = tmp_path / f"other_{what}"
    for pkg in ("walker", "gait_search"):
        shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    if what == "version":
        init = root / "walker" / "__init__.py"
        import walker

        init.write_text(init.read_text().replace(f'"{walker.__version__}"', '"0.0.0+other"'))
    else:
        physics = root / "walker" / "physics.py"
        physics.write_text(physics.read_text() + "\n# another kernel source\n")
    return root


@pytest.mark.slow  # a worker process of its own
@pytest.mark.parametrize("what", ["version", "kernel"])
def test_a_worker_running_other_code_is_refused_in_one_line(cli, tmp_path, what):
    from faultkit import record

    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as cluster:
        worker = _dask("worker", cluster.scheduler_address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                       pythonpath=_other_code(tmp_path, what))
        try:
            with distributed.Client(cluster) as c:
                c.wait_for_workers(1, timeout=120)
            line = assert_one_line_error(*cli("sweep", "--depths", "1", "--steps", "4", "--seeds", "1",
                                              "--scheduler", cluster.scheduler_address, "--out", tmp_path / "o"))
        finally:
            _stop(worker)
    assert "would mix two codes in one file" in line
    assert ("0.0.0+other" in line) if what == "version" else ("kernel digest" in line)
    assert not (tmp_path / "o").exists()
    record("Dask worker with other code", 1, "refused in one line before any output")
