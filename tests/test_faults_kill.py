"""SIGKILL at random instants (issue 17): each command is killed 20 times (fixed seeds, so a failure
reproduces) across its run (imports, search, file writing), by ``kill -9`` of its main process.

After every kill: no process of it is left (the pool's workers and forkserver die with it), and its
output is either absent, or whole (a result folder that replays, an animation that decodes), never
half of one taken for whole. The resumable commands (sweep, compare, train-dqn) are killed in a
chain, each run resuming what the killed one left; the run that finally completes must give
exactly the uninterrupted run's rows (or model). Tiny runs keep the whole file to a few minutes.
"""

from __future__ import annotations

import csv
import json
import random
from pathlib import Path

import pytest

from faultkit import kill_at, record, run

KILLS = 20  # kills per command; try k waits random.Random(k).uniform(0, the run's length) seconds


def _instants(length_s: float, stats: dict):
    """Instants to kill at, from the fixed seeds 0, 1, 2, ..., until KILLS kills have hit a running
    process (a try whose process had already ended does not count)."""
    k = 0
    while stats["injected"] < KILLS:
        assert k < 4 * KILLS, "the runs end before the kills: make them longer"
        yield random.Random(k).uniform(0.0, length_s)
        k += 1


def _reference(argv, cwd) -> tuple[float, str]:
    """Run ``argv`` uninterrupted, twice (the first may compile the kernels), the second timed:
    ``(its length in seconds, its stdout)``."""
    import time

    where = argv.index("--out") + 1
    warm = Path(argv[where])
    rc, out, err = run([*argv[:where], warm.with_name(f"{warm.stem}_warm{warm.suffix}"), *argv[where + 1:]], cwd)
    assert rc == 0, err
    t0 = time.monotonic()
    rc, out, err = run(argv, cwd)
    assert rc == 0, err
    return time.monotonic() - t0, out


def _stable(folder: Path) -> dict[str, bytes]:
    """A result folder's files, with the measured search time taken out of result.json."""
    files = {}
    for p in sorted(folder.iterdir()):
        data = p.read_bytes()
        if p.name == "result.json":
            r = json.loads(data)
            r.pop("search_seconds")
            data = json.dumps(r, sort_keys=True).encode()
        files[p.name] = data
    return files


def _check_kill(k: dict, stats: dict) -> None:
    assert not k["finished"] or k["rc"] == 0, k["stderr"]  # a run the kill missed must have succeeded
    stats["injected"] += 0 if k["finished"] else 1
    stats["stop"] = max(stats["stop"], k["stop_s"])
    stats["tracebacks"] += "Traceback" in k["stderr"]
    assert k["left"] == [], f"processes left behind: {k['left']}"


def _new_stats():
    return {"injected": 0, "stop": 0.0, "tracebacks": 0, "whole": 0, "lost": 0}


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["mcts", "--steps", "12", "--simulations", "60", "--fps", "30"],
    ["beam", "--steps", "12", "--width", "200", "--fps", "30"],
    ["cmaes", "--steps", "10", "--evaluations", "600", "--fps", "30"],
], ids=["mcts", "beam", "cmaes"])
def test_killed_planner_leaves_its_folder_whole_or_as_it_was(tmp_path, argv):
    from gait_search.results import replay_result

    length, _ = _reference([*argv, "--out", tmp_path / "ref"], tmp_path)
    reference = _stable(tmp_path / "ref")
    out = tmp_path / "out"
    stats = _new_stats()
    for after in _instants(length, stats):
        k = kill_at([*argv, "--out", out, "--overwrite"], tmp_path, after)
        _check_kill(k, stats)
        # the folder: absent (no run finished yet) or exactly a finished run's, never a part of one
        if out.exists():
            assert _stable(out) == reference, "a folder that looks whole but is not"
            replay_result(out)
        for sibling in tmp_path.iterdir():  # a killed run's .partial is hidden and never read as a result
            assert sibling.name in ("ref", "ref_warm", "out") or sibling.name.startswith(".out.")
    assert stats["tracebacks"] == 0
    record(f"SIGKILL walker {argv[0]}", stats["injected"], "folder absent or identical to an uninterrupted "
           "run's; no process left", slowest_stop_s=stats["stop"])


@pytest.mark.slow
def test_killed_render_leaves_the_animation_whole_or_absent(tmp_path):
    from PIL import Image

    assert run(["random", "--steps", "40", "--out", tmp_path / "r", "--no-animation"], tmp_path)[0] == 0
    argv = ["render", tmp_path / "r", "--fps", "30", "--overwrite"]
    length, _ = _reference([*argv, "--out", tmp_path / "ref.gif"], tmp_path)
    reference = (tmp_path / "ref.gif").read_bytes()
    gif = tmp_path / "a.gif"
    stats = _new_stats()
    for after in _instants(length, stats):
        _check_kill(kill_at([*argv, "--out", gif], tmp_path, after), stats)
        if gif.exists():
            assert gif.read_bytes() == reference
            with Image.open(gif) as im:
                assert im.n_frames == 41
    assert stats["tracebacks"] == 0
    record("SIGKILL walker render", stats["injected"], "animation absent or identical; no process left",
           slowest_stop_s=stats["stop"])


