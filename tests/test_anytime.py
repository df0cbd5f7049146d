"""Closed-loop planners (re-planning from the real outcome when commands may fail) and the fortified MCTS."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.errors import WalkerInputError
from walker.gait import encode
from walker.model import simulate, toggle_draws
from walker.params import PRM_P_SWITCH, WalkerParams
from gait_search.beam import beam_search, greedy_plan
from gait_search.domain import NO_LEG, Problem
from gait_search.mcts import MCTSConfig, mcts_plan
from gait_search.mcts.incumbent import replan_incumbent
from gait_search.mcts.planner import INCUMBENT_STREAM
from gait_search.reference import BEST_KNOWN
from gait_search.rng import make_rng
from tests.test_search import assert_obeys

UNRELIABLE = WalkerParams(p_switch=0.8)


@pytest.mark.parametrize("planner", [lambda p, s: greedy_plan(p, seed=s), lambda p, s: beam_search(p, 30, s)])
@pytest.mark.parametrize("seed", [0, 3])
def test_closed_loop_runs_replay_from_the_seed_and_obey_the_rules(planner, seed):
    problem = Problem.make(40, params=UNRELIABLE)
    plan = planner(problem, seed)
    assert len(plan.legs) == 40
    assert_obeys(plan, problem.rules)
    replay = simulate(plan.legs, problem.geometry, problem.params, seed=seed)
    np.testing.assert_array_equal(replay.x, plan.trajectory.x)
    # it re-plans on failed toggles only: at least once (the first plan), at most once more per failure
    failures = int((toggle_draws(problem.params, 40, seed) >= UNRELIABLE.p_switch).sum())
    assert failures > 0
    assert 2 <= plan.extras["replans"] <= 1 + failures


def test_closed_loop_greedy_walks_nearly_as_far_as_with_reliable_commands():
    # open loop, a failed toggle derails the rest of the plan (2.7-5.1 in 100 steps at p_switch 0.8)
    reliable = greedy_plan(Problem.make(60), seed=1).distance_x
    unreliable = greedy_plan(Problem.make(60, params=UNRELIABLE), seed=1).distance_x
    assert unreliable > 0.8 * reliable > 0


def test_reliable_commands_plan_once_with_no_replanning():
    plan = beam_search(Problem.make(20), 50, 0)
    assert "replans" not in plan.extras
    assert plan.distance_x == beam_search(Problem.make(20), 50, 0).distance_x


# --- MCTS: the fortified rollout (an incumbent complete plan; the search proposes, plans decide) ---


def _completed(problem, legs0, seed=0):
    """complete_plan from the initial state: (0-based legs played, their return)."""
    legs = np.array(legs0, np.int64)
    rules = problem.rules
    value = replan_incumbent(problem.initial_state(), 0, problem.steps, NO_LEG, legs, problem.kernel_params(),
                             rules.min_attached, rules.no_repeat, make_rng(seed, INCUMBENT_STREAM))
    return legs, value


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(-1, 13), min_size=12, max_size=12))
def test_a_completed_plan_is_legal_and_its_return_is_exact(given_legs):
    # any command list (illegal entries included) is kept while legal, then completed greedily
    problem = Problem.make(12)
    legs, value = _completed(problem, given_legs)
    traj = simulate(legs + 1, problem.geometry, problem.params)
    assert value == pytest.approx(traj.distance_x, abs=1e-12)
    previous = None
    for t, leg in enumerate(legs + 1):  # the rules take 1-based legs
        assert problem.rules.is_legal(encode(traj.modes[t]), previous, int(leg), problem.n_cirri)
        previous = int(leg)
    kept = 0
    while kept < 12 and legs[kept] == given_legs[kept]:
        kept += 1
    if kept < 12 and given_legs[kept] >= 0:  # the first change is a command that was illegal there
        state = encode(traj.modes[kept])
        prev = None if kept == 0 else int(legs[kept - 1]) + 1
        assert not problem.rules.is_legal(state, prev, given_legs[kept] + 1, problem.n_cirri)


@pytest.mark.parametrize("steps", [20, 40])
@pytest.mark.parametrize("seed", [0, 5])
def test_fortified_mcts_is_never_worse_than_the_greedy_plan_it_starts_from(steps, seed):
    problem = Problem.make(steps)
    _, greedy_value = _completed(problem, np.full(steps, -1), seed)
    plan = mcts_plan(problem, MCTSConfig(simulations=50), seed)
    assert plan.distance_x >= greedy_value - 1e-12


def test_both_plan_completions_find_the_exact_10_step_optimum_at_full_depth():
    problem = Problem.make(10)
    for completion in ("greedy", "none"):
        plan = mcts_plan(problem, MCTSConfig(depth=10, simulations=20000, plan_completion=completion), 0)
        assert plan.distance_x == BEST_KNOWN[10], completion


def test_plan_completion_none_is_the_search_without_the_incumbent():
    problem = Problem.make(15)
    old = mcts_plan(problem, MCTSConfig(plan_completion="none"), 3)
    new = mcts_plan(problem, MCTSConfig(), 3)
    assert "plan_improvements" not in old.extras and new.extras["plan_improvements"] >= 0
    assert old.settings["plan_completion"] == "none"
    again = mcts_plan(problem, MCTSConfig(plan_completion="none"), 3)
    np.testing.assert_array_equal(old.legs, again.legs)


@pytest.mark.parametrize("seed", [0, 3])
def test_closed_loop_mcts_runs_replay_from_the_seed_and_obey_the_rules(seed):
    problem = Problem.make(40, params=UNRELIABLE)
    plan = mcts_plan(problem, MCTSConfig(simulations=30), seed)
    assert len(plan.legs) == 40
    assert_obeys(plan, problem.rules)
    replay = simulate(plan.legs, problem.geometry, problem.params, seed=seed)
    assert replay.distance_x == plan.distance_x
    assert (toggle_draws(problem.params, 40, seed) >= UNRELIABLE.p_switch).any()


# -- sweeps of the model parameters (the robustness study: --vary p_switch=...) -------------------------

def test_a_p_switch_sweep_runs_each_cell_on_its_model_and_resumes(tmp_path):
    from gait_search.sweep import run_sweep

    kwargs = dict(planner="greedy", variable="p_switch", values=["0.8", "1"], seeds=[0, 1], steps=12,
                  out_dir=tmp_path, workers=1)
    result = run_sweep(**kwargs)
    assert result.header[:4] == ["p_switch", "seed", "distance_x", "search_seconds"]
    assert result.header.count("p_switch") == 1  # the swept parameter is not repeated among the fixed ones
    assert [(r["p_switch"], r["seed"]) for r in result.rows] == [("0.8", "0"), ("0.8", "1"), ("1.0", "0"), ("1.0", "1")]
    for cell in result.cells():
        params = WalkerParams(p_switch=cell["value"])
        plan = greedy_plan(Problem.make(12, params=params), seed=cell["seed"])
        assert cell["distance_x"] == plan.distance_x
        replay = simulate(plan.legs, params=params, seed=cell["seed"])  # walker simulate --p-switch P --seed S
        assert replay.x[-1] - replay.x[0] == pytest.approx(cell["distance_x"], abs=1e-12)
    failing = [c["distance_x"] for c in result.cells() if c["value"] == 0.8]
    reliable = [c["distance_x"] for c in result.cells() if c["value"] == 1.0]
    assert failing != reliable  # the toggles did fail in the p_switch = 0.8 cells
    again = run_sweep(**kwargs)
    assert (again.computed, again.skipped) == (0, 4)
    with pytest.raises(WalkerInputError, match="steps=12 .*steps=13"):
        run_sweep(**dict(kwargs, steps=13))


def test_model_sweeps_are_typed_and_validated_before_any_output(tmp_path):
    from gait_search.sweep import run_sweep
    from gait_search.sweep.run import convert_value, sweep_variables

    assert convert_value("beam", "eta", "25") == 25.0 and convert_value("beam", "detachment", "all") == "all"
    assert {"p_switch", "eta", "spring_constant", "detachment"} <= set(sweep_variables("random"))
    with pytest.raises(WalkerInputError, match="p_switch is a probability"):
        run_sweep("greedy", "p_switch", ["0.5", "1.5"], [0], 5, out_dir=tmp_path / "bad", workers=1)
    with pytest.raises(WalkerInputError, match="detachment rule"):
        run_sweep("greedy", "detachment", ["all", "some"], [0], 5, out_dir=tmp_path / "bad", workers=1)
    with pytest.raises(WalkerInputError, match="eta must be a number"):
        run_sweep("greedy", "eta", ["fast"], [0], 5, out_dir=tmp_path / "bad", workers=1)
    assert not (tmp_path / "bad").exists()
    rules = run_sweep("greedy", "detachment", ["commanded", "all"], [0], 8, out_dir=tmp_path / "rule", workers=1)
    assert [r["detachment"] for r in rules.rows] == ["all", "commanded"]


def test_a_planner_setting_sweep_keeps_every_model_column():
    from dataclasses import fields

    from walker.gait import GaitRules
    from gait_search import planners
    from gait_search.sweep import sweep_columns

    names = planners.get("mcts").settings() + ["steps"]
    header = sweep_columns("mcts", names, "depth", WalkerParams(), GaitRules())
    assert header == (["depth", "seed", "distance_x", "search_seconds", "planner"] + names[1:]
                      + ["geometry", "geometry_digest"] + [f.name for f in fields(WalkerParams)]
                      + list(GaitRules().to_dict()))


def test_walker_sweep_varies_p_switch_for_any_planner(cli, tmp_path):
    out = tmp_path / "sw"
    rc, stdout, err = cli("sweep", "--planner", "random", "--vary", "p_switch=0.5,1", "--seeds", "2", "--steps", "6",
                          "--workers", "1", "--out", out)
    assert rc == 0, err
    assert "4 computed" in stdout and (out / "sweep.png").stat().st_size > 0
    rc, stdout, err = cli("sweep", "--planner", "random", "--vary", "p_switch=2", "--out", tmp_path / "no")
    assert rc == 2 and err.strip() == "walker: error: --vary: p_switch is a probability and must lie in [0, 1], not 2.0"
    assert not (tmp_path / "no").exists()


# -- chance nodes for the toggle outcomes (0 < p_switch < 1) ---------------------------------------------

def test_chance_node_values_are_exact_expectations_over_the_toggle_outcome():
    from gait_search.domain import domain_committed, domain_execute, domain_legal
    from gait_search.mcts.chance import FAILS, SUCCEEDS, ChanceTree
    from gait_search.mcts.modes import LEAF_CODES
    from gait_search.mcts.tree import new_tree

    p, horizon = 0.7, 6
    problem = Problem.make(horizon, params=WalkerParams(p_switch=p))
    reliable = problem.kernel_params()
    reliable[PRM_P_SWITCH] = 1.0  # the outcomes are expanded explicitly
    state = problem.initial_state()
    for leg in (0, 5, 9):  # a few steps in, so that stretch and forces are under way
        domain_execute(state, leg, SUCCEEDS, reliable)
    rules = problem.rules
    tree = ChanceTree(new_tree(state, 3, 64, problem.n_cirri, rules.min_attached, rules.no_repeat, 9))
    tree.ensure(3000)
    tree.simulate(3000, reliable, p, horizon, MCTSConfig(depth=1), LEAF_CODES["committed"], rules, make_rng(0))
    mask = np.zeros(problem.n_cirri, np.bool_)
    domain_legal(state, 9, rules.min_attached, rules.no_repeat, mask)
    expected, luckier = {}, {}
    for leg in np.flatnonzero(mask):
        values = []
        for u in (SUCCEEDS, FAILS):
            s = state.copy()
            gain = domain_execute(s, leg, u, reliable)
            values.append(gain + domain_committed(s, reliable, horizon - 4))
        expected[leg] = p * values[0] + (1 - p) * values[1]
        luckier[leg] = max(values)
        assert tree.fail_child[tree.tree.children[0, leg]] >= 0  # both outcomes were expanded
    assert tree.tree.best_return[0] == pytest.approx(max(expected.values()), abs=1e-12)
    assert tree.choose(p, 1.0, make_rng(0)) == max(expected, key=expected.get)
    # a max backup over sampled outcomes would value a command by its luckier outcome: not the same here
    assert all(luckier[k] > expected[k] + 1e-9 for k in expected)


@pytest.mark.parametrize("completion", ["greedy", "none"])
def test_chance_nodes_replay_from_the_seed_and_leave_reliable_commands_alone(completion):
    problem = Problem.make(30, params=UNRELIABLE)
    plan = mcts_plan(problem, MCTSConfig(chance=True, plan_completion=completion, simulations=60), 2)
    assert len(plan.legs) == 30
    assert_obeys(plan, problem.rules)
    replay = simulate(plan.legs, problem.geometry, problem.params, seed=2)
    np.testing.assert_array_equal(replay.x, plan.trajectory.x)
    reliable = Problem.make(12)
    with_chance = mcts_plan(reliable, MCTSConfig(chance=True, plan_completion=completion, simulations=60), 1)
    without = mcts_plan(reliable, MCTSConfig(chance=False, plan_completion=completion, simulations=60), 1)
    assert list(with_chance.legs) == list(without.legs)
    np.testing.assert_array_equal(with_chance.trajectory.x, without.trajectory.x)
