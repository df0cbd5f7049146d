"""Joint commands in the planners (issue 9): the legal set, uniform legal draws, beam / greedy / random."""

from __future__ import annotations

from collections import Counter

import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gait_search import beam, joint
from gait_search.baselines import random_plan
from gait_search.beam import beam_search, greedy_plan
from gait_search.configs import GreedyConfig
from gait_search.domain import Problem
from gait_search.rng import make_rng
from walker import layout
from walker.commands import is_legal, simulate_commands
from walker.gait import GaitRules, encode
from walker.params import WalkerParams


def grid63():
    return joint.grid_geometry(7, 9)


def rule_args(rules: GaitRules):
    return rules.min_attached, rules.no_repeat, rules.max_legs


def assert_legal_and_replays(plan):
    """Every command obeys the generalised rules in the state the walker really was in, and
    ``simulate_commands`` with the plan's seed reproduces the trajectory bit for bit."""
    n, rules = plan.problem.n_cirri, plan.problem.rules
    assert plan.commands is not None and len(plan.commands) == plan.problem.steps
    previous = 0
    for t, command in enumerate(plan.commands):
        assert is_legal(encode(plan.trajectory.modes[t]), int(command), previous, n, *rule_args(rules)), t
        previous = int(command)
    states = simulate_commands(plan.commands, plan.problem.geometry, plan.problem.params, seed=plan.seed)
    np.testing.assert_array_equal(states[:, layout.CX], plan.trajectory.x)
    np.testing.assert_array_equal(layout.block(states, layout.MODE, n), plan.trajectory.modes)


@st.composite
def legal_set_cases(draw):
    n = draw(st.integers(3, 9))
    return (n, draw(st.integers(0, (1 << n) - 1)), draw(st.integers(0, (1 << n) - 1)), draw(st.integers(0, n)),
            draw(st.booleans()), draw(st.integers(1, n)))


@settings(max_examples=300, deadline=None)
@given(legal_set_cases())
def test_enumerated_legal_set_is_the_brute_force_filter_of_all_subsets(case):
    n, gait_state, previous, min_attached, no_repeat, max_legs = case
    out = np.empty(1 << n, np.int64)
    count = joint.legal_commands_into(gait_state, n, previous, min_attached, no_repeat, max_legs, out)
    brute = [c for c in range(1 << n) if is_legal(gait_state, c, previous, n, min_attached, no_repeat, max_legs)]
    assert out[:count].tolist() == brute


@settings(max_examples=100, deadline=None)
@given(legal_set_cases(), st.integers(0, 2**32))
def test_random_legal_commands_are_legal_and_none_only_when_the_set_is_empty(case, seed):
    n, gait_state, previous, min_attached, no_repeat, max_legs = case
    rng, binom = make_rng(seed), joint.binomial_table(n)
    any_legal = any(is_legal(gait_state, c, previous, n, min_attached, no_repeat, max_legs) for c in range(1 << n))
    for _ in range(20):
        c = joint.random_legal_command(gait_state, n, previous, min_attached, no_repeat, max_legs, binom, rng)
        if any_legal:
            assert is_legal(gait_state, int(c), previous, n, min_attached, no_repeat, max_legs)
        else:
            assert c == -1


def test_random_legal_command_is_uniform_over_the_legal_set():
    n, gait_state, previous, rules = 7, 0b0110010, 0b0000001, (3, True, 4)
    legal = [c for c in range(1 << n) if is_legal(gait_state, c, previous, n, *rules)]
    rng, binom, draws = make_rng(5), joint.binomial_table(n), 40 * len(legal) * 25
    counts = Counter(int(joint.random_legal_command(gait_state, n, previous, *rules, binom, rng)) for _ in range(draws))
    assert set(counts) == set(legal)
    expected = draws / len(legal)
    chi2 = sum((counts[c] - expected) ** 2 / expected for c in legal)
    assert chi2 < len(legal) + 6 * np.sqrt(2 * len(legal))  # mean dof, sd sqrt(2 dof): 6 sd


def test_no_table_over_the_commands_of_a_large_walker():
    assert joint.max_children(63) < 1000 and joint.max_children(17) < 1000
    assert joint.max_children(14) == 1 << 14


@pytest.mark.parametrize("p_switch", [1.0, 0.7])
@pytest.mark.parametrize("make", [lambda p, s: beam_search(p, 5, s), lambda p, s: greedy_plan(p, seed=s),
                                  lambda p, s: random_plan(p, seed=s)], ids=["beam", "greedy", "random"])
def test_joint_plans_obey_the_rules_and_replay(make, p_switch):
    for max_legs in (2, 14):
        problem = Problem.make(12, params=WalkerParams(p_switch=p_switch), rules=GaitRules(max_legs=max_legs))
        plan = make(problem, 3)
        assert_legal_and_replays(plan)
        assert max(bin(int(c)).count("1") for c in plan.commands) <= max_legs
        if p_switch < 1 and plan.planner != "random":
            assert plan.extras["replans"] >= 1


@pytest.mark.parametrize("make", [lambda p: beam_search(p, 3, 0), lambda p: greedy_plan(p, seed=0),
                                  lambda p: random_plan(p, seed=0)], ids=["beam", "greedy", "random"])
def test_joint_planners_run_on_63_cirri(make):
    problem = Problem.make(4, grid63(), WalkerParams(eta=90.0), GaitRules(max_legs=63))
    plan = make(problem)
    assert_legal_and_replays(plan)
    assert plan.distance_x > 0


def test_joint_kernels_with_one_leg_per_command_are_the_one_leg_greedy():
    """The joint kernels restricted to ``max_legs = 1`` (lowest-leg ties on both sides) give exactly the
    one-leg lag-aware greedy gait: the same scores, the same legs, the same distance."""
    problem = Problem.make(30)
    commands, _ = beam._joint_search(problem, 1, beam.LAG, False, make_rng(0))
    assert all(bin(int(c)).count("1") == 1 for c in commands)
    legs = [problem.n_cirri + 1 - int(c).bit_length() for c in commands]  # one-leg masks -> 1-based legs
    one_leg = greedy_plan(problem, GreedyConfig("lagged", "lowest"), 0)
    assert legs == one_leg.legs.tolist()
    assert simulate_commands(commands)[-1, layout.CX] == one_leg.trajectory.x[-1]


def test_max_legs_one_keeps_the_one_leg_planners():
    for make in (lambda p: beam_search(p, 20, 1), lambda p: greedy_plan(p, seed=1), lambda p: random_plan(p, seed=1)):
        plan = make(Problem.make(15, rules=GaitRules(max_legs=1)))
        assert plan.commands is None and plan.legs.min() >= 1


def test_beam_scores_do_not_depend_on_the_thread_count():
    problem = Problem.make(8, rules=GaitRules(max_legs=14))
    before = numba.get_num_threads()
    try:
        runs = []
        for threads in (1, before):
            numba.set_num_threads(threads)
            runs.append(beam_search(problem, 4, 2).commands.tolist())
    finally:
        numba.set_num_threads(before)
    assert runs[0] == runs[1]


def test_joint_beam_reaches_the_best_known_20_step_gait():
    plan = beam_search(Problem.make(20, rules=GaitRules(max_legs=14)), 10, 0)
    assert plan.distance_x >= 7.1198  # best known 7.1233 (issue 9); one leg at a time: 2.6454
