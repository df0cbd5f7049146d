"""The learned leaf value: the numba forward pass is the numpy one, training is reproducible, and
``--leaf learned`` plans are legal and replay."""

from __future__ import annotations

import numpy as np
import pytest

from walker.observation import observe_into
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.model import simulate
from walker.params import WalkerParams
from gait_search.configs import MCTSConfig
from gait_search.domain import Problem, domain_committed, domain_execute
from gait_search.mcts import mcts_plan
from gait_search.value import net as value_net
from gait_search.value.train import dataset, fit, main


def _visited_states(steps=30, seed=0):
    """States of a legal walk on larson14 (and the command that led to each)."""
    problem = Problem.make(steps)
    commands = mcts_plan(problem, MCTSConfig(simulations=10), seed=seed).commands
    state, out = problem.initial_state(), []
    for command in commands:
        domain_execute(state, int(command), np.zeros(problem.n_cirri), problem.kernel_params())
        out.append((state.copy(), int(command)))
    return problem, out


def test_numba_value_equals_numpy_forward_of_the_shipped_weights():
    net = value_net.load()
    problem, states = _visited_states()
    prm, inv_len, rim = problem.kernel_params(), 1.0 / problem.params.detachment_length, 0.5 * problem.geometry.span
    f = value_net.n_features(problem.n_cirri)
    assert net.mean.shape == (f,) and net.w1.shape[0] == f
    obs, x = np.empty(f - 1, np.float32), np.empty(f)
    h1, h2 = np.empty(net.b1.shape[0]), np.empty(net.b1.shape[0])
    rows, numba_values, leaves = [], [], []
    for i, (s, leg) in enumerate(states):
        left = 30 - i - 1
        value_net.features_into(s, leg, left, inv_len, rim, prm, obs, x)
        rows.append(x.copy())
        numba_values.append(value_net.mlp_value(x, tuple(net), h1, h2))
        leaves.append(value_net.learned_leaf(s, leg, left, prm, inv_len, rim, tuple(net), obs, x, h1, h2))
    rows = np.array(rows)
    expected = value_net.forward(net, rows)
    np.testing.assert_allclose(numba_values, expected, rtol=1e-12, atol=1e-12)
    assert np.ptp(expected) > 0  # the value does depend on the state
    # the features are the env's observation (reward direction +x) and the steps left / STEPS_SCALE
    s, leg = states[5]
    observation = np.empty(f - 1, np.float32)
    observe_into(s, problem.n_cirri, leg, 0.0, inv_len, rim, prm, observation)
    np.testing.assert_array_equal(rows[5, :-1], observation)
    assert rows[5, -1] == (30 - 6) / value_net.STEPS_SCALE
    # the leaf: the committed gain plus the steps left times V
    committed = domain_committed(s, prm, 24)
    assert leaves[5] == pytest.approx(committed + 24 * expected[5], abs=1e-9)


def test_training_is_deterministic_for_a_seed(tmp_path):
    a, b, c = tmp_path / "a.npz", tmp_path / "b.npz", tmp_path / "c.npz"
    tiny = ["--gait-seeds", "1", "--horizons", "12", "--epochs", "30"]
    main(["--seed", "3", *tiny, "--out", str(a)])
    main(["--seed", "3", *tiny, "--out", str(b)])
    main(["--seed", "4", *tiny, "--out", str(c)])
    assert a.read_bytes() == b.read_bytes()
    net_a, net_c = value_net.load(a), value_net.load(c)
    assert not np.array_equal(net_a.w1, net_c.w1)
    with np.load(a) as data:
        assert "python -m gait_search.value.train --seed 3" in str(data["command"])


def test_targets_are_achievable_greedy_returns():
    x, y = dataset(0, 1, horizons=(10,), width=4, detours=1)
    problem = Problem.make(10)
    assert len(y) == 10 and x.shape == (10, value_net.n_features(problem.n_cirri))
    # the first sample is the start state with 10 steps left: the greedy gait's distance, per step
    from gait_search.beam import greedy_plan

    greedy = greedy_plan(problem, seed=0).distance_x
    assert 0.5 * greedy / 10 < y[0] < 1.5 * greedy / 10
    net = fit(x, y, 0, 200)
    assert np.mean((value_net.forward(net, x) - y) ** 2) < np.var(y)  # it learns something


@pytest.mark.parametrize("seed", [0, 1])
def test_learned_leaf_plans_are_legal_and_replay(seed):
    problem = Problem.make(20)
    plan = mcts_plan(problem, MCTSConfig(leaf="learned", simulations=50), seed=seed)
    again = mcts_plan(problem, MCTSConfig(leaf="learned", simulations=50), seed=seed)
    assert plan.legs.tolist() == again.legs.tolist()
    traj = simulate(plan.legs, problem.geometry, problem.params)
    assert traj.distance_x == plan.distance_x
    modes = np.asarray(traj.modes)
    assert ((modes[1:] == 0).sum(axis=1) >= problem.rules.min_attached).all()
    assert all(a != b for a, b in zip(plan.legs[:-1], plan.legs[1:]))
    assert plan.distance_x > 2.5  # the incumbent guards it: never below greedy's ~2.6


def test_learned_leaf_replays_with_unreliable_commands():
    problem = Problem.make(30, params=WalkerParams(p_switch=0.8))
    plan = mcts_plan(problem, MCTSConfig(leaf="learned", simulations=30), seed=2)
    assert simulate(plan.legs, problem.geometry, problem.params, seed=2).distance_x == plan.distance_x


def test_learned_leaf_refuses_a_network_of_another_walker():
    from walker.geometry import parse_geometry

    ring = parse_geometry("".join(f"{{ r{i} [{100 * np.cos(i)}, {100 * np.sin(i)}] }}\n" for i in range(9)))
    with pytest.raises(WalkerInputError, match="another number of cirri"):
        mcts_plan(Problem.make(5, geometry=ring), MCTSConfig(leaf="learned"), seed=0)


@pytest.mark.parametrize("max_legs, chance", [(1, True), (14, False), (14, True)])
def test_learned_leaf_works_at_every_cap_and_with_chance_nodes(max_legs, chance):
    """The value's observation takes the previous command as a set of legs, so the learned leaf
    serves any cap, and chance nodes value their leaves with it like the plain tree."""
    from walker.commands import simulate_commands
    from walker.layout import CX

    problem = Problem.make(12, params=WalkerParams(p_switch=0.8), rules=GaitRules(3, True, max_legs))
    plan = mcts_plan(problem, MCTSConfig(leaf="learned", chance=chance, simulations=30), seed=1)
    states = simulate_commands(plan.commands, problem.geometry, problem.params, seed=1)
    assert states[-1, CX] - states[0, CX] == plan.distance_x > 0
