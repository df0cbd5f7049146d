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
from walker.geometry import Geometry, default_geometry
from walker.layout import MODE, block
from walker.params import WalkerParams
from walker.physics import command_legal, gait_state_of
from gait_search.configs import MCTSConfig
from gait_search.domain import Problem
from gait_search.mcts.joint import JointSearch, JointSearchTree, joint_mcts_plan
from gait_search.mcts.joint_tree import NO_COMMAND, NO_NODE, PW_ALPHA, PW_K, project, sample_command
from gait_search.rng import make_rng

BEST_KNOWN_20 = 7.1233  # issue 9: larson14, 20 steps, every leg may move, by independent beam search


def grid63() -> Geometry:
    """63 cirri on a 9 x 7 grid over larson14's bounding box."""
    lo, hi = default_geometry().bases.min(axis=0), default_geometry().bases.max(axis=0)
    xs, ys = np.linspace(lo[0], hi[0], 9), np.linspace(lo[1], hi[1], 7)
    return Geometry(tuple(f"c{i + 1}" for i in range(63)), np.array([(x, y) for y in ys for x in xs]), "grid63")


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
    problem = Problem.make(20, geometry=grid63(), rules=GaitRules(3, True, 63))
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
    joint = joint_mcts_plan(Problem.make(8, geometry=geometry, rules=GaitRules(3, True, 63)),
                            MCTSConfig(simulations=20), seed=0)
    assert_obeys_rules(joint)
    one_leg = mcts_plan(Problem.make(8, geometry=geometry), MCTSConfig(simulations=20), seed=0)
    assert joint.distance_x >= one_leg.distance_x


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
