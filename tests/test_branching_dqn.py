"""The action-branching DQN for joint commands (gait_search.dqn.branching)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from walker import commands
from walker.env.joint import bits_of, mask_of
from walker.gait import GaitRules
from walker.layout import OBS_MODES, OBS_PREVIOUS, obs_slice, observation_size
from gait_search.domain import Problem
from gait_search.dqn.branching import (BRANCHING_MODEL_NAME, BranchingQNetwork, branching_config, greedy_commands,
                                       greedy_rollout, toggle_advantages, train_branching_dqn)
from gait_search.dqn.logs import CSV_NAME
from gait_search.plan import execute_commands

N = 14
RULES = GaitRules(max_legs=N)


def test_heads_are_dueling_branches_of_two_outputs():
    torch.manual_seed(0)
    net = BranchingQNetwork(observation_size(N), N, (32, 32))
    x = torch.randn(5, observation_size(N))
    q = net(x)
    assert q.shape == (5, N, 2)
    value = net.body(x)[:, :1]
    # the paper's aggregation: each head's mean over its two sub-actions is the shared state value
    torch.testing.assert_close(q.mean(dim=2), value.expand(5, N))
    assert toggle_advantages(q.detach()).shape == (5, N)


def _obs(gait: int, previous: int) -> np.ndarray:
    obs = np.zeros((1, observation_size(N)), np.float32)
    obs[0, obs_slice(OBS_MODES, N)] = bits_of(gait, N)
    obs[0, obs_slice(OBS_PREVIOUS, N)] = bits_of(previous, N)
    return obs


class _FixedHeads(BranchingQNetwork):
    """A network whose toggle advantages are given (to test the decoding alone)."""

    def __init__(self, adv):
        super().__init__(observation_size(N), N, (4,))
        self.adv = torch.tensor(adv, dtype=torch.float32)

    def forward(self, x):
        q = torch.zeros(x.shape[0], N, 2)
        q[..., 1] = self.adv
        return q


def test_decoding_is_the_per_leg_argmax_when_that_is_legal_and_legal_otherwise():
    adv = np.where(np.arange(N) % 3 == 0, 1.0, -1.0) + np.arange(N) * 0.01  # legs 1, 4, 7, 10, 13 positive
    net = _FixedHeads(adv)
    argmax = mask_of(adv > 0)
    assert greedy_commands(net, _obs(0, 0), RULES)[0] == argmax
    # leg 1 was commanded last: it drops out, the others stay
    assert greedy_commands(net, _obs(0, commands.legs_mask([1], N)), RULES)[0] == argmax & ~commands.legs_mask([1], N)
    # 10 cirri moving already, 4 attached: the per-leg argmax would leave 1; the decoded command is
    # the legal one of highest summed advantage (brute force over all 2^14 commands)
    moving = commands.legs_mask([2, 3, 5, 6, 8, 9, 11, 12, 14, 4], N)
    got = int(greedy_commands(net, _obs(moving, 0), RULES)[0])
    assert commands.is_legal(moving, got, 0, N, 3, True, N)
    value = {c: adv[bits_of(c, N).astype(bool)].sum() for c in range(1 << N)
             if commands.is_legal(moving, c, 0, N, 3, True, N)}
    assert value[got] == pytest.approx(max(value.values()), abs=1e-12)
    # re-attaching two negatively scored legs (12, 14) buys room to detach all four attached ones
    assert got == commands.legs_mask([1, 4, 7, 10, 12, 13, 14], N)
    # all advantages negative: the empty command (legal with max_legs > 1)
    assert greedy_commands(_FixedHeads(-np.ones(N)), _obs(0, 0), RULES)[0] == 0
    assert greedy_commands(_FixedHeads(-np.ones(N)), _obs(0, 0), GaitRules(max_legs=1))[0].bit_count() == 1


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bdq")
    problem = Problem.make(30, rules=RULES)
    cfg = branching_config(episodes=16, max_steps=30, eval_every=8, eval_steps=30, learning_starts=64,
                           hidden=(32, 32))
    calls = _Calls()
    plan = train_branching_dqn(problem, cfg, seed=3, out_dir=out, progress=calls)
    assert calls == [(8, 16), (16, 16)]  # after each round of n_envs episodes
    return problem, cfg, out, plan


class _Calls(list):
    def __call__(self, done, total):
        self.append((done, total))


def test_training_returns_a_legal_dqn_plan_that_replays(short_run):
    problem, cfg, out, plan = short_run
    assert plan.planner == "dqn" and len(plan.commands) == cfg.eval_steps
    previous, modes = 0, 0
    for c in plan.commands:
        assert commands.is_legal(modes, int(c), previous, N, 3, True, N)
        modes, previous = modes ^ int(c), int(c)
    replay = execute_commands(problem, "dqn", {}, plan.commands, 3, 0.0)
    assert plan.distance_x == replay.distance_x
    assert plan.distance_x == pytest.approx(plan.extras["best_eval_distance"], abs=1e-12)
    assert plan.extras["episodes_done"] == 16 and plan.extras["gradient_steps"] > 0
    assert (out / BRANCHING_MODEL_NAME).is_file() and (out / CSV_NAME).read_text().count("\n") == 17


def test_same_seed_same_plan_and_another_seed_differs(short_run):
    problem, cfg, _, plan = short_run
    again = train_branching_dqn(problem, cfg, seed=3)
    np.testing.assert_array_equal(again.commands, plan.commands)
    assert [r["return"] for r in again.extras["history"]] == [r["return"] for r in plan.extras["history"]]
    other = train_branching_dqn(problem, cfg, seed=4)
    assert [r["return"] for r in other.extras["history"]] != [r["return"] for r in plan.extras["history"]]


def test_greedy_rollout_matches_the_simulator():
    torch.manual_seed(1)
    net = BranchingQNetwork(observation_size(N), N, (16,))
    cmds, distance = greedy_rollout(net, Problem.make(25, rules=RULES), 25)
    states = commands.simulate_commands(cmds)
    assert distance == pytest.approx(states[-1, 0] - states[0, 0], abs=1e-12)


def test_for_joint_commands_keeps_explicit_settings_and_fills_the_joint_defaults():
    from gait_search.dqn.branching import BRANCHING_DEFAULTS, for_joint_commands
    from gait_search.dqn.config import DQNConfig

    cfg = for_joint_commands(DQNConfig(gamma=0.8, episodes=7))
    assert cfg.gamma == 0.8 and cfg.episodes == 7  # given explicitly: kept
    assert cfg.hidden == BRANCHING_DEFAULTS["hidden"] and cfg.eval_every == BRANCHING_DEFAULTS["eval_every"]
    assert cfg.buffer_size == DQNConfig().buffer_size  # not a joint default: the one-leg value
