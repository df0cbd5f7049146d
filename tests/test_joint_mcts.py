"""The one MCTS at every cap on legs per command: legal plans, exact replay, reproducibility, a tree that
lists small legal sets and widens progressively past them (never by 2^N), the proposal, and the best
known joint gaits."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from walker.commands import simulate_commands
from walker.gait import GaitRules
from walker.geometry import Geometry
from walker.layout import CX, HEADER, MODE, block
from walker.params import WalkerParams
from walker.physics import gait_state_of, initial_state
from gait_search.configs import MCTSConfig
from gait_search.domain import NO_LEGAL_COMMAND, Problem
from gait_search.mcts import mcts_plan
from gait_search.mcts.driver import SearchTree, scratch_for, settings_for, value_args
from gait_search.mcts.proposal import P_FLOOR, PW_ALPHA, PW_K, TEMPERATURE, Z_MAX, marginals_into, sample_command
from gait_search.mcts.search import general_loop, simulate
from gait_search.mcts.tree import ENUMERATE_MAX_CHILDREN, NOT_OPENED, UNEXPANDED, child_of, reroot
from gait_search.mcts.walk import finish_step
from gait_search.rng import make_rng
from walker.rules import best_subset

BEST_KNOWN_20 = 7.1233  # issue 9: larson14, 20 steps, every leg may move, by independent beam search
# the 63-cirrus grid needs eta scaled with N: the default N k / eta = 63 * 2 / 20 = 6.3 >= 2 is
# explicitly unstable; eta = 20 * 63 / 14 = 90 keeps larson14's ratio 1.4
GRID_PARAMS = WalkerParams(eta=90.0)
# issue 9: larson14, 20 steps, best known with --max-legs 2 / 3 / 4 (independent beam search)
CAPPED_BEST_20 = {2: 5.266, 3: 5.810, 4: 6.620}


def grid63() -> Geometry:
    from walker.geometry import grid_geometry

    return grid_geometry(7, 9)


def gait_states(plan) -> list[int]:
    return [int("".join(str(int(m)) for m in row), 2) for row in plan.trajectory.modes]


def assert_legal(plan) -> None:
    """Every command was legal where the walker really was (a failed toggle moves the state)."""
    rules, n = plan.problem.rules, plan.problem.n_cirri
    states = gait_states(plan)
    previous = 0
    assert len(plan.commands) == plan.problem.steps
    for t, command in enumerate(plan.commands.tolist()):
        assert rules.is_legal(states[t], command, previous, n), t
        previous = command


@pytest.mark.parametrize("max_legs, p_switch", [(1, 1.0), (1, 0.8), (14, 1.0), (14, 0.8), (3, 1.0), (2, 0.5)])
def test_plans_obey_the_rules_and_replay(max_legs, p_switch):
    problem = Problem.make(25, params=WalkerParams(p_switch=p_switch), rules=GaitRules(3, True, max_legs))
    plan = mcts_plan(problem, MCTSConfig(simulations=40), seed=5)
    assert_legal(plan)
    assert max(bin(c).count("1") for c in plan.commands.tolist()) <= max_legs
    # the closed loop executed the very draws the replay uses: the same walk, to the last bit
    states = simulate_commands(plan.commands, problem.geometry, problem.params, seed=5)
    assert np.array_equal(block(states, MODE, 14).astype(np.uint8), plan.trajectory.modes)
    assert states[-1, CX] - states[0, CX] == plan.distance_x


@pytest.mark.parametrize("max_legs", [1, 14])
def test_same_seed_same_plan(max_legs):
    problem = Problem.make(15, params=WalkerParams(p_switch=0.8), rules=GaitRules(3, True, max_legs))
    a = mcts_plan(problem, MCTSConfig(simulations=30), seed=11)
    b = mcts_plan(problem, MCTSConfig(simulations=30), seed=11)
    assert a.commands.tolist() == b.commands.tolist() and a.distance_x == b.distance_x


def test_reaches_the_best_known_joint_gait():
    """The default settings find the best known 20-step joint gait on larson14 (within 0.1%)."""
    plan = mcts_plan(Problem.make(20, rules=GaitRules(3, True, 14)), MCTSConfig(), seed=0)
    assert plan.distance_x >= 0.999 * BEST_KNOWN_20
    assert any(bin(c).count("1") > 1 for c in plan.commands.tolist())  # it does use joint commands


@pytest.mark.parametrize("max_legs", [1, 14])
@pytest.mark.parametrize("leaf", ["zero", "rollout", "greedy", "committed"])
def test_every_leaf_mode_and_the_time_budget_work_at_every_cap(max_legs, leaf):
    """No leaf mode is silently replaced: each gives its own search (the values differ)."""
    problem = Problem.make(6, rules=GaitRules(3, True, max_legs))
    plan = mcts_plan(problem, MCTSConfig(time_budget=0.005, plan_completion="none", leaf=leaf), seed=1)
    assert_legal(plan)
    assert all(v > 0 for v in plan.extras["root_visits"])


@pytest.mark.parametrize("max_legs", [1, 14])
def test_leaf_modes_value_the_leaves_differently(max_legs):
    problem = Problem.make(12, rules=GaitRules(3, True, max_legs))
    cfgs = {leaf: MCTSConfig(leaf=leaf, simulations=60, plan_completion="none") for leaf in ("zero", "committed")}
    root_values = {}
    for leaf, config in cfgs.items():
        search, _ = _searched(problem, config, 60)
        root_values[leaf] = float(search.tree.best_return[0])
    assert root_values["committed"] > root_values["zero"]  # the zero leaf adds nothing for the future


def _searched(problem, config, sims, seed=0):
    values = value_args(problem, config)
    search = SearchTree(problem, 16, problem.initial_state(), 0, 0)
    search.ensure(sims)
    search.n_nodes = int(simulate(search.tree, 1, 0, sims, problem.kernel_params(), settings_for(problem, config),
                                  make_rng(seed), scratch_for(problem, values[0]), *values))
    return search, problem


def children_of(tree, node) -> list[int]:
    return [int(tree.children[node, j]) for j in range(int(tree.n_children[node])) if tree.children[node, j] >= 0]


@pytest.mark.parametrize("max_legs", [1, 14])
def test_children_are_legal_commands_listed_or_widened(max_legs):
    """A node with few legal commands lists them all (in the order of walker.rules.legal_commands);
    one with many holds only what progressive widening allows."""
    problem = Problem.make(20, rules=GaitRules(3, True, max_legs))
    search, _ = _searched(problem, MCTSConfig(), 400)
    t, rules, n = search.tree, problem.rules, problem.n_cirri
    assert search.n_nodes <= 401 and t.visits[0] == 400
    for node in range(search.n_nodes):
        if t.n_legal[node] < 0:
            continue  # never opened: a leaf
        gait = int(gait_state_of(t.states[node]))
        commands = [int(t.commands[node, j]) for j in range(int(t.n_children[node]))]
        assert len(set(commands)) == len(commands)
        if t.n_legal[node] <= ENUMERATE_MAX_CHILDREN:
            assert commands == rules.legal_commands(gait, int(t.action[node]), n)
        else:
            assert len(commands) <= math.ceil(PW_K * max(int(t.visits[node]), 1) ** PW_ALPHA)
            assert all(rules.is_legal(gait, c, int(t.action[node]), n) for c in commands)
        kids = children_of(t, node)
        for c in kids:
            assert t.parent[c] == node and t.step[c] == t.step[node] + 1
        if kids:  # every visit but the one that added a node went on to a child
            assert t.visits[node] == sum(int(t.visits[c]) for c in kids) + (node != 0)
    if max_legs == 1:
        assert all(t.children[0, j] != UNEXPANDED for j in range(int(t.n_children[0])))  # UCT tried every leg
    else:
        assert t.n_legal[0] > ENUMERATE_MAX_CHILDREN and t.n_children[0] > 10  # widened past its greedy child


def test_tree_grows_by_widening_on_63_cirri_without_2n_memory():
    problem = Problem.make(20, geometry=grid63(), params=GRID_PARAMS, rules=GaitRules(3, True, 63))
    _searched(problem, MCTSConfig(depth=4), 1)  # kernels loaded (or compiled) before the memory is traced
    tracemalloc.start()
    search, _ = _searched(problem, MCTSConfig(depth=4), 400)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 * 2**20  # a few hundred nodes of 64 slots, 7N + N floats each
    assert search.tree.visits[0] == 400 and search.tree.n_children[0] > 10


def test_63_cirrus_plan_beats_one_leg_mcts():
    geometry = grid63()
    assert GRID_PARAMS.instability(63) is None and GRID_PARAMS.stability_ratio(63) == pytest.approx(1.4)
    joint = mcts_plan(Problem.make(8, geometry, GRID_PARAMS, GaitRules(3, True, 63)), MCTSConfig(simulations=20),
                      seed=0)
    assert_legal(joint)
    one_leg = mcts_plan(Problem.make(8, geometry, GRID_PARAMS), MCTSConfig(simulations=20), seed=0)
    assert joint.distance_x >= one_leg.distance_x > 0  # a stable layout: both walk forward, finitely


@pytest.mark.parametrize("cap", sorted(CAPPED_BEST_20))
def test_a_capped_search_reaches_the_capped_best_known(cap):
    """Under --max-legs 2 / 3 / 4 the default settings come within 1% of the issue's beam figures,
    far above one cirrus per step (every one-leg gait is legal under any cap)."""
    plan = mcts_plan(Problem.make(20, rules=GaitRules(3, True, cap)), MCTSConfig(), seed=0)
    assert_legal(plan)
    assert plan.distance_x >= 0.99 * CAPPED_BEST_20[cap]
    assert plan.distance_x > mcts_plan(Problem.make(20), MCTSConfig(), seed=0).distance_x


@pytest.mark.parametrize("max_legs", [1, 14])
def test_reroot_keeps_the_subtree_statistics(max_legs):
    problem = Problem.make(10, rules=GaitRules(3, True, max_legs))
    search, _ = _searched(problem, MCTSConfig(), 200, seed=2)
    t = search.tree
    child = max(children_of(t, 0), key=lambda c: t.visits[c])
    visits, best, state = int(t.visits[child]), float(t.best_return[child]), t.states[child].copy()
    size = len(list(iter_subtree(t, child)))
    search.n_nodes = int(reroot(search.tree, child, search.spare, search.queue))
    search.swap()
    t = search.tree
    assert t.visits[0] == visits and t.best_return[0] == best and np.array_equal(t.states[0], state)
    assert search.n_nodes == size == len(list(iter_subtree(t, 0)))
    assert all(t.parent[c] == 0 for c in children_of(t, 0))


def iter_subtree(tree, node):
    yield node
    for c in children_of(tree, node):
        yield from iter_subtree(tree, c)


def test_the_real_command_is_rerooted_only_when_the_search_expanded_it():
    """The drift bug: the driver looked up the snapshot of an UNEXPANDED child (row -1). A command
    the tree never tried (the incumbent's, say) now starts a fresh tree instead."""
    problem = Problem.make(10)
    search, _ = _searched(problem, MCTSConfig(depth=1, simulations=3), 3)
    untried = [int(search.tree.commands[0, j]) for j in range(int(search.tree.n_children[0]))
               if search.tree.children[0, j] == UNEXPANDED]
    assert untried and all(child_of(search.tree, 0, c) == UNEXPANDED for c in untried)
    # the real step with an untried command restarts the tree at the real state, in place
    state, cfg, steps = problem.initial_state(), settings_for(problem, MCTSConfig()), problem.steps
    commands, visits = np.zeros(steps, np.int64), np.zeros(steps, np.int64)
    command, n_nodes, swapped, used = finish_step(search.tree, search.spare, search.queue, search.n_nodes, untried[0],
                                                  state, 0, np.zeros(14), 0, problem.kernel_params(), 0, True, cfg,
                                                  general_loop(cfg), make_rng(0), commands, visits)
    assert (command, n_nodes, swapped, used) == (untried[0], 1, False, 1) and commands[0] == untried[0]
    assert np.array_equal(search.tree.states[0], state) and search.tree.step[0] == 1
    assert search.tree.action[0] == untried[0] and search.tree.n_legal[0] == NOT_OPENED
    plan = mcts_plan(problem, MCTSConfig(simulations=3, depth=1), seed=0)  # most commands come from the incumbent
    assert_legal(plan)


commands_14 = st.integers(0, (1 << 14) - 1)


def _initial_marginals(max_legs):
    problem = Problem.make(20, rules=GaitRules(3, True, max_legs))
    s = problem.initial_state()
    d = np.empty(14)
    marginals_into(s, problem.kernel_params(), 0, 20, 0, True, d, make_rng(0), np.empty(len(s)), np.zeros(14))
    return problem, s, d


@settings(max_examples=200, deadline=None)
@given(gait=commands_14, previous=commands_14, min_attached=st.integers(0, 6), no_repeat=st.booleans(),
       max_legs=st.integers(1, 14), deltas=st.lists(st.floats(-1, 1), min_size=14, max_size=14))
def test_proposal_samples_are_legal(gait, previous, min_attached, no_repeat, max_legs, deltas):
    rules = GaitRules(min_attached, no_repeat, max_legs)
    s = initial_state(Problem.make(1).geometry.bases)
    for i in range(14):
        s[HEADER + MODE * 14 + i] = float(gait >> (13 - i) & 1)
    assert int(gait_state_of(s)) == gait
    sampled = int(sample_command(s, previous, np.array(deltas), min_attached, no_repeat, max_legs, rules.allow_empty,
                                 make_rng(gait), np.empty(14)))
    assert sampled == NO_LEGAL_COMMAND or rules.is_legal(gait, sampled, previous, 14)


def test_unconstrained_samples_are_the_factorised_bernoulli():
    """With no cap and no binding rule a sample holds leg i with probability sigmoid(z_i), z_i the
    clipped delta_i / tau, independently of the other legs."""
    _, s, d = _initial_marginals(14)
    tau = TEMPERATURE * np.mean(np.abs(d))
    p = 1 / (1 + np.exp(-np.clip(d / tau, -Z_MAX, Z_MAX)))
    assert p.min() >= P_FLOOR - 1e-12 and p.max() <= 1 - P_FLOOR + 1e-12
    rng, keys, n_samples = make_rng(3), np.empty(14), 4000
    samples = np.array([[int(sample_command(s, 0, d, 0, False, 14, True, rng, keys)) >> (13 - i) & 1
                         for i in range(14)] for _ in range(n_samples)])
    assert np.abs(samples.mean(axis=0) - p).max() < 4 * np.sqrt(0.25 / n_samples)  # 4 sd of a frequency


def test_capped_samples_are_diverse_small_sets_led_by_the_mode():
    """Under --max-legs 2 the proposal draws many different sets of at most two legs, and the
    mode (every sampling node's first child) is the best legal pair by marginal gain."""
    problem, s, d = _initial_marginals(2)
    rng, keys = make_rng(4), np.empty(14)
    samples = [int(sample_command(s, 0, d, 3, True, 2, True, rng, keys)) for _ in range(300)]
    assert all(bin(c).count("1") <= 2 for c in samples)
    assert len(set(samples)) >= 10
    gait = int(gait_state_of(s))
    mode = int(best_subset(gait, d, 0, 3, True, 2, True))
    legal = problem.rules.legal_commands(gait, 0, 14)
    best = max(sum(d[i] for i in range(14) if c >> (13 - i) & 1) for c in legal)
    assert sum(d[i] for i in range(14) if mode >> (13 - i) & 1) == pytest.approx(best)
