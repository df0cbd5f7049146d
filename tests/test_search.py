"""The search stack: rules, reproducibility, tie-breaking, subtree reuse, result files, bad options."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gait_search.cli import main
from walker.gait import GaitRules, encode, leg_bit
from gait_search.results import parse_sequence
from walker.model import simulate
from walker.params import WalkerParams
from gait_search import mcts as M
from gait_search.random_gait import random_plan
from gait_search.beam import beam_search, greedy_plan
from gait_search.configs import GreedyConfig
from gait_search.domain import Problem, domain_execute
from gait_search.mcts import MCTSConfig, mcts_plan
from gait_search.mcts.driver import scratch_for, settings_for, value_args
from gait_search.mcts.search import general_loop
from gait_search.mcts.tree import child_of, reroot
from gait_search.reference import BEST_KNOWN
from gait_search.rng import make_rng


def assert_obeys(plan, rules: GaitRules) -> None:
    """Every executed command was legal in the state the walker was really in."""
    n = plan.problem.n_cirri
    previous = 0
    for t, command in enumerate(plan.commands):
        state = encode(plan.trajectory.modes[t])
        assert rules.is_legal(state, int(command), previous, n), (t, int(command), state, previous)
        previous = int(command)
    attached = (plan.trajectory.modes == 0).sum(axis=1)
    assert attached.min() >= rules.min_attached


PLANNERS = {
    "mcts": lambda p, s: mcts_plan(p, MCTSConfig(simulations=40), s),
    "mcts-mean-rollout": lambda p, s: mcts_plan(p, MCTSConfig(simulations=40, backup="mean", leaf="rollout",
                                                              final="visits"), s),
    "mcts-greedy-leaf": lambda p, s: mcts_plan(p, MCTSConfig(simulations=20, leaf="greedy", rollout_depth=2), s),
    "beam": lambda p, s: beam_search(p, 50, s),
    "greedy": lambda p, s: greedy_plan(p, seed=s),
    "greedy-immediate": lambda p, s: greedy_plan(p, GreedyConfig("immediate", "lowest"), s),
    "random": lambda p, s: random_plan(p, seed=s),
}


@pytest.mark.parametrize("rules", [GaitRules(), GaitRules(6, True), GaitRules(3, False), GaitRules(10, True)])
@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_plans_obey_every_active_rule(name, rules):
    plan = PLANNERS[name](Problem.make(25, rules=rules), 1)
    assert len(plan.legs) == 25
    assert_obeys(plan, rules)


def test_without_rules_the_planners_may_repeat_and_drop_below_three():
    plan = beam_search(Problem.make(30, rules=GaitRules.none()), 200, 0)
    assert len(plan.legs) == 30  # legal by definition; just make sure the unconstrained search runs
    # and it uses the freedom: some leg is commanded twice in a row, and fewer than three cirri
    # stay attached at some point (all moving cirri pull the cell forward together)
    assert np.any(plan.legs[1:] == plan.legs[:-1])
    assert (plan.trajectory.modes == 0).sum(axis=1).min() < GaitRules().min_attached
    assert plan.distance_x > beam_search(Problem.make(30), 200, 0).distance_x


def test_closed_loop_planners_obey_rules_when_toggles_fail():
    problem = Problem.make(30, params=WalkerParams(p_switch=0.6))
    for plan in (mcts_plan(problem, MCTSConfig(simulations=30), 4), random_plan(problem, seed=4)):
        assert_obeys(plan, problem.rules)
        replay = simulate(plan.legs, problem.geometry, problem.params, seed=4)
        np.testing.assert_array_equal(replay.x, plan.trajectory.x)
        # some toggles really failed: the modes do not always flip the commanded leg
        flips = [plan.trajectory.modes[t + 1, leg - 1] != plan.trajectory.modes[t, leg - 1]
                 for t, leg in enumerate(plan.legs)]
        assert not all(flips)


def test_no_legal_command_is_a_clear_error():
    from walker.errors import WalkerInputError
    from walker.geometry import parse_geometry
    tri = parse_geometry("{a [0, 0]} {b [1, 0]} {c [0, 1]}")
    for planner in (lambda p: mcts_plan(p, MCTSConfig(simulations=5), 0), lambda p: beam_search(p, 5, 0),
                    lambda p: random_plan(p, seed=0)):
        with pytest.raises(WalkerInputError, match="no legal command"):
            planner(Problem.make(5, geometry=tri))


def test_mcts_is_deterministic_per_seed_and_seeds_differ():
    problem = Problem.make(20)
    a, b = mcts_plan(problem, None, 7), mcts_plan(problem, None, 7)
    np.testing.assert_array_equal(a.legs, b.legs)
    others = {tuple(mcts_plan(problem, None, s).legs) for s in range(4)}
    assert len(others) > 1


BEAM_BEST_20 = 2.6453553883831944  # widths 3000 and 10000; the reference table now holds a better MCTS gait


def test_best_known_gaits_replay_legally_to_their_entries():
    from gait_search.reference import BEST_GAITS

    rules = Problem.make(1).rules  # the study's rules, which the table is for
    for steps, legs in BEST_GAITS.items():
        traj = simulate(list(legs))
        assert len(legs) == steps and traj.distance_x == BEST_KNOWN[steps]
        prev = 0  # no command before the first
        for t, leg in enumerate(legs):
            command = leg_bit(leg, 14)
            assert rules.is_legal(traj.gait_states[t], command, prev, 14), (steps, t, leg)
            prev = command


def test_default_mcts_is_near_the_best_known_gait():
    # a regression guard on three fixed seeds; the 10-seed figure is in benchmarks/bench_search.py
    problem = Problem.make(20)
    plans = [mcts_plan(problem, None, s) for s in range(3)]
    d = [p.distance_x for p in plans]
    assert np.mean(d) >= 0.999 * BEAM_BEST_20  # the issue's bar: 99.9% of the wide beams' 2.6454
    # the fortified search can beat the wide beam's gait (2.6479 > 2.6454): then it must be a real,
    # legal gait, its distance that of the simulator
    for plan in plans:
        assert_obeys(plan, problem.rules)
        assert simulate(plan.legs, problem.geometry, problem.params).distance_x == plan.distance_x


def test_beam_reaches_the_best_known_20_step_gait():
    assert beam_search(Problem.make(20), 1000, 0).distance_x >= 2.64


def test_the_study_greedy_planner_toggles_two_legs_forever():
    plan = greedy_plan(Problem.make(20), GreedyConfig("immediate", "lowest"), 0)
    assert set(plan.legs.tolist()) == {1, 2}
    assert plan.distance_x == pytest.approx(0.09, abs=0.005)


def test_time_budget_mode_plans_every_step():
    plan = mcts_plan(Problem.make(6), MCTSConfig(time_budget=0.003), 0)
    assert len(plan.legs) == 6
    assert min(plan.extras["root_visits"]) > 0
    assert_obeys(plan, GaitRules())


def test_time_budget_mode_searches_for_its_budget():
    # depth 10 on a 10-step horizon: over the first 6 steps the tree has >= 5 levels (13^5 nodes),
    # far more than any machine expands in the budget, so each of those steps runs the whole budget
    problem, budgets = Problem.make(10), (0.002, 0.02)
    short, long = (mcts_plan(problem, MCTSConfig(depth=10, time_budget=b), 0) for b in budgets)
    for plan, budget in zip((short, long), budgets):
        assert plan.search_seconds >= 6 * budget  # (no upper bound: a loaded machine may pause any step)
        assert_obeys(plan, GaitRules())
    # the first step starts from a fresh tree: its visits are that step's simulations, which grow
    # with the budget (in chunks sized to end by the step's deadline: gait_search.mcts.driver.StepBudget)
    first = short.extras["root_visits"][0], long.extras["root_visits"][0]
    assert first[1] >= 2 * first[0] > 0


def test_ctrl_c_keeps_the_steps_taken():
    reported = []

    def stop_at_the_second_report(done, total):  # (progress comes once per kernel call: after step 1, then chunks)
        reported.append(done)
        if len(reported) == 2:
            raise KeyboardInterrupt

    plan = mcts_plan(Problem.make(2000), MCTSConfig(simulations=20), 0, progress=stop_at_the_second_report)
    assert reported[0] == 1 and 1 < reported[1] < 2000
    assert len(plan.legs) == reported[1] and plan.extras["interrupted"]
    assert plan.problem.steps == reported[1] and len(plan.extras["root_visits"]) == reported[1]


# -- tie-breaking ----------------------------------------------------------------------------------

LEFT, RIGHT = 1 << 13, 1 << 8  # the one-leg commands of legs 1 and 6 (of 14)


def _two_child_tree(q_left: float, q_right: float, visits=(3, 3)) -> M.Tree:
    """A root with two expanded children (legs 1 and 6) of the given values."""
    problem = Problem.make(10)
    s0 = problem.initial_state()
    tree = M.new_tree(s0, 0, 8, problem.n_cirri, problem.n_cirri, 0)
    tree.n_legal[0], tree.n_children[0], tree.n_open[0] = 2, 2, 0
    for idx, (command, q, v) in enumerate(((LEFT, q_left, visits[0]), (RIGHT, q_right, visits[1])), start=1):
        tree.commands[0, idx - 1], tree.children[0, idx - 1] = command, idx
        tree.parent[idx], tree.action[idx], tree.visits[idx], tree.n_children[idx] = 0, command, v, 0
        tree.reward[idx], tree.value_sum[idx], tree.best_return[idx] = 0.0, q * v, q
    tree.visits[0] = sum(visits)
    return tree


def _settings(**config):
    return settings_for(Problem.make(10), MCTSConfig(gamma=1.0, **config))


def _choose(tree: M.Tree, final_mode: int, rng) -> int:
    """The root's command by ``final_mode`` (gamma 1)."""
    cfg = _settings()
    return int(M.choose(tree, 0, final_mode, cfg, general_loop(cfg), rng))


