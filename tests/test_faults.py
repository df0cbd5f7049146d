"""Faults (issue 17): full disks, hostile and torn files, bad seeds and numbers, unstable physics,
--overwrite, concurrent runs on one folder. Every fault is real: a file-size limit (RLIMIT_FSIZE) or
a tiny tmpfs, files torn or edited on disk, processes racing for a lock."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_one_line_error
from faultkit import ROOT, env, record, run

FAST = ["--steps", "6", "--simulations", "20"]


def one_line_fault(rc: int, err: str, status=(1, 2)) -> str:
    """Exit 1 or 2, exactly one line on stderr (beside the notice of a first compilation), no
    traceback; the line."""
    assert rc in status, (rc, err)
    lines = [ln for ln in err.splitlines() if not ln.startswith("walker: compiling the kernels")]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def complete(folder: Path) -> bool:
    """A result folder whose result.json replays and whose data files are all there and whole."""
    from gait_search.results import replay_result

    replay_result(folder)
    return all((folder / n).stat().st_size > 0 for n in ("sequence.txt", "coordinates.csv", "analysis.json"))


# -- newcomer trial ------------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["mcts", "--steps", "2"], ["beam", "--steps", "2"], ["train-dqn"],
                                  ["play-dqn", "x.pt"], ["noisy"], ["simulate", "--legs", "1"],
                                  ["mcts", "--seed", str(2**63), "--steps", "2"]])
def test_negative_or_huge_seed_is_one_line(cli, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    seed = [] if "--seed" in argv else ["--seed", "-1"]
    line = assert_one_line_error(*cli(*argv, *seed))
    assert "--seed must be an integer 0..2^63-1" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("coordinate", ["1e308", "-1e300", "2e12"])
def test_huge_coordinate_is_refused_in_one_line(cli, tmp_path, coordinate):
    layout = tmp_path / "far.txt"
    layout.write_text(f"{{ a [{coordinate}, 0] }}\n{{ b [0, 1] }}\n{{ c [1, 1] }}\n")
    line = assert_one_line_error(*cli("mcts", "--geometry", layout, *FAST, "--out", tmp_path / "o"))
    assert "far.txt:1" in line and coordinate in line
    assert not (tmp_path / "o").exists()


def test_friction_that_overflows_is_refused(cli, tmp_path):
    line = assert_one_line_error(*cli("simulate", "--legs", "1", "--eta", "1e307"))
    assert "not a finite number" in line


def test_unstable_63_cirrus_layout_is_refused_with_the_stable_range(cli, tmp_path):
    from walker.geometry import grid_geometry

    layout = tmp_path / "grid63.txt"
    layout.write_text(grid_geometry().to_text())
    line = assert_one_line_error(*cli("mcts", "--geometry", layout, *FAST, "--out", tmp_path / "o"))
    assert "eta > N·k/2 = 63" in line and "--allow-unstable" in line
    rc, out, err = cli("mcts", "--geometry", layout, *FAST, "--eta", "90", "--out", tmp_path / "ok", "--no-animation")
    assert rc == 0 and "warning" not in err, err
    rc, out, err = cli("mcts", "--geometry", layout, *FAST, "--allow-unstable", "--out", tmp_path / "wild",
                       "--no-animation")
    assert rc == 0 and "walker: warning: unstable" in err
    # a swept eta that leaves the stable range is refused before any cell runs
    line = assert_one_line_error(*cli("sweep", "--geometry", layout, "--vary", "eta=90,40", "--steps", "4",
                                      "--seeds", "1", "--eta", "90", "--workers", "1", "--out", tmp_path / "sw"))
    assert "--vary eta=40.0" in line and "eta > N·k/2 = 63" in line
    assert not (tmp_path / "sw").exists()


def test_overwrite_leaves_this_runs_files_only(cli, tmp_path):
    out = tmp_path / "d"
    assert cli("mcts", *FAST, "--out", out, "--fps", "20")[0] == 0
    (out / "model.pt").write_bytes(b"a DQN's file")  # as if a DQN run had left its files here
    (out / "training.csv").write_text("episode\n")
    rc, _, err = cli("mcts", "--steps", "4", "--simulations", "20", "--out", out, "--overwrite", "--no-animation")
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["analysis.json", "coordinates.csv", "gait_diagram.png",
                                                     "result.json", "sequence.txt", "trajectory.png"]
    assert json.loads((out / "result.json").read_text())["steps"] == 4
    assert [p.name for p in tmp_path.iterdir()] == ["d"]  # no sibling left: no .d.partial, no .d.lock


def test_leftover_partial_folder_is_refused_and_reported(cli, tmp_path):
    out = tmp_path / "d"
    partial = tmp_path / ".d.partial"
    partial.mkdir()
    (partial / "result.json").write_text("{}")  # what a killed run left
    line = assert_one_line_error(*cli("render", partial))
    assert "unfinished folder" in line
    line = assert_one_line_error(*cli("analyze", partial / "result.json"))
    assert "unfinished folder" in line
    rc, _, err = cli("mcts", *FAST, "--out", out, "--no-animation")
    assert rc == 0 and f"removed {partial}, the unfinished folder of a run that was killed" in err
    assert not partial.exists() and complete(out)
    record("leftover .partial folder", 1, "refused by render/analyze, reported and removed by the next run")


# -- hostile and torn files ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    from gait_search.cli import main

    out = tmp_path_factory.mktemp("saved") / "r"
    assert main(["mcts", *FAST, "--out", str(out), "--no-animation"]) == 0
    return out


def _edited(tmp_path, saved, edit) -> Path:
    folder = tmp_path / "edited"
    folder.mkdir()
    record_ = json.loads((saved / "result.json").read_text())
    text = edit(record_)
    (folder / "result.json").write_text(text if isinstance(text, str) else json.dumps(record_))
    return folder


def _swap_two_commands(r):
    r["commands"][1], r["commands"][2] = r["commands"][2], r["commands"][1]
    r["legs"] = [c[0] for c in r["commands"]]


HOSTILE_RESULTS = {
    "changed plan": (_swap_two_commands, "does not reproduce the stored"),
    "edited y": (lambda r: r["y"].__setitem__(-1, r["y"][-1] + 1e-3), "does not reproduce the stored y"),
    "truncated": (lambda r: json.dumps(r)[:300], "not valid JSON"),
    "not an object": (lambda r: "[1, 2]", "JSON object"),
    "deeply nested": (lambda r: "[" * 100000 + "]" * 100000, "not valid JSON"),
    "leg out of range": (lambda r: r.update(legs=[99] * len(r["legs"]), commands=[[99]] * len(r["legs"])), "99"),
    "NaN seed": (lambda r: json.dumps(r).replace('"seed": 0', '"seed": NaN'), "seed"),
}


@pytest.mark.parametrize("name", list(HOSTILE_RESULTS))
@pytest.mark.parametrize("command", ["render", "analyze"])
def test_hostile_result_json_is_refused_in_one_line(cli, tmp_path, saved, name, command):
    edit, words = HOSTILE_RESULTS[name]
    folder = _edited(tmp_path, saved, edit)
    line = assert_one_line_error(*cli(command, folder))
    assert words in line, line
    assert sorted(p.name for p in folder.iterdir()) == ["result.json"]


def test_huge_result_and_layout_are_refused_before_reading(cli, tmp_path):
    huge = tmp_path / "huge"
    huge.mkdir()
    with open(huge / "result.json", "wb") as fh:  # sparse: 2 GiB on paper, nothing on disk
        fh.truncate(2 << 30)
    t0 = time.perf_counter()
    line = assert_one_line_error(*cli("analyze", huge))
    assert "larger than any real" in line and time.perf_counter() - t0 < 5.0
    big_layout = tmp_path / "big.txt"
    with open(big_layout, "wb") as fh:
        fh.truncate(3 << 20)
    assert "larger than any real layout file" in assert_one_line_error(*cli("simulate", "--geometry", big_layout,
                                                                           "--legs", "1"))
    many = tmp_path / "many.txt"
    many.write_text("{ a [0, 0] }\n{ b [1, 0] }\n{ c [0, 1] }\n" + "\n" * 10**6)  # 1 MB: under the size cap
    line = assert_one_line_error(*cli("simulate", "--geometry", many, "--legs", "1"))
    assert "1000004 lines" in line
    record("huge or hostile file", len(HOSTILE_RESULTS) * 2 + 3,
           "result.json edited/torn/huge, 3 MB and 10^6-line layouts: one line, exit 2")


def _sweep(cli, out, *extra):
    return cli("sweep", "--planner", "random", "--vary", "steps=3,4", "--seeds", "2", "--workers", "1",
               "--out", out, *extra)


def test_torn_and_edited_sweep_csv(cli, tmp_path):
    out = tmp_path / "sw"
    assert _sweep(cli, out)[0] == 0
    lines = (out / "sweep.csv").read_text().splitlines(keepends=True)
    # a hand-edited distance: refused, naming the line
    edited = lines[:2] + [lines[2].replace(lines[2].split(",")[2], "9.99", 1)] + lines[3:]
    (out / "sweep.csv").write_text("".join(edited))
    line = assert_one_line_error(*_sweep(cli, out))
    assert "sweep.csv:3: this row was edited by hand" in line
    # torn inside the file (a row cut short that is not the last): refused
    (out / "sweep.csv").write_text("".join(lines[:2] + [lines[2][:20] + "\n"] + lines[3:]))
    assert "malformed row" in assert_one_line_error(*_sweep(cli, out))
    # torn at the end, as a kill mid-append leaves it: the cut row is computed again
    (out / "sweep.csv").write_text("".join(lines[:-1]) + lines[-1][:25])
    rc, stdout, err = _sweep(cli, out)
    assert rc == 0 and "1 computed, 3 already" in stdout, err
    assert (out / "sweep.csv").read_text().splitlines()[1:] == [ln.rstrip("\n") for ln in lines[1:]] or \
        [r.split(",")[2] for r in (out / "sweep.csv").read_text().splitlines()[1:]] == \
        [r.split(",")[2] for r in lines[1:]]
    record("torn or edited sweep.csv", 3, "edited row and torn middle refused; torn tail recomputed")


DQN_SMALL = ["--episodes", "4", "--max-steps", "20", "--n-envs", "2", "--eval-every", "2", "--eval-steps", "10",
             "--learning-starts", "20", "--batch-size", "8", "--train-every", "4", "--checkpoint-every", "2",
             "--no-animation"]


@pytest.mark.slow  # trains a tiny DQN
def test_hostile_model_and_checkpoint_files(cli, tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "dqn"
    rc, _, err = cli("train-dqn", *DQN_SMALL, "--out", out)
    assert rc == 0, err
    ring = tmp_path / "ring.txt"
    ring.write_text("".join(f"{{ r{i} [{np.cos(i):.3f}, {np.sin(i):.3f}] }}\n" for i in range(8)))
    for extra in (["--geometry", ring], ["--max-legs", "2"], ["--p-switch", "0.5"]):
        line = assert_one_line_error(*cli("compare", "--dqn", out / "model.pt", "--planners", "random", "--seeds",
                                          "1", "--steps", "5", "--workers", "1", "--out", tmp_path / "c", *extra))
        assert "trained for another layout, physics or gait rules" in line
    assert not (tmp_path / "c").exists()
    torn = tmp_path / "torn"
    torn.mkdir()
    data = (out / "checkpoint.pt").read_bytes()
    (torn / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    line = assert_one_line_error(*cli("train-dqn", "--resume", torn))
    assert "checkpoint.pt" in line and "not a DQN checkpoint file" in line
    (torn / "model.pt").write_bytes((out / "model.pt").read_bytes()[:1000])
    line = assert_one_line_error(*cli("play-dqn", torn / "model.pt", "--out", tmp_path / "p"))
    assert "not a DQN model file" in line
    record("huge or hostile file", 5, "model of another layout/max_legs/physics, torn checkpoint and model: one line")


# -- full disk -----------------------------------------------------------------------------------

@pytest.mark.slow  # real processes under a file-size limit
@pytest.mark.parametrize("argv, limit, names", [
    (["mcts", "--steps", "100", "--simulations", "20"], 60_000, ("trajectory.png", "gait_diagram.png",
                                                                 "animation.gif")),
    (["mcts", "--steps", "100", "--simulations", "20", "--no-animation"], 3_000, ("result.json",)),
])
def test_full_disk_while_writing_a_result(tmp_path, argv, limit, names):
    out = tmp_path / "r"
    # first a run with room (it also compiles the kernels, whose cache files the limit would stop)
    assert run(["mcts", "--steps", "5", "--simulations", "20", "--out", tmp_path / "warm"], tmp_path)[0] == 0
    rc, stdout, err = run([*argv, "--out", out], tmp_path, file_limit=limit)
    line = one_line_fault(rc, err, (1,))
    assert "cannot write" in line and any(n in line for n in names), line
    assert "File too large" in line
    assert not out.exists()  # nothing that looks like a result
    assert [p.name for p in tmp_path.iterdir()] == ["warm"]  # nor a partial folder, nor a lock file
    # a previous result in the folder stays whole when the overwriting run hits the limit
    assert run([*argv[:5], "--no-animation", "--out", out], tmp_path)[0] == 0
    before = (out / "result.json").read_bytes()
    rc, _, err = run([*argv, "--out", out, "--overwrite"], tmp_path, file_limit=limit)
    one_line_fault(rc, err, (1,))
    assert (out / "result.json").read_bytes() == before and complete(out)
    record("full disk (RLIMIT_FSIZE)", 2, "one line naming the file, exit 1; no folder, or the old one intact")


@pytest.mark.slow
def test_full_disk_while_appending_sweep_rows(tmp_path):
    out = tmp_path / "sw"
    argv = ["sweep", "--planner", "random", "--vary", "steps=3,4,5,6,7,8", "--seeds", "6", "--workers", "1",
            "--out", out]
    assert run([*argv[:-1], tmp_path / "warm"], tmp_path)[0] == 0  # compiles the kernels, if need be, with room
    rc, _, err = run(argv, tmp_path, file_limit=3_000)
    line = one_line_fault(rc, err, (1,))
    assert "sweep.csv: cannot write" in line
    from gait_search.sweep import read_rows

    header, rows, dropped = read_rows(out / "sweep.csv")
    assert header is not None and 0 < len(rows) < 36 and dropped <= 1
    rc, stdout, err = run(argv, tmp_path)  # room again: the run resumes and completes
    assert rc == 0 and f"{36 - len(rows)} computed, {len(rows)} already" in stdout, err
    record("full disk (RLIMIT_FSIZE)", 1, "sweep rows: one line, rows kept, resumed to completion")


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@pytest.mark.slow
def test_full_tmpfs_while_writing_a_result(tmp_path):
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "300k"):
        pytest.skip("mounting a tmpfs needs root")
    assert run(["mcts", "--steps", "5", "--simulations", "20", "--out", tmp_path / "warm"], tmp_path)[0] == 0
    try:
        rc, _, err = run(["mcts", "--steps", "100", "--simulations", "20", "--out", disk / "r"], tmp_path)
        line = one_line_fault(rc, err, (1,))
        assert "No space left on device" in line and "cannot write" in line
        assert sorted(p.name for p in disk.iterdir()) == []
        record("full disk (300 KB tmpfs)", 1, "one line naming the file, exit 1; nothing left")
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# -- concurrent runs -----------------------------------------------------------------------------

RACER = """
import sys, time
from pathlib import Path
from walker import folders
from walker.errors import WalkerInputError
folder, go = Path(sys.argv[1]), float(sys.argv[2])
while time.time() < go:
    time.sleep(0.001)
