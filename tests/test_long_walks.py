"""Long walks (issue 16): work per step bounded by the window, budgets, bounded pictures, the compile line.

Work is counted, not timed: the incumbent counts every command it completes (its initial plans,
shifts, replays and the candidates' completions), the animation writer is watched frame by frame,
memory is a child's peak resident size. Speed itself is in ``benchmarks/bench_horizon.py``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import assert_one_line_error, run_python
from walker.errors import WalkerInputError
from walker.render.canvas import LONG_WALK_WINDOW, frame_window

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# -- the incumbent: work per step bounded by the window, shifting equal to replaying ------------------------

def _recorded_walk(monkeypatch, problem, config, seed):
    """Walk ``problem`` step by step (:meth:`Walk.run_stepwise`, the kernels of a real step called one
    by one) with an Incumbent that records, per real step, the commands it completed, and checks
    every shifted value against a replay of the same plan from the same state. The walk must be
    the one ``mcts_plan`` takes (one kernel call per chunk of steps), or the record says nothing."""
    from gait_search.mcts import driver, incumbent as inc, mcts_plan

    runs = []

    class Recording(inc.Incumbent):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.per_step, self.mismatches = [], 0
            runs.append(self)

        def reevaluate(self, state, t, previous_command):
            before = int(self.arrays.played[0])
            shifting = bool(inc.as_planned(self.arrays, state, t, previous_command)) and t > self.arrays.meta[inc.START]
            super().reevaluate(state, t, previous_command)
            self.step_start = before
            if shifting:
                replay, a = self.arrays.plan.copy(), self.arrays
                end = int(a.meta[inc.END])
                value = inc.complete_plan(state, t, previous_command, replay, len(replay) - t, self.model, self.cfg,
                                          self.rng.copy(), self.scratch, np.empty_like(a.states),
                                          np.empty(a.gains.shape[0]), np.zeros(1, np.int64))
                self.mismatches += value != self.value or not np.array_equal(replay[t:end], a.plan[t:end])

        def offer(self, tree, deadline=None):
            command = super().offer(tree, deadline)
            self.per_step.append(int(self.arrays.played[0]) - self.step_start)
            return command

    monkeypatch.setattr(driver, "Incumbent", Recording)
    walk = driver.Walk(problem, config, seed)
    walk.start_incumbent()
    walk.run_stepwise()
    monkeypatch.undo()
    assert walk.commands[:walk.steps_done].tolist() == mcts_plan(problem, config, seed).commands.tolist()
    return runs[-1], walk


@pytest.mark.slow
def test_mcts_work_per_step_is_bounded_by_the_window_whatever_the_horizon(monkeypatch):
    from gait_search.configs import MCTSConfig
    from gait_search.domain import Problem
    from gait_search.mcts.incumbent import COMPLETION_WINDOW

    config = MCTSConfig(simulations=20)
    mean = {}
    for steps in (150, 450):
        run, walk = _recorded_walk(monkeypatch, Problem.make(steps), config, 0)
        assert len(run.per_step) == steps == walk.steps_done
        # a step completes its shift (one command) and at most candidates x depth windows
        assert max(run.per_step) <= 1 + config.candidates * config.depth * COMPLETION_WINDOW
        assert run.replays == 0 and run.shifts == steps - 1  # reliable commands: always shifted, never replayed
        assert run.mismatches == 0  # a shifted window is worth exactly what a replay says
        mean[steps] = float(np.mean(run.per_step))
    # three times the horizon: the same work per step (a full-horizon completion would give ~2.7x)
    assert mean[450] <= 1.5 * mean[150], mean


def test_an_unreliable_walk_replays_only_where_a_toggle_failed(monkeypatch):
    from gait_search.configs import MCTSConfig
    from gait_search.domain import Problem
    from walker.params import WalkerParams

    problem = Problem.make(40, params=dataclasses.replace(WalkerParams(), p_switch=0.7))
    run, walk = _recorded_walk(monkeypatch, problem, MCTSConfig(simulations=10), 3)
    assert 0 < run.replays < 40 and run.shifts + run.replays == 39 and run.mismatches == 0
    assert walk.steps_done == 40


def test_a_spent_budget_offers_no_candidate_yet_still_walks_the_incumbent(monkeypatch):
    """Everything a step does counts: past the deadline no candidate is completed (the work counter
    does not move) and the command is the incumbent's."""
    from gait_search.configs import MCTSConfig
    from gait_search.domain import Problem
    from gait_search.mcts import driver
    from gait_search.mcts.search import simulate

    problem = Problem.make(30)
    config = MCTSConfig(simulations=20)
    cfg = driver.settings_for(problem, config)
    values = driver.value_args(problem, config)
    scratch = driver.scratch_for(problem, values[0])
    state = problem.initial_state()
    inc = driver.Incumbent(problem, config.candidates, cfg, None, scratch, state, driver.make_rng(0, 1))
    search = driver.SearchTree(problem, 256, state, 0, problem.previous_command)
    search.n_nodes = int(simulate(search.tree, 1, 0, 20, problem.reliable_kernel_params(), cfg, driver.make_rng(0),
                                  scratch, *values))
    inc.reevaluate(state, 0, problem.previous_command)
    before, planned = int(inc.arrays.played[0]), int(inc.arrays.plan[0])
    assert inc.offer(search.tree, deadline=time.perf_counter() - 1.0) == planned
    assert int(inc.arrays.played[0]) == before
    inc.offer(search.tree, deadline=time.perf_counter() + 60.0)  # in time: the candidates are completed
    assert int(inc.arrays.played[0]) > before