@pytest.mark.parametrize("final_mode", [M.FINAL_VISITS, M.FINAL_VALUE, M.FINAL_BEST])
def test_a_constructed_tie_in_the_final_choice_is_broken_both_ways(final_mode):
    tree = _two_child_tree(0.5, 0.5)
    picks = {_choose(tree, final_mode, make_rng(s)) for s in range(40)}
    assert picks == {LEFT, RIGHT}
    # and a real difference is never overruled by chance (visits are equal: compare values there)
    tree = _two_child_tree(0.5, 0.5 + 1e-12)
    by_value = M.FINAL_VALUE if final_mode == M.FINAL_VISITS else final_mode
    picks = {_choose(tree, by_value, make_rng(s)) for s in range(40)}
    assert picks == {RIGHT}


@pytest.mark.parametrize("use_max", [False, True])
def test_a_constructed_tie_in_selection_is_broken_both_ways(use_max):
    tree = _two_child_tree(0.5, 0.5)
    cfg = _settings(backup="max" if use_max else "mean")
    picks = {M.ucb_child(tree, 0, 1.0, cfg, make_rng(s), np.empty(14)) for s in range(40)}
    assert picks == {1, 2}


def test_ties_at_the_root_vary_the_first_command_across_seeds():
    # depth 1 with a zero leaf: every command has the same value (a command moves the cell only two
    # steps later), so the first command is a pure tie
    config = MCTSConfig(depth=1, leaf="zero", simulations=30)
    first = {int(mcts_plan(Problem.make(1), config, s).legs[0]) for s in range(30)}
    assert len(first) >= 5