def _rows(path: Path, drop=("search_seconds", "row_check")) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for c in drop:
            r.pop(c, None)
    return rows


def _chain(argv_of, out: Path, tmp_path, length, check, finished, complete=lambda: False) -> dict:
    """Kill ``walker argv_of()`` again and again, each run resuming what the last one left; ``check()``
    after every kill, ``finished()`` whenever a run completes (then the folder is removed, so the next
    kills land across a whole run again; ``complete()`` says a run finished its result before the kill
    reached it), and once more after a final, uninterrupted run."""
    import shutil

    stats = _new_stats()
    for after in _instants(length, stats):
        k = kill_at(argv_of(), tmp_path, after)
        _check_kill(k, stats)
        check()
        if k["finished"] or complete():
            finished()
            shutil.rmtree(out)
    rc, _, err = run(argv_of(), tmp_path)  # the run that completes
    assert rc == 0 and "Traceback" not in err, err
    finished()
    assert stats["tracebacks"] == 0
    return stats


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_uninterrupted_rows_and_leaves_no_worker(tmp_path):
    argv = ["sweep", "--depths", "1,2,3", "--steps", "8", "--seeds", "4", "--simulations", "60", "--workers", "2"]
    length, _ = _reference([*argv, "--out", tmp_path / "ref"], tmp_path)
    reference = _rows(tmp_path / "ref" / "sweep.csv")

    def partial_rows_are_whole():
        from gait_search.sweep import read_rows

        if (tmp_path / "out" / "sweep.csv").exists():
            _, rows, _ = read_rows(tmp_path / "out" / "sweep.csv")  # refuses edited rows: none may be
            for r in rows:
                r.pop("search_seconds"), r.pop("row_check")
                assert r in reference

    def same_rows():
        assert _rows(tmp_path / "out" / "sweep.csv") == reference

    stats = _chain(lambda: [*argv, "--out", tmp_path / "out"], tmp_path / "out", tmp_path, length,
                   partial_rows_are_whole, same_rows)
    record("SIGKILL walker sweep", stats["injected"], "resumed rows == uninterrupted rows; no worker or "
           "forkserver left", slowest_stop_s=stats["stop"])


@pytest.mark.slow
def test_killed_compare_resumes_to_the_uninterrupted_rows(tmp_path):
    argv = ["compare", "--steps", "8", "--seeds", "4", "--planners", "random,mcts",
            "--simulations", "60", "--workers", "2"]
    length, _ = _reference([*argv, "--out", tmp_path / "ref"], tmp_path)
    reference = _rows(tmp_path / "ref" / "compare.csv")

    def never_half():
        out = tmp_path / "out"
        if out.exists():  # only ever the finished folder
            assert sorted(p.name for p in out.iterdir()) == ["compare.csv", "compare.png", "compare_summary.csv"]

    def same_rows():
        assert _rows(tmp_path / "out" / "compare.csv") == reference

    stats = _chain(lambda: [*argv, "--out", tmp_path / "out"], tmp_path / "out", tmp_path, length, never_half,
                   same_rows, complete=(tmp_path / "out" / "compare.csv").exists)
    record("SIGKILL walker compare", stats["injected"], "resumed rows == uninterrupted rows; no worker left",
           slowest_stop_s=stats["stop"])


@pytest.mark.slow
def test_killed_training_resumes_from_its_checkpoint_to_the_same_model(tmp_path):
    torch = pytest.importorskip("torch")
    from gait_search.dqn import load_checkpoint

    argv = ["train-dqn", "--episodes", "12", "--max-steps", "20", "--n-envs", "2", "--eval-every", "4",
            "--eval-steps", "10", "--learning-starts", "20", "--batch-size", "8", "--train-every", "4",
            "--checkpoint-every", "2", "--no-animation"]
    length, _ = _reference([*argv, "--out", tmp_path / "ref"], tmp_path)
    ref = torch.load(tmp_path / "ref" / "model.pt", weights_only=True)["state_dict"]
    out = tmp_path / "out"

    def argv_of():
        return [*argv, *(["--resume", out] if (out / "checkpoint.pt").exists() else ["--out", out, "--overwrite"])]

    def checkpoint_loads():
        if (out / "checkpoint.pt").exists():
            load_checkpoint(out / "checkpoint.pt")  # never half-written

    def same_model():
        mine = torch.load(out / "model.pt", weights_only=True)["state_dict"]
        assert mine.keys() == ref.keys() and all(torch.equal(mine[k], ref[k]) for k in ref)

    stats = _chain(argv_of, out, tmp_path, length, checkpoint_loads, same_model)
    record("SIGKILL walker train-dqn", stats["injected"], "checkpoints load; resumed model == uninterrupted "
           "model", slowest_stop_s=stats["stop"])
