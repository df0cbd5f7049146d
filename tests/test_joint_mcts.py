"""Joint-command MCTS (gait_search.mcts.joint): legal plans, exact replay, reproducibility, a tree
that grows by progressive widening and never by 2^N, and the best known joint gait."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.commands import is_legal, simulate_commands
from walker.gait import GaitRules
from walker.geometry import Geometry
from walker.layout import MODE, block
from walker.params import WalkerParams
from walker.physics import command_legal, gait_state_of
from gait_search.configs import MCTSConfig
from gait_search.domain import Problem
from gait_search.joint import grid_geometry
from gait_search.mcts.joint import JointSearch, JointSearchTree, joint_mcts_plan
from gait_search.mcts.joint_tree import (NO_COMMAND, NO_NODE, PW_ALPHA, PW_K, P_FLOOR, TEMPERATURE, Z_MAX,
                                         best_subset, greedy_command, marginals_into, project, sample_command)
from gait_search.rng import make_rng

BEST_KNOWN_20 = 7.1233  # issue 9: larson14, 20 steps, every leg may move, by independent beam search


# the 63-cirrus grid needs eta scaled with N: the default N k / eta = 63 * 2 / 20 = 6.3 >= 2 is
# explicitly unstable; eta = 20 * 63 / 14 = 90 keeps larson14's ratio 1.4
GRID_PARAMS = WalkerParams(eta=90.0)
# issue 9: larson14, 20 steps, best known with --max-legs 2 / 3 / 4 (independent beam search)
CAPPED_BEST_20 = {2: 5.266, 3: 5.810, 4: 6.620}


def grid63() -> Geometry:
    return grid_geometry(7, 9)


def gait_states(plan) -> list[int]:
    modes = plan.trajectory.modes
    return [int("".join(str(int(m)) for m in row), 2) for row in modes]


def assert_obeys_rules(plan) -> None:
    rules, n = plan.problem.rules, plan.problem.n_cirri
    states = gait_states(plan)
    previous = 0
    assert len(plan.commands) == plan.problem.steps
    for t, command in enumerate(plan.commands.tolist()):
        assert is_legal(states[t], command, previous, n, rules.min_attached, rules.no_repeat, rules.max_legs), t
        previous = command


@pytest.mark.parametrize("max_legs, p_switch", [(14, 1.0), (14, 0.7), (3, 1.0), (2, 0.5)])
def test_plans_obey_the_generalised_rules_and_replay(max_legs, p_switch):
    problem = Problem.make(25, params=WalkerParams(p_switch=p_switch), rules=GaitRules(3, True, max_legs))
    plan = joint_mcts_plan(problem, MCTSConfig(simulations=40), seed=5)
    assert_obeys_rules(plan)
    assert max(bin(c).count("1") for c in plan.commands.tolist()) <= max_legs
    # the closed loop executed the very draws the replay uses: the same walk, to the last bit
    assert plan.extras["executed_x"] == plan.distance_x
    states = simulate_commands(plan.commands, problem.geometry, problem.params, seed=5)
    assert np.array_equal(block(states, MODE, 14).astype(np.uint8), plan.trajectory.modes)


def test_same_seed_same_plan():
    problem = Problem.make(15, params=WalkerParams(p_switch=0.8), rules=GaitRules(3, True, 14))
    a = joint_mcts_plan(problem, MCTSConfig(simulations=30), seed=11)
    b = joint_mcts_plan(problem, MCTSConfig(simulations=30), seed=11)
    assert a.commands.tolist() == b.commands.tolist() and a.distance_x == b.distance_x


def test_reaches_the_best_known_joint_gait():
    """The default settings find the best known 20-step joint gait on larson14 (within 0.1%)."""
    plan = joint_mcts_plan(Problem.make(20, rules=GaitRules(3, True, 14)), MCTSConfig(), seed=0)
    assert plan.distance_x >= 0.999 * BEST_KNOWN_20
    assert any(bin(c).count("1") > 1 for c in plan.commands.tolist())  # it does use joint commands


def test_time_budget_mode_and_no_incumbent():
    problem = Problem.make(6, rules=GaitRules(3, True, 14))
    plan = joint_mcts_plan(problem, MCTSConfig(time_budget=0.01, plan_completion="none", leaf="greedy"), seed=1)
    assert_obeys_rules(plan)
    assert all(v > 0 for v in plan.extras["root_visits"])


def children_of(tree, node) -> list[int]:
    out, c = [], int(tree.first_child[node])
    while c != NO_NODE:
        out.append(c)
        c = int(tree.next_sibling[c])
    return out


def test_tree_grows_by_widening_on_63_cirri_without_2n_memory():
    problem = Problem.make(20, geometry=grid63(), params=GRID_PARAMS, rules=GaitRules(3, True, 63))
    search = JointSearch(problem, MCTSConfig(depth=4))
    state = problem.initial_state()
    tree = JointSearchTree(16, state, 0, 0)
    tracemalloc.start()
    search.simulate(tree, 400, make_rng(0))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 * 2**20  # the whole tree: a few hundred nodes of 7N + N floats each
    t = tree.tree
    assert tree.n_nodes <= 401 and t.visits[0] == 400
    n = problem.n_cirri
    for node in range(tree.n_nodes):
        kids = children_of(t, node)
        assert len(kids) == t.n_children[node] <= math.ceil(PW_K * max(int(t.visits[node]), 1) ** PW_ALPHA)
        commands = [int(t.action[c]) for c in kids]
        assert len(set(commands)) == len(commands)  # a sample repeating a child adds none
        gait = int(gait_state_of(t.states[node]))
        for c in kids:
            assert t.parent[c] == node and t.step[c] == t.step[node] + 1
            assert command_legal(gait, n, t.action[c], t.action[node], 3, True, 63)
        if kids:  # every visit but the one that added a node went on to a child
            assert t.visits[node] == sum(int(t.visits[c]) for c in kids) + (node != 0)
    assert t.n_children[0] > 10  # the root widened well past its first (greedy) child


def test_63_cirrus_plan_beats_one_leg_mcts():
    from gait_search.mcts import mcts_plan

    geometry = grid63()
    assert GRID_PARAMS.instability(63) is None and GRID_PARAMS.stability_ratio(63) == pytest.approx(1.4)
    joint = joint_mcts_plan(Problem.make(8, geometry, GRID_PARAMS, GaitRules(3, True, 63)),
                            MCTSConfig(simulations=20), seed=0)
    assert_obeys_rules(joint)
    one_leg = mcts_plan(Problem.make(8, geometry, GRID_PARAMS), MCTSConfig(simulations=20), seed=0)
    assert joint.distance_x >= one_leg.distance_x > 0  # a stable layout: both walk forward, finitely


@pytest.mark.parametrize("cap", sorted(CAPPED_BEST_20))
def test_a_capped_search_reaches_the_capped_best_known(cap):
    """Under --max-legs 2 / 3 / 4 the default settings come within 1% of the issue's beam figures,
    far above one cirrus per step (every one-leg gait is legal under any cap)."""
    from gait_search.mcts import mcts_plan

    plan = joint_mcts_plan(Problem.make(20, rules=GaitRules(3, True, cap)), MCTSConfig(), seed=0)
    assert_obeys_rules(plan)
    assert plan.distance_x >= 0.99 * CAPPED_BEST_20[cap]
    assert plan.distance_x > mcts_plan(Problem.make(20), MCTSConfig(), seed=0).distance_x


def test_reroot_keeps_the_subtree_statistics():
    problem = Problem.make(10, rules=GaitRules(3, True, 14))
    search = JointSearch(problem, MCTSConfig())
    tree = JointSearchTree(16, problem.initial_state(), 0, 0)
    search.simulate(tree, 200, make_rng(2))
    child = max(children_of(tree.tree, 0), key=lambda c: tree.tree.visits[c])
    visits, best, state = int(tree.tree.visits[child]), float(tree.tree.best_return[child]), tree.tree.states[child]
    state = state.copy()
    tree.reroot(child)
    t = tree.tree
    assert t.visits[0] == visits and t.best_return[0] == best and np.array_equal(t.states[0], state)
    assert tree.n_nodes == len(list(iter_subtree(t, 0)))
    assert all(t.parent[c] == 0 for c in children_of(t, 0))


def iter_subtree(tree, node):
    yield node
    for c in children_of(tree, node):
        yield from iter_subtree(tree, c)


commands_14 = st.integers(0, (1 << 14) - 1)


@settings(max_examples=300, deadline=None)
@given(gait=commands_14, command=commands_14, previous=commands_14, min_attached=st.integers(0, 6),
       no_repeat=st.booleans(), max_legs=st.integers(1, 14),
       deltas=st.lists(st.floats(-1, 1), min_size=14, max_size=14))
def test_projection_is_legal_and_keeps_legal_commands(gait, command, previous, min_attached, no_repeat, max_legs,
                                                      deltas):
    d = np.array(deltas)
    out = int(project(gait, command, previous, d, min_attached, no_repeat, max_legs))
    if out != NO_COMMAND:
        assert is_legal(gait, out, previous, 14, min_attached, no_repeat, max_legs)
    if is_legal(gait, command, previous, 14, min_attached, no_repeat, max_legs):
        assert out == command
    sampled = int(sample_command(gait, previous, d, min_attached, no_repeat, max_legs, make_rng(gait)))
    assert sampled == NO_COMMAND or is_legal(gait, sampled, previous, 14, min_attached, no_repeat, max_legs)


def brute_force_best(gait, keys, previous, n, min_attached, no_repeat, max_legs):
    values = [sum(keys[i] for i in range(n) if c >> (n - 1 - i) & 1)
              for c in range(1 << n) if is_legal(gait, c, previous, n, min_attached, no_repeat, max_legs)]
    return max(values) if values else None


commands_6 = st.integers(0, (1 << 6) - 1)


@settings(max_examples=300, deadline=None)
@given(gait=commands_6, previous=commands_6, min_attached=st.integers(0, 6), no_repeat=st.booleans(),
       max_legs=st.integers(1, 6), keys=st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_best_subset_is_the_legal_command_with_the_largest_key_sum(gait, previous, min_attached, no_repeat,
                                                                   max_legs, keys):
    k = np.array(keys)
    out = int(best_subset(gait, k, previous, min_attached, no_repeat, max_legs))
    best = brute_force_best(gait, keys, previous, 6, min_attached, no_repeat, max_legs)
    if best is None:
        assert out == NO_COMMAND
    else:
        assert is_legal(gait, out, previous, 6, min_attached, no_repeat, max_legs)
        assert sum(k[i] for i in range(6) if out >> (5 - i) & 1) == pytest.approx(best, abs=1e-12)


def initial_marginals(max_legs):
    problem = Problem.make(20, rules=GaitRules(3, True, max_legs))
    s = problem.initial_state()
    d = np.empty(14)
    marginals_into(s, problem.kernel_params(), 0, 20, 0, True, d, np.empty(len(s)), np.zeros(14))
    return int(gait_state_of(s)), d


def test_unconstrained_samples_are_the_factorised_bernoulli():
    """With no cap and no binding rule a sample holds leg i with probability sigmoid(z_i), z_i the
    clipped delta_i / tau, independently of the other legs."""
    gait, d = initial_marginals(14)
    tau = TEMPERATURE * np.mean(np.abs(d))
    p = 1 / (1 + np.exp(-np.clip(d / tau, -Z_MAX, Z_MAX)))
    assert p.min() >= P_FLOOR - 1e-12 and p.max() <= 1 - P_FLOOR + 1e-12
    rng, n_samples = make_rng(3), 4000
    samples = np.array([[int(sample_command(gait, 0, d, 0, False, 14, rng)) >> (13 - i) & 1 for i in range(14)]
                        for _ in range(n_samples)])
    assert np.abs(samples.mean(axis=0) - p).max() < 4 * np.sqrt(0.25 / n_samples)  # 4 sd of a frequency


def test_capped_samples_are_diverse_small_sets_led_by_the_mode():
    """Under --max-legs 2 the proposal draws many different sets of at most two legs (projecting a
    Bernoulli sample to its two best legs nearly always gave the mode), and the mode is the best
    legal pair by marginal gain."""
    gait, d = initial_marginals(2)
    rng = make_rng(4)
    samples = [int(sample_command(gait, 0, d, 3, True, 2, rng)) for _ in range(300)]
    assert all(bin(c).count("1") <= 2 for c in samples)
    assert len(set(samples)) >= 10
    mode = int(greedy_command(gait, 0, d, 3, True, 2))
    assert sum(d[i] for i in range(14) if mode >> (13 - i) & 1) == pytest.approx(
        brute_force_best(gait, list(d), 0, 14, 3, True, 2))