try:
    folders.claim(folder)
except WalkerInputError as exc:
    print("refused:", exc)
    sys.exit(0)
with folders.building(folder, replace=True) as work:
    for i in range(20):  # a run's files, written one by one while the other process tries
        (work / f"f{i}").write_text(sys.argv[3])
        time.sleep(0.01)
    (work / "result.json").write_text(sys.argv[3])
print("ran")
"""


def test_fifty_races_on_one_folder_one_proceeds(tmp_path):
    outcomes = []
    for race in range(50):
        folder = tmp_path / f"race{race}"
        go = time.time() + 0.6
        procs = [subprocess.Popen([sys.executable, "-c", RACER, str(folder), str(go), f"p{k}"], env=env(),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in range(2)]
        results = [p.communicate(timeout=60) for p in procs]
        for out, err in results:
            assert err == "", err
        ran = [k for k, (out, _) in enumerate(results) if out.strip() == "ran"]
        refused = [out for out, _ in results if out.startswith("refused:")]
        assert len(ran) == 1 and len(refused) == 1, results
        assert "another walker run is writing there now" in refused[0] and refused[0].count("\n") == 1
        texts = {p.read_text() for p in folder.iterdir()}
        assert texts == {f"p{ran[0]}"}, texts  # never interleaved: every file is the winner's
        outcomes.append(ran[0])
    record("concurrent runs on one --out", 50, "lock: one proceeds, the other refuses in one line; no mixing")


@pytest.mark.slow  # two real planner runs
def test_two_planner_runs_on_one_out(tmp_path):
    out = tmp_path / "r"
    from faultkit import start

    procs = [start(["mcts", "--steps", "40", "--simulations", "200", "--out", out, "--overwrite"], tmp_path)
             for _ in range(2)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(rc for rc, _, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for rc, _, err in results:
        if rc == 2:  # (its one line may follow the notice that it waited for the other's compile)
            lines = [line for line in err.splitlines() if "waiting for another walker process" not in line]
            assert len(lines) == 1 and "another walker run is writing there now" in lines[0], err
    assert complete(out)


def test_ctrl_c_before_training_says_nothing_was_saved(cli, tmp_path, monkeypatch):
    """The newcomer's `train-dqn --max-legs 14` Ctrl-C: stopped while the trainer was being built,
    it said files were kept and left no folder. What it says now is what it did."""
    pytest.importorskip("torch")
    import gait_search.dqn as dqn

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(dqn, "start_training", interrupted)
    rc, out, err = cli("train-dqn", "--max-legs", "14", "--out", tmp_path / "d")
    assert rc == 130 and "before training started: nothing was saved" in err and "Traceback" not in err
    assert not (tmp_path / "d").exists() and list(tmp_path.iterdir()) == []