# -- subtree reuse -----------------------------------------------------------------------------------

def _searched_tree(sims=300, seed=3, steps=12):
    problem = Problem.make(steps)
    config = MCTSConfig()
    values = value_args(problem, config)
    search = M.SearchTree(problem, sims + 1, problem.initial_state(), 0, 0)
    search.n_nodes = int(M.simulate(search.tree, 1, 0, sims, problem.kernel_params(), settings_for(problem, config),
                                    make_rng(seed), scratch_for(problem, values[0]), *values))
    return problem, search


def _subtree(tree: M.Tree, root):
    """Nodes below ``root`` as {path of commands: (visits, value_sum, best_return, reward, step, state)}."""
    out, stack = {}, [(root, ())]
    while stack:
        node, path = stack.pop()
        out[path] = (int(tree.visits[node]), float(tree.value_sum[node]), float(tree.best_return[node]),
                     float(tree.reward[node]) if path else None, int(tree.step[node]), tree.states[node].copy())
        for j in range(tree.n_children[node]):
            if tree.children[node, j] >= 0:
                stack.append((int(tree.children[node, j]), path + (int(tree.commands[node, j]),)))
    return out


def test_reusing_the_subtree_keeps_exactly_the_statistics_of_a_search_from_that_snapshot():
    problem, search = _searched_tree()
    cfg = settings_for(problem, MCTSConfig())
    command = int(M.choose(search.tree, 0, M.FINAL_BEST, cfg, general_loop(cfg), make_rng(0)))
    child = int(child_of(search.tree, 0, command))
    before = _subtree(search.tree, child)
    search.n_nodes = int(reroot(search.tree, child, search.spare, search.queue))
    search.swap()
    after = _subtree(search.tree, 0)
    assert search.n_nodes == len(before) > 10
    assert before.keys() == after.keys()
    prm = problem.kernel_params()
    snapshot = after[()][5]
    for path, (visits, wsum, best, reward, step, state) in after.items():
        b = before[path]
        assert (visits, wsum, best, step) == b[:3] + (b[4],)
        np.testing.assert_array_equal(state, b[5])
        # the node's state and reward are what stepping the new root's snapshot along the path gives
        s = snapshot.copy()
        r = None
        for command in path:
            r = domain_execute(s, command, np.zeros(problem.n_cirri), prm)
        np.testing.assert_array_equal(s, state)
        if path:
            assert r == reward
    # statistics are self-consistent from the new root: visits add up, best_return is the max backup
    for path, (visits, wsum, best, reward, step, state) in after.items():
        kids = [after[p] for p in after if len(p) == len(path) + 1 and p[:-1] == path]
        assert visits >= sum(k[0] for k in kids)
        if kids:
            assert best >= max(k[3] + k[2] for k in kids) - 1e-12
    assert search.tree.parent[0] == M.NO_NODE


