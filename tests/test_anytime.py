"""Closed-loop planners (re-planning from the real outcome when commands may fail) and the fortified MCTS."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.errors import WalkerInputError
from walker.gait import encode
from walker.commands import toggle_draws
from walker.model import simulate
from walker.params import PRM_P_SWITCH, WalkerParams
from gait_search.beam import beam_search, greedy_plan
from walker.commands import simulate_commands
from walker.gait import GaitRules
from walker.layout import CX
from walker.physics import gait_state_of
from gait_search.domain import NO_COMMAND, Problem
from gait_search.mcts import MCTSConfig, mcts_plan
from gait_search.mcts.driver import INCUMBENT_STREAM, SearchTree, scratch_for, settings_for, value_args
from gait_search.mcts.incumbent import COMPLETION_WINDOW, UNPLANNED, complete_plan
from gait_search.mcts.search import simulate as run_simulations
from gait_search.mcts.tree import child_of
from gait_search.plan import execute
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
    failures = int((np.concatenate(toggle_draws(problem.params.p_switch, [1] * 40, np.random.default_rng(seed))) >= UNRELIABLE.p_switch).sum())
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


def _kernel_args(problem, config=None, p_chance=0.0):
    """(settings, scratch, value args) of the MCTS kernels on ``problem``."""
    config = config or MCTSConfig()
    values = value_args(problem, config)
    return settings_for(problem, config, p_chance), scratch_for(problem, values[0]), values


def _completed(problem, commands0, seed=0):
    """complete_plan from the initial state: (commands played, their return)."""
    plan = np.array(commands0, np.int64)
    cfg, scratch, _ = _kernel_args(problem)
    state = problem.initial_state()
    rings = np.empty((COMPLETION_WINDOW + 1, state.shape[0])), np.empty(COMPLETION_WINDOW + 1)  # (its trace)
    value = complete_plan(state, 0, NO_COMMAND, plan, problem.steps, problem.kernel_params(), cfg,
                          make_rng(seed, INCUMBENT_STREAM), scratch, *rings, np.zeros(1, np.int64))
    return plan, value


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(-1, 13), min_size=12, max_size=12), st.sampled_from([1, 14]))
def test_a_completed_plan_is_legal_and_its_return_is_exact(given_legs, max_legs):
    # any command list (illegal entries included) is kept while legal, then completed greedily
    problem = Problem.make(12, rules=GaitRules(3, True, max_legs))
    given = [UNPLANNED if leg < 0 else 1 << (13 - leg) for leg in given_legs]
    commands, value = _completed(problem, given)
    traj = execute(problem, "test", {}, commands, None, 0.0).trajectory
    assert value == pytest.approx(traj.distance_x, abs=1e-12)
    previous = 0
    for t, command in enumerate(commands):
        assert problem.rules.is_legal(encode(traj.modes[t]), int(command), previous, problem.n_cirri)
        previous = int(command)
    kept = 0
    while kept < 12 and commands[kept] == given[kept]:
        kept += 1
    if kept < 12 and given[kept] != UNPLANNED:  # the first change is a command that was illegal there
        prev = 0 if kept == 0 else int(commands[kept - 1])
        assert not problem.rules.is_legal(encode(traj.modes[kept]), given[kept], prev, problem.n_cirri)


@pytest.mark.parametrize("steps", [20, 40])
@pytest.mark.parametrize("seed", [0, 5])
def test_fortified_mcts_is_never_worse_than_the_greedy_plan_it_starts_from(steps, seed):
    problem = Problem.make(steps)
    _, greedy_value = _completed(problem, np.full(steps, UNPLANNED), seed)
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


@pytest.mark.parametrize("max_legs", [1, 14])
@pytest.mark.parametrize("chance", [False, True])
def test_closed_loop_mcts_replays_through_simulate_at_every_cap(max_legs, chance):
    """The real steps draw the world's toggles by the one draw rule, so ``walker simulate --seed`` replays them."""
    problem = Problem.make(15, params=UNRELIABLE, rules=GaitRules(3, True, max_legs))
    plan = mcts_plan(problem, MCTSConfig(simulations=30, chance=chance), 4)
    previous = 0
    for t, command in enumerate(plan.commands.tolist()):  # legal where the walker really was (a failed
        assert problem.rules.is_legal(encode(plan.trajectory.modes[t]), command, previous, 14)  # attach may
        previous = command  # leave fewer cirri attached than the rules planned for)
    states = simulate_commands(plan.commands, problem.geometry, problem.params, seed=4)
    assert states[-1, CX] - states[0, CX] == plan.distance_x


