"""The joint-command environment ``walker/EuplotesJoint-v0`` (walker.env.joint): API, projection, physics."""

from __future__ import annotations

import doctest
from itertools import combinations

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import walker.env  # noqa: F401  (registers the ids)
from walker import commands, physics
from walker.env import EuplotesEnv, EuplotesJointEnv, joint
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.layout import OBS_PREVIOUS, obs_slice

N = 14


def _subsets(mask: int, n: int):
    legs = [i for i in range(n) if mask >> (n - 1 - i) & 1]
    for k in range(len(legs) + 1):
        for chosen in combinations(legs, k):
            yield sum(1 << (n - 1 - i) for i in chosen)


def test_registered_and_passes_both_checkers():
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gymnasium.make(joint.JOINT_ENV_ID)
    assert isinstance(env.action_space, gymnasium.spaces.MultiBinary) and env.action_space.n == N
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(EuplotesJointEnv(), warn=True)


def test_module_doctests():
    assert doctest.testmod(joint).failed == 0


@settings(max_examples=200, deadline=None)
@given(n=st.integers(3, 7), gait=st.integers(0, 127), prev=st.integers(0, 127), min_attached=st.integers(0, 4),
       no_repeat=st.booleans(), max_legs=st.integers(1, 7), seed=st.integers(0, 10_000))
def test_the_projection_search_is_the_exact_argmax(n, gait, prev, min_attached, no_repeat, max_legs, seed):
    from walker.command_search import NO_LEGAL_COMMAND, best_subset

    full = (1 << n) - 1
    gait, prev = gait & full, prev & full
    scores = np.random.default_rng(seed).normal(size=n).round(1)  # rounded: ties happen
    got = int(best_subset(gait, scores, prev, min_attached, no_repeat, max_legs))
    legal = [c for c in range(full + 1) if commands.is_legal(gait, c, prev, n, min_attached, no_repeat, max_legs)]
    value = {c: sum(scores[i] for i in range(n) if c >> (n - 1 - i) & 1) for c in legal}
    if not legal:
        assert got == NO_LEGAL_COMMAND
        return
    assert got in value and value[got] == pytest.approx(max(value.values()), abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(bits=st.lists(st.lists(st.integers(0, 1), min_size=N, max_size=N), min_size=1, max_size=12),
       max_legs=st.sampled_from([1, 2, 3, 14]))
def test_env_executes_the_largest_legal_subset_of_the_request(bits, max_legs):
    rules = GaitRules(max_legs=max_legs)
    env = EuplotesJointEnv(rules=rules)
    env.reset(seed=0)
    previous = 0
    for action in bits:
        gait = physics.gait_state_of(env.state)
        _, _, terminated, _, info = env.step(np.array(action, np.int8))
        requested, executed = info["requested"], info["command"]
        assert requested == joint.mask_of(action) and not terminated
        assert executed & ~requested == 0  # a subset of the request
        sizes = [c.bit_count() for c in _subsets(requested, N)
                 if commands.is_legal(gait, c, previous, N, 3, True, max_legs)]
        if not sizes:  # nothing requested is legal (max_legs = 1): a command-free step
            assert executed == 0 and not info["legal"] and max_legs == 1
        else:
            assert info["legal"] and commands.is_legal(gait, executed, previous, N, 3, True, max_legs)
            assert executed.bit_count() == max(sizes)
        assert info["projected"] == (executed != requested)
        assert info["legs"] == commands.command_legs(executed, N)
        previous = executed


def test_a_legal_request_runs_unchanged_and_the_physics_is_simulate_commands():
    rng = np.random.default_rng(3)
    env = EuplotesJointEnv()
    obs, _ = env.reset(seed=0)
    executed, total = [], 0.0
    for _ in range(40):
        scores = rng.normal(size=N)
        c = env.best_command(scores)  # legal by construction
        obs, reward, _, _, info = env.step(joint.bits_of(c, N))
        assert info["command"] == c and not info["projected"] and info["legal"]
        executed.append(c)
        total += reward
    states = commands.simulate_commands(executed)
    np.testing.assert_array_equal(env.state, states[-1])
    assert info["distance"] == pytest.approx(states[-1, 0] - states[0, 0], abs=1e-12)
    assert total == pytest.approx(info["distance"], abs=1e-9)
    assert any(c.bit_count() > 1 for c in executed)


def test_observation_is_the_one_leg_envs_with_the_previous_legs():
    one, many = EuplotesEnv(), EuplotesJointEnv(rules=GaitRules(max_legs=1))
    a, _ = one.reset(seed=0)
    b, _ = many.reset(seed=0)
    np.testing.assert_array_equal(a, b)
    for leg in (12, 3, 2, 14, 5, 6):
        a = one.step(leg - 1)[0]
        b = many.step(joint.bits_of(commands.legs_mask([leg], N), N))[0]
        np.testing.assert_array_equal(a, b)
    joint_env = EuplotesJointEnv()
    joint_env.reset(seed=0)
    obs = joint_env.step(joint.bits_of(commands.legs_mask([1, 5, 9], N), N))[0]
    assert np.flatnonzero(obs[obs_slice(OBS_PREVIOUS, N)]).tolist() == [0, 4, 8]
    obs = joint_env.step(np.zeros(N, np.int8))[0]  # the empty command: legal with max_legs > 1
    assert not obs[obs_slice(OBS_PREVIOUS, N)].any()


def test_reset_options_and_bad_input():
    env = EuplotesJointEnv()
    env.reset(seed=0, options={"previous_command": [1, 2]})
    info = env.step(joint.bits_of(commands.legs_mask([1, 3], N), N))[-1]
    assert info["command"] == commands.legs_mask([3], N) and info["projected"]
    obs, _ = env.reset(seed=1, options={"random_modes": True})
    assert N - env.state[3 + 6 * N:].sum() >= 3
    with pytest.raises(WalkerInputError, match="MultiBinary"):
        env.step([2] * N)
    with pytest.raises(WalkerInputError, match="MultiBinary"):
        env.step([1] * (N - 1))
    with pytest.raises(WalkerInputError, match="unknown reset option"):
        env.reset(options={"previous_leg": 3})
    with pytest.raises(gymnasium.error.ResetNeeded):
        EuplotesJointEnv().step(np.zeros(N, np.int8))