def test_windowed_closed_loop_replans_cost_the_window_not_the_horizon():
    """A re-plan given replan_problem plans at most REPLAN_WINDOW commands, and the loop keeps walking
    to the horizon (the last window reaches it exactly)."""
    from gait_search import beam
    from gait_search.closed_loop import REPLAN_WINDOW, closed_loop, executors, replan_problem
    from gait_search.domain import LAG, Problem
    from gait_search.rng import make_rng
    from walker.params import WalkerParams

    problem = Problem.make(350, params=dataclasses.replace(WalkerParams(), p_switch=0.9))
    rng, lengths = make_rng(0), []
    model, planned, real = executors(problem, 0)

    def search(state, prev, done):
        plan, stopped = beam._search(replan_problem(problem, done), 1, LAG, True, rng, None, (state, prev, done, model))
        lengths.append(len(plan))
        return plan, stopped

    taken, interrupted, replans = closed_loop(problem, search, planned, real)
    assert len(taken) == 350 and not interrupted and replans == len(lengths)
    assert max(lengths) <= REPLAN_WINDOW and replans >= 350 // REPLAN_WINDOW


def test_closed_loop_cmaes_replans_a_window_and_walks_the_whole_horizon(monkeypatch):
    """Each CMA-ES re-plan evolves at most REPLAN_WINDOW steps with the evaluations of that many steps
    (evaluations x R / steps), warm-started from the old plan's rows (padded past its end), and the
    executed walk is legal, whole and replays through the simulator with the seed."""
    from gait_search import cmaes
    from gait_search.closed_loop import REPLAN_WINDOW
    from gait_search.configs import CMAESConfig
    from gait_search.domain import Problem
    from tests.test_joint import assert_legal_and_replays
    from walker.params import WalkerParams

    problem = Problem.make(260, params=dataclasses.replace(WalkerParams(), p_switch=0.9))
    config = CMAESConfig(evaluations=2600)
    calls, evolve = [], cmaes._evolve

    def recording(problem_, config_, seed, progress, rng, start=None, end=None):
        result = evolve(problem_, config_, seed, progress, rng, start, end)
        calls.append((start.done, end, result[3], None if start.warm is None else start.warm.shape))
        return result

    monkeypatch.setattr(cmaes, "_evolve", recording)
    plan = cmaes.cmaes_plan(problem, config, seed=1)
    assert len(plan.commands) == 260 and plan.extras["replans"] == len(calls) > 260 // REPLAN_WINDOW
    for done, end, evaluations, warm in calls:
        assert end - done == min(REPLAN_WINDOW, 260 - done)
        if done:  # a re-plan: the evaluations of its steps, and a warm start of exactly its window
            assert evaluations <= max(config.population, config.evaluations * (end - done) // 260)
            assert warm is None or warm == (end - done, problem.n_cirri)
    assert_legal_and_replays(plan)


@pytest.mark.parametrize("width", [1, 20], ids=["greedy", "beam"])
def test_greedy_and_beam_hold_the_heading_on_long_walks(width):
    """Past STRAIGHT_ON_AFTER steps from the end a child's score values its heading, so the lag-aware
    greedy and the beam no longer drift into a turned cycle (without the term greedy walked 0.2119
    per step over 2,000 steps, its heading at 0.45 rad, and 0.166 over 10,000)."""
    from gait_search.beam import beam_search
    from gait_search.domain import Problem

    plan = beam_search(Problem.make(3000), width, seed=0)
    assert plan.distance_x / 3000 >= 0.99 * 0.2183
    assert abs(plan.trajectory.theta[-1]) < 0.3


def test_closed_loop_greedy_holds_the_heading_on_long_walks():
    """A closed loop's re-plans see a window of REPLAN_WINDOW commands, but value the heading as far as
    the walk goes on (valued as far as the window, never, greedy at p_switch 0.8 walked 0.2046 per step
    over 2,000 steps with its heading at 0.46 rad, and 0.131 over 10,000, at 1.55 rad: sideways)."""
    from gait_search.beam import greedy_plan
    from gait_search.domain import Problem
    from walker.params import WalkerParams

    problem = Problem.make(2000, params=dataclasses.replace(WalkerParams(), p_switch=0.8))
    plan = greedy_plan(problem, seed=0)
    assert plan.extras["replans"] > 2000 // 100
    assert plan.distance_x / 2000 >= 0.207
    assert abs(plan.trajectory.theta[-1]) < 0.3


def test_the_heading_is_worth_nothing_within_the_last_steps():
    """Walks of up to STRAIGHT_ON_AFTER steps (every 20- and 100-step result) are ranked by x alone."""
    from gait_search.beam import STRAIGHT_ON_AFTER, heading_weight
    from gait_search.domain import Problem

    from walker.layout import CX

    best = Problem.make(1).initial_state()
    x0 = float(best[CX])
    best[CX] += 5.0  # the best beam is 5 ahead of the start
    for steps in (20, STRAIGHT_ON_AFTER, STRAIGHT_ON_AFTER + 1):
        assert all(heading_weight(best, x0, 0, t, steps) == 0.0 for t in range(steps))
    # further from the end: the steps beyond the window at the best beam's speed so far
    assert heading_weight(best, x0, 0, 10, 1000) == pytest.approx((1000 - 11 - STRAIGHT_ON_AFTER) * 5.0 / 10)
    assert heading_weight(best, x0, 10, 10, 1000) == 0.0  # no step walked yet: no speed to go on


# -- pictures of long walks ----------------------------------------------------------------------------------

def test_frame_windows_default_to_the_last_steps_of_a_long_walk_and_follow_python_slices():
    assert frame_window(None, 21) == (0, 21)
    assert frame_window(None, 1001) == (1000 - LONG_WALK_WINDOW, 1001)
    assert frame_window("10:20", 1001) == (10, 20)
    assert frame_window("-50:", 1001) == (951, 1001)
    assert frame_window(":5", 1001) == (0, 5)
    for bad in ("5", "a:b", "1:2:3", "20:10", "2000:"):
        with pytest.raises(WalkerInputError):
            frame_window(bad, 1001)


def test_the_gif_writer_is_fed_and_writes_frame_by_frame(tmp_path):
    """The writer holds one frame: each frame is on disk before the next one is even drawn."""
    from PIL import Image

    from walker.render.video import write_gif

    path = tmp_path / "a.gif"
    inks = np.array([[0, 0, 0], [200, 30, 30], [30, 30, 200]], np.uint8)  # in frame 0: in the palette
    frames = [np.full((64, 80, 3), 255, np.uint8) for _ in range(12)]
    for k, f in enumerate(frames):
        f[60:, :3] = inks[:, None, :].repeat(4, axis=1).transpose(1, 0, 2)
        f[5 * k % 55:5 * k % 55 + 4, :k + 3] = inks[k % 3]
    sizes = []

    def drawn():
        for f in frames:
            sizes.append(path.stat().st_size if path.exists() else 0)
            yield f

    assert write_gif(drawn(), path, fps=10) == 12
    assert all(b > a for a, b in zip(sizes[1:], sizes[2:])), sizes  # the file grew while frames were still coming
    with Image.open(path) as gif:
        assert gif.n_frames == 12
        gif.seek(7)
        assert np.array_equal(np.asarray(gif.convert("RGB")), frames[7])


def test_a_long_walk_animates_its_last_steps_and_frames_chooses_others(cli, tmp_path):
    from PIL import Image

    out = tmp_path / "g"
    rc, stdout, stderr = cli("greedy", "--steps", "260", "--out", out)
    assert rc == 0, stderr
    assert stderr.count("the pictures show steps 60-260 of 260") == 1
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == LONG_WALK_WINDOW + 1
    rc, stdout, stderr = cli("render", out, "--frames", "10:25", "--out", tmp_path / "w.gif")
    assert rc == 0, stderr
    assert "15 frames (steps 10-24 of 260" in stdout
    with Image.open(tmp_path / "w.gif") as gif:
        assert gif.n_frames == 15
    assert_one_line_error(*cli("render", out, "--frames", "300:", "--out", tmp_path / "x.gif"))
    assert not (tmp_path / "x.gif").exists()
    assert_one_line_error(*cli("greedy", "--steps", "50", "--frames", "7", "--out", tmp_path / "bad"))
    assert not (tmp_path / "bad").exists()


def test_figures_draw_the_window_they_are_given(tmp_path):
    """The gait diagram is as wide as its window (a bar per step stays readable), the trajectory's
    path is the window's."""
    from PIL import Image

    from gait_search.beam import greedy_plan
    from gait_search.domain import Problem
    from walker import render

    plan = greedy_plan(Problem.make(600), seed=0)
    modes, g = plan.trajectory.modes, plan.problem.geometry
    render.save_gait_diagram(modes, tmp_path / "long.png", geometry=g, legs=plan.legs)
    render.save_gait_diagram(modes, tmp_path / "window.png", geometry=g, legs=plan.legs, frames="100:160")
    render.save_gait_diagram(modes[100:160], tmp_path / "short.png", geometry=g, legs=plan.legs[100:159])
    widths = {name: Image.open(tmp_path / f"{name}.png").size[0] for name in ("long", "window", "short")}
    assert widths["window"] == widths["short"] < widths["long"]
    # the default window of a long walk is its last 200 steps: the same picture as asking for them
    render.save_gait_diagram(modes, tmp_path / "last.png", geometry=g, legs=plan.legs, frames="400:")
    assert (tmp_path / "long.png").read_bytes() == (tmp_path / "last.png").read_bytes()


@pytest.mark.slow
def test_a_long_greedy_walk_with_its_pictures_stays_small_in_memory(tmp_path):
    from benchmarks.bench_horizon import CHILD, peak_bytes  # walker, reporting its peak (VmHWM) as it exits

    out, peak = tmp_path / "g", tmp_path / "peak_kb"
    child = subprocess.run([sys.executable, "-c", CHILD, str(peak), "greedy", "--steps", "20000", "--out", str(out)],
                           cwd=ROOT, capture_output=True, text=True)
    assert child.returncode == 0, child.stderr
    assert peak_bytes(peak) < 2**30  # its own and its picture processes'; a GIF of every frame would need ~6 GB
    result = json.loads((out / "result.json").read_text())
    assert result["steps"] == 20000 and len(result["x"]) == 20001


def test_the_horizon_benchmark_times_the_checkout_it_is_given(tmp_path, monkeypatch):
    """``bench_horizon --code OTHER`` must run OTHER's code even when started from this checkout
    (``python -c`` puts the working folder first on ``sys.path``)."""
    from benchmarks.bench_horizon import walker

    fake = tmp_path / "other" / "gait_search" / "cli"
    fake.mkdir(parents=True)
    (fake.parent / "__init__.py").write_text("")
    (fake / "__init__.py").write_text(
        "import json, sys\n"
        "def main(argv):\n"
        "    out = argv[argv.index('--out') + 1]\n"
        "    import os; os.makedirs(out, exist_ok=True)\n"
        "    open(os.path.join(out, 'result.json'), 'w').write(json.dumps({'code': __file__}))\n"
        "    return 0\n")
    monkeypatch.chdir(ROOT)
    run = walker(["mcts"], tmp_path / "runs" / "out", code=tmp_path / "other")
    assert run["result"]["code"] == str(fake / "__init__.py")


# -- the first run says it compiles ----------------------------------------------------------------------------

def test_a_cold_cache_says_once_that_it_compiles_and_a_warm_one_says_nothing(tmp_path):
    code = "import sys; from gait_search.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    lines = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", code, "simulate", "--legs", "1,2,3"], capture_output=True,
                              text=True, env=env, cwd=ROOT, timeout=600)
        assert done.returncode == 0, done.stderr
        lines.append([line for line in done.stderr.splitlines() if "compiling" in line])
    assert len(lines[0]) == 1 and lines[0][0].startswith("walker: compiling the kernels, once") and " s..." in lines[0][0]
    assert lines[1] == []
    # a process that never compiles (help) imports no numba for the notice
    done = run_python("import sys; from gait_search.cli import main\n"
                      "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
                      "print('numba' in sys.modules)", env=env, cwd=ROOT)
    assert done.stdout.strip().splitlines()[-1] == "False"