@pytest.mark.parametrize("seed", [0, 3])
def test_closed_loop_mcts_runs_replay_from_the_seed_and_obey_the_rules(seed):
    problem = Problem.make(40, params=UNRELIABLE)
    plan = mcts_plan(problem, MCTSConfig(simulations=30), seed)
    assert len(plan.legs) == 40
    assert_obeys(plan, problem.rules)
    replay = simulate(plan.legs, problem.geometry, problem.params, seed=seed)
    assert replay.distance_x == plan.distance_x
    assert (np.concatenate(toggle_draws(problem.params.p_switch, [1] * 40, np.random.default_rng(seed))) >= UNRELIABLE.p_switch).any()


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
    from gait_search import registry
    from gait_search.sweep import sweep_columns

    names = registry.get("mcts").settings() + ["steps"]
    header = sweep_columns("mcts", names, "depth", WalkerParams(), GaitRules())
    assert header == (["depth", "seed", "distance_x", "search_seconds", "planner"] + names[1:]
                      + ["geometry", "geometry_digest"] + [f.name for f in fields(WalkerParams)]
                      + list(GaitRules().to_dict()) + ["row_check"])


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

def _chance_tree(problem, p, sims=3000):
    """A depth-1 chance search of ``sims`` simulations, three commands into the walk (the outcomes
    are expanded explicitly: the tree steps with reliable commands)."""
    from gait_search.domain import domain_execute

    reliable = problem.kernel_params()
    reliable[PRM_P_SWITCH] = 1.0
    state = problem.initial_state()
    n = problem.n_cirri
    for leg in (0, 5, 9):  # a few steps in, so that stretch and forces are under way
        domain_execute(state, 1 << (n - 1 - leg), np.zeros(n), reliable)
    cfg, scratch, values = _kernel_args(problem, MCTSConfig(depth=1, chance=True), p)
    search = SearchTree(problem, 64, state, 3, 1 << (n - 1 - 9))
    search.ensure(sims)
    search.n_nodes = int(run_simulations(search.tree, 1, 0, sims, reliable, cfg, make_rng(0), scratch, *values))
    return search, state, reliable, cfg


def _outcome_values(problem, state, command, reliable, horizon):
    """{failed legs: the return of ``command`` with those toggles failed} over every outcome."""
    from gait_search.domain import domain_committed, domain_execute

    n = problem.n_cirri
    legs = [i for i in range(n) if command >> (n - 1 - i) & 1]
    out = {}
    for k in range(1 << len(legs)):
        failed = sum(1 << (n - 1 - legs[j]) for j in range(len(legs)) if k >> j & 1)
        s = state.copy()
        gain = domain_execute(s, command, np.array([1.0 if failed >> (n - 1 - i) & 1 else 0.0 for i in legs] or [0.0]),
                              reliable)
        out[failed] = gain + domain_committed(s, reliable, horizon - 4)
    return out


def _expectation(values, command, n, p):
    return sum(v * np.prod([(1 - p) if f >> (n - 1 - i) & 1 else p for i in range(n) if command >> (n - 1 - i) & 1])
               for f, v in values.items())


def test_chance_node_values_are_exact_expectations_over_the_toggle_outcome():
    from gait_search.mcts.search import choose, general_loop

    p, horizon = 0.7, 6
    problem = Problem.make(horizon, params=WalkerParams(p_switch=p))
    search, state, reliable, cfg = _chance_tree(problem, p)
    tree = search.tree
    expected, luckier = {}, {}
    for command in problem.rules.legal_commands(int(gait_state_of(state)), 1 << 4, problem.n_cirri):
        values = _outcome_values(problem, state, command, reliable, horizon)
        expected[command] = _expectation(values, command, problem.n_cirri, p)
        luckier[command] = max(values.values())
        assert tree.next_outcome[child_of(search.tree, 0, command)] >= 0  # both outcomes were expanded
    assert tree.best_return[0] == pytest.approx(max(expected.values()), abs=1e-12)
    assert choose(tree, 0, 0, cfg, general_loop(cfg), make_rng(0)) == max(expected, key=expected.get)
    # a max backup over sampled outcomes would value a command by its luckier outcome: not the same here
    assert all(luckier[k] > expected[k] + 1e-9 for k in expected)


def test_chance_nodes_of_joint_commands_value_every_outcome_of_every_toggle():
    """Under a cap of two legs a command has up to four outcomes (each toggle fails or not); a
    command whose outcomes are all expanded is valued at their exact expectation."""
    from gait_search.mcts.chance import chance_q

    p, horizon = 0.7, 6
    problem = Problem.make(horizon, params=WalkerParams(p_switch=p), rules=GaitRules(3, True, 2))
    search, state, reliable, cfg = _chance_tree(problem, p)
    tree, n = search.tree, problem.n_cirri
    checked = 0
    for j in range(int(tree.n_children[0])):
        c = int(tree.children[0, j])
        command = int(tree.action[c])
        outcomes, o = [], c
        while o >= 0:
            outcomes.append(int(tree.failed[o]))
            o = int(tree.next_outcome[o])
        assert len(set(outcomes)) == len(outcomes) and outcomes[0] == 0  # each outcome once, success first
        if len(outcomes) == 1 << bin(command).count("1") and bin(command).count("1") == 2:
            expected = _expectation(_outcome_values(problem, state, command, reliable, horizon), command, n, p)
            assert chance_q(tree, c, p, 1.0) == pytest.approx(expected, abs=1e-12)
            checked += 1
    assert checked >= 3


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