# -- result files through the CLI -----------------------------------------------------------------------

def _run(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_mcts_result_files_replay_parse_and_animate(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = _run(["mcts", "--steps", "8", "--seed", "2", "--out", str(out)], capsys)
    assert code == 0
    assert stdout.count("\n") == 1 and "distance_x" in stdout
    result = json.loads((out / "result.json").read_text())
    for key in ("legs", "distance_x", "x", "y", "theta", "planner", "settings", "rules", "params", "geometry",
                "seed", "version", "search_seconds"):
        assert key in result
    assert result["planner"] == "mcts" and result["settings"]["depth"] == 4 and result["seed"] == 2
    # replaying the legs through `walker simulate` reproduces distance_x
    code, stdout, _ = _run(["simulate", "--legs", ",".join(map(str, result["legs"])), "--format", "json"], capsys)
    assert code == 0 and json.loads(stdout)["distance_x"] == result["distance_x"]
    # sequence.txt parses back
    seq = parse_sequence((out / "sequence.txt").read_text())
    assert seq["planner"] == "MCTS" and seq["legs"] == result["legs"]
    traj = simulate(result["legs"])
    assert seq["states"] == traj.modes[:-1].tolist()
    np.testing.assert_allclose(np.array(seq["coordinates"]),
                               np.stack([traj.x - traj.x[0], traj.y - traj.y[0]], axis=1), atol=5e-7)
    # coordinates.csv has T+1 rows with the gait states
    rows = (out / "coordinates.csv").read_text().splitlines()
    assert rows[0] == "step,x,y,theta,gait_state,command_into_row" and len(rows) == 8 + 2
    assert [int(r.split(",")[4]) for r in rows[1:]] == result["gait_states"]
    # the GIF has one frame per state: the start and one per step
    from PIL import Image
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 8 + 1
    for name in ("trajectory.png", "gait_diagram.png"):
        assert (out / name).stat().st_size > 1000


def test_same_seed_gives_byte_identical_result_files(tmp_path, capsys):
    for name in ("a", "b"):
        assert _run(["mcts", "--steps", "6", "--seed", "5", "--out", str(tmp_path / name)], capsys)[0] == 0
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "b").iterdir())
    assert {"result.json", "sequence.txt", "coordinates.csv", "animation.gif"} <= set(files)
    for name in files:
        a, b = (tmp_path / "a" / name).read_bytes(), (tmp_path / "b" / name).read_bytes()
        if name == "result.json":  # the measured search time is the one field that may differ
            ja, jb = json.loads(a), json.loads(b)
            ja.pop("search_seconds"), jb.pop("search_seconds")
            assert ja == jb
            continue
        assert a == b, name


