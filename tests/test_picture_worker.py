"""The still pictures of a planner command, drawn by a second process while the first plans
(``gait_search.picture_worker``): the same bytes as drawn in one process, really drawn elsewhere,
and no process left after a Ctrl-C, a kill or a dead worker."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import run_python
from faultkit import WALKER, env, group_members

# walker, with every picture the worker draws logged as "pid name" (the function runs in the children)
LOGGED_WALKER = [sys.executable, "-c", """
import os, sys
import gait_search.picture_worker as worker
draw = worker._draw
def logged(name, figure):
    drawn = draw(name, figure)
    with open(os.environ["DRAWN_LOG"], "a") as log:
        log.write(f"{os.getpid()} {name}\\n")
    return drawn
worker._draw = logged
from gait_search.cli import main
sys.exit(main(sys.argv[1:]))
"""]
PICTURES = ("trajectory.png", "gait_diagram.png")


def _walker(argv, cwd, log, cores=None):
    """Run logged walker; ``cores``: the CPUs it may use (one: the worker stays off)."""
    def pin():
        if cores is not None:
            os.sched_setaffinity(0, cores)

    p = subprocess.Popen([*LOGGED_WALKER, *map(str, argv)], cwd=cwd, env=dict(env(), DRAWN_LOG=str(log)),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=pin)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    drawn = [line.split() for line in log.read_text().splitlines()] if log.exists() else []
    return p.pid, drawn


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="the worker needs two cores (this machine has one)")
def test_a_planner_draws_its_pictures_in_two_other_processes_as_one_process_would(tmp_path):
    argv = ["greedy", "--steps", "30", "--no-animation", "--out"]
    pid, drawn = _walker([*argv, tmp_path / "two"], tmp_path, tmp_path / "two.log")
    assert sorted(name for _, name in drawn) == ["gait_diagram", "trajectory"]
    pids = {int(p) for p, _ in drawn}
    assert len(pids) == 2 and pid not in pids, "each picture in a process of its own, not the command's"
    _, alone = _walker([*argv, tmp_path / "one"], tmp_path, tmp_path / "one.log", cores={0})
    assert alone == [], "on one core the command draws its pictures itself"
    for name in PICTURES:
        assert (tmp_path / "two" / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


def test_a_dead_worker_leaves_the_drawing_to_the_command(tmp_path):
    """A worker killed before it drew anything: ``receive`` says so and draw_plan draws the same
    files itself (in a fresh interpreter: the worker forks only from a single-threaded process)."""
    code = f"""
import json, os, signal
from pathlib import Path
from gait_search.picture_worker import PictureWorker
from gait_search.registry import REGISTRY
from gait_search.domain import Problem
from gait_search.results import draw_plan
from walker.gait import GaitRules
from walker.geometry import default_geometry
from walker.params import WalkerParams

problem = Problem(default_geometry(), WalkerParams(), GaitRules(), 12)
planner = REGISTRY["greedy"]
plan = planner.plan(problem)
out = Path({str(tmp_path)!r})
alive = PictureWorker()
(out / "worker").mkdir(); (out / "here").mkdir(); (out / "dead").mkdir()
draw_plan(plan, out / "worker", animation=False, pictures=alive)
alive.close()
draw_plan(plan, out / "here", animation=False)
dead = PictureWorker()
os.kill(dead._process.pid, signal.SIGKILL)
dead._process.join()
sent = dead.send({{}})
answer = dead.receive()
draw_plan(plan, out / "dead", animation=False, pictures=dead)
print(json.dumps({{"started": alive._process is None, "answer": answer}}))
"""
    done = run_python(code, cwd=tmp_path, env=env())
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == {"started": True, "answer": None}
    for name in PICTURES:
        here = (tmp_path / "here" / name).read_bytes()
        assert (tmp_path / "worker" / name).read_bytes() == here
        assert (tmp_path / "dead" / name).read_bytes() == here


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ctrl-c", "sigkill"])
def test_stopping_a_planner_stops_its_picture_process(tmp_path, how):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or SIGKILL of the command
    while it plans: no process of it is left, and Ctrl-C still ends as it did (exit 130, saying
    what was kept)."""
    p = subprocess.Popen([*WALKER, "mcts", "--steps", "4000", "--no-animation", "--out", str(tmp_path / "out")],
                         cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(group_members(p.pid)) < 2:  # the picture process is up
            assert p.poll() is None and time.monotonic() < deadline, "no picture process started"
            time.sleep(0.05)
        time.sleep(1.0)  # into the planning
        if how == "ctrl-c":
            os.killpg(p.pid, signal.SIGINT)
        else:
            p.kill()
        out, err = p.communicate(timeout=60)
        deadline = time.monotonic() + 10
        while group_members(p.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert group_members(p.pid) == [], "a picture process outlived its command"
        if how == "ctrl-c":  # stopped before the plan was made, or with the partial plan saved
            assert p.returncode == 130, err
            assert "walker: interrupted" in err or "[interrupted: partial plan saved]" in out, (out, err)
            assert "Traceback" not in err
    finally:
        for pid in group_members(p.pid):
            os.kill(pid, signal.SIGKILL)


def test_the_worker_draws_only_the_still_figures():
    import walker.render.figures as figures
    from gait_search import picture_worker

    assert all(callable(getattr(figures, name)) for name in picture_worker.STILL_FIGURES)
    with pytest.raises(ValueError, match="draws only"):
        picture_worker._draw("trajectory", ("save_trajectory_png", (), {}))


def test_the_picture_processes_never_write_the_commands_output():
    """A fork copies the parent's unflushed stdout buffer: the children must not flush it at exit."""
    code = """
import numpy as np
print("written once", end="")  # still in the buffer (stdout is a pipe) when the worker forks
from gait_search.picture_worker import PictureWorker
from walker.commands import commands_from_legs, simulate_commands
from walker.geometry import default_geometry
g, legs = default_geometry(), [12, 3, 2, 14] * 5
states = simulate_commands(np.array(commands_from_legs(legs, 14)), g)
worker = PictureWorker()
figure = ("trajectory_figure", (states, g), {"legs": legs})
assert worker.send({"a": figure, "b": figure})
drawn = worker.receive()
worker.close()
print("|", sorted(drawn), drawn["a"] == drawn["b"])
"""
    done = run_python(code, env=env())
    assert done.returncode == 0, done.stderr
    assert done.stdout == "written once| ['a', 'b'] True\n"


def test_a_stuck_worker_is_given_up_and_ended():
    """A child that does not answer within RECEIVE_TIMEOUT_S (here: stopped) is ended, and the
    command draws the pictures itself."""
    code = """
import json, os, signal, time
import gait_search.picture_worker as pictures
pictures.RECEIVE_TIMEOUT_S = 0.5
worker = pictures.PictureWorker()
child = worker._process.pid
os.kill(child, signal.SIGSTOP)
sent = worker.send({"x": ("gait_diagram_figure", ([[0]],), {})})
started = time.monotonic()
answer = worker.receive()
waited = time.monotonic() - started
worker.close()
print(json.dumps({"sent": sent, "answer": answer, "waited": waited, "gone": not os.path.exists(f"/proc/{child}")}))
"""
    done = run_python(code, env=env())
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["sent"] is True and result["answer"] is None and result["gone"] is True
    assert 0.4 < result["waited"] < 5.0
