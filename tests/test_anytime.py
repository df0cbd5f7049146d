"""Closed-loop planners (re-planning from the real outcome when commands may fail) and the fortified MCTS."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.gait import encode
from walker.model import simulate, toggle_draws
from walker.params import WalkerParams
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
