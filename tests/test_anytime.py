"""Closed-loop beam and greedy: re-planning from the real outcome when commands may fail."""

from __future__ import annotations

import numpy as np
import pytest

from walker.model import simulate, toggle_draws
from walker.params import WalkerParams
from gait_search.beam import beam_search, greedy_plan
from gait_search.domain import Problem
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