def test_a_previous_run_is_never_overwritten_silently(tmp_path, capsys):
    out = tmp_path / "run"
    assert _run(["random", "--steps", "5", "--out", str(out), "--no-animation"], capsys)[0] == 0
    code, _, err = _run(["random", "--steps", "5", "--out", str(out), "--no-animation"], capsys)
    assert code == 2 and "previous run" in err and err.count("\n") == 1
    assert _run(["random", "--steps", "5", "--out", str(out), "--no-animation", "--overwrite"], capsys)[0] == 0


def test_default_output_folders_are_new_each_time(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert _run(["greedy", "--steps", "5", "--no-animation"], capsys)[0] == 0
    folders = sorted(p.name for p in (tmp_path / "outputs").iterdir())
    assert folders == ["greedy_larson14_k1_lagged_steps5_seed0", "greedy_larson14_k1_lagged_steps5_seed0-2"]


@pytest.mark.parametrize("argv, needle", [
    (["mcts", "--depth", "0"], "depth"),
    (["mcts", "--steps", "-3"], "steps"),
    (["mcts", "--simulations", "0"], "simulations"),
    (["mcts", "--time-budget", "0"], "time budget"),
    (["mcts", "--leaf", "oracle"], "leaf"),
    (["mcts", "--gamma", "1.5"], "gamma"),
    (["mcts", "--plan-completion", "maybe"], "plan completion"),
    (["mcts", "--candidates", "-1"], "candidates"),
    (["beam", "--width", "0"], "width"),
    (["greedy", "--score", "psychic"], "score"),
    (["annealing", "--steps", "5"], "annealing"),
    (["mcts", "--geometry", "/no/such/layout.txt"], "layout.txt"),
    (["beam", "--min-attached", "-1"], "min-attached"),
    (["random", "--fps", "0"], "fps"),
])
def test_bad_options_exit_2_with_one_line(argv, needle, capsys, tmp_path):
    code, _, err = _run(argv + ["--out", str(tmp_path / "x")] if argv[0] != "annealing" else argv, capsys)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("walker: error:")
    assert needle in err
    assert "Traceback" not in err


def test_unreadable_geometry_is_named(tmp_path, capsys):
    bad = tmp_path / "broken.txt"
    bad.write_text("{ a [1, 2] }\n{ b [3, x] }\n")
    code, _, err = _run(["mcts", "--geometry", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "broken.txt:2" in err


def test_result_files_are_ordinary_files_not_owner_only(tmp_path, capsys):
    import os
    mask = os.umask(0o022)
    try:
        assert _run(["random", "--steps", "4", "--out", str(tmp_path / "r"), "--no-animation"], capsys)[0] == 0
    finally:
        os.umask(mask)
    for name in ("result.json", "sequence.txt", "coordinates.csv", "trajectory.png"):
        assert (tmp_path / "r" / name).stat().st_mode & 0o777 == 0o644, name


def test_a_reliable_search_step_succeeds_whatever_its_scratch_held():
    """``domain_step`` with ``p_switch = 1`` draws nothing, yet a chance node may have left a failed
    toggle's mark (a uniform >= 1) in the shared scratch: every commanded toggle must still succeed,
    as ``domain_execute`` with zero draws does (this once broke ``--chance`` one-leg results)."""
    from gait_search.domain import domain_step
    from walker.physics import gait_state_of

    problem = Problem.make(5, params=WalkerParams(p_switch=0.8))
    n, prm, rng = problem.n_cirri, problem.reliable_kernel_params(), make_rng(0)
    for command in [leg_bit(i + 1, n) for i in range(n)] + [0b10101010101010, (1 << n) - 1]:
        marked, clean = problem.initial_state(), problem.initial_state()
        gain = domain_step(marked, np.int64(command), prm, rng, np.full(n, 1.0))  # every entry a failure mark
        assert gain == domain_execute(clean, np.int64(command), np.zeros(n), prm)
        assert np.array_equal(marked, clean) and gait_state_of(marked) == command  # all toggled, from all attached
