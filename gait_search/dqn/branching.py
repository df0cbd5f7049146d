"""The action-branching DQN for joint commands (``walker train-dqn --max-legs K``, issue 9).

Tavakoli, Pardo and Kormushev 2018, "Action Branching Architectures for Deep Reinforcement
Learning" (BDQ): a shared torso and one Q head per leg with 2 outputs each (leave the cirrus as
it is, toggle it), so the network has ``2 N`` outputs where a flat DQN would need ``2^N``.

- **Heads** (the paper's dueling aggregation): ``Q_d(s, a_d) = V(s) + A_d(s, a_d) - mean A_d(s, .)``.
- **Decoding a legal joint action**: the per-leg argmax would toggle every leg whose toggle
  advantage ``Q_d(s, 1) - Q_d(s, 0)`` is positive; the gait rules couple the legs, so the
  decoded command is instead the *legal* command of highest summed advantage, found exactly by
  :func:`walker.command_search.best_subset` (O(N log N): legality depends only on how many legs
  detach and attach). When every leg set by the per-leg argmax is legal together, it is that set.
- **Target**: the paper's mean over branches, ``y = r + gamma * (1/N) sum_d Q_d^-(s', a'_d)``,
  with ``a'`` the command decoded from the online network at ``s'`` (Double DQN) and ``Q^-`` the
  target network; each head's ``Q_d(s, a_d)`` regresses on the same ``y`` (Huber, mean over heads).
- **Settings**: :class:`DQNConfig`'s, with ``double`` (False: the target network decodes ``a'``),
  ``n_step``, ``tau`` and the schedules as in the one-leg DQN; ``noop``, ``masked``, ``penalty``
  and ``checkpoint_every`` do not apply (the empty command is an action, legality is decoded).
- **Exploration**: epsilon-greedy, the random action a uniform request over the ``2^N`` subsets
  (each leg with probability 1/2), executed through the env's projection (the largest legal
  subset). Transitions store the *executed* command.

The walkers are :class:`walker.env.joint.JointWalkers` (the batch behind
``walker/EuplotesJoint-v0``), the replay buffer :class:`gait_search.dqn.buffer.ReplayBuffer`
(``action`` holds the command bitmask; its masks are unused: the next state's legal commands
are decoded from the next observation). Hyperparameters are :class:`DQNConfig`'s fields;
:func:`branching_config` gives the defaults tuned for joint commands. Everything random flows
from ``seed``; with ``config.threads = 1`` a seed gives the same weights and plan.
"""

from __future__ import annotations

import copy
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from walker.env.core import EnvCore
from walker.env.joint import JointWalkers, bits_of, decode_observations
from walker.layout import observation_size
from gait_search.domain import Problem
from gait_search.dqn.buffer import ReplayBuffer
from gait_search.dqn.config import DQNConfig
from gait_search.dqn.logs import CSV_NAME, write_training_csv
from gait_search.dqn.model_io import problem_record, save_torch
from gait_search.dqn.network import QNetwork, adam, torch_threads
from gait_search.plan import Plan, execute_commands

BRANCHING_MODEL_FORMAT = "walker-branching-dqn-model/1"
BRANCHING_MODEL_NAME = "model.pt"
TOGGLE = 1  # head output 1: toggle the cirrus; output 0: leave it

# Defaults for joint commands (benchmarks/bench_branching_dqn.py): every other DQNConfig default stays.
BRANCHING_DEFAULTS = {"episodes": 200, "max_steps": 100, "n_envs": 8, "train_every": 4, "batch_size": 64,
                      "gamma": 0.9, "learning_rate": 1e-3, "learning_rate_end": 1e-4,
                      "epsilon_decay_episodes": 120, "epsilon_end": 0.02, "random_start": 0.5,
                      "target_update": 250, "eval_every": 8, "hidden": (256, 256)}


def branching_config(**overrides) -> DQNConfig:
    """:class:`DQNConfig` with :data:`BRANCHING_DEFAULTS`, then ``overrides``."""
    return DQNConfig(**{**BRANCHING_DEFAULTS, **overrides})


class BranchingQNetwork(nn.Module):
    """Shared torso (MLP, ReLU), a state value and one 2-output advantage head per leg (BDQ).

    The torso and the heads are one :class:`~gait_search.dqn.network.QNetwork` with ``1 + 2 N``
    outputs: output 0 is ``V(s)``, outputs ``1 + 2 d`` and ``2 + 2 d`` leg d's head (its last
    layer's rows for one leg are that leg's own linear head).
    """

    def __init__(self, obs_dim: int, n_legs: int, hidden=(256, 256)):
        super().__init__()
        self.body = QNetwork(obs_dim, 1 + 2 * n_legs, hidden)
        self.obs_dim, self.n_legs, self.hidden = obs_dim, n_legs, tuple(hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) -> (B, N, 2): ``Q_d(s, a_d)`` for every leg d."""
        out = self.body(x)
        adv = out[:, 1:].reshape(-1, self.n_legs, 2)
        return out[:, :1].unsqueeze(2) + adv - adv.mean(dim=2, keepdim=True)


def toggle_advantages(q: torch.Tensor) -> np.ndarray:
    """(B, N, 2) Q -> (B, N) float64 ``Q_d(s, toggle) - Q_d(s, leave)``: the decoding scores."""
    return (q[..., TOGGLE] - q[..., 1 - TOGGLE]).double().numpy()


def greedy_commands(net: BranchingQNetwork, obs: np.ndarray, rules) -> np.ndarray:
    """The decoded legal commands (bitmasks) of the greedy policy in the observed states."""
    with torch.no_grad():
        q = net(torch.from_numpy(np.ascontiguousarray(obs, np.float32)))
    return decode_observations(obs, toggle_advantages(q), rules)


def greedy_rollout(net: BranchingQNetwork, problem: Problem, steps: int, seed: int | None = 0):
    """The greedy policy ``steps`` steps from the standard start: ``(commands, distance)``.

    ``seed`` drives failed toggles when ``p_switch < 1`` (with the default 1 nothing is drawn, and
    the distance is exactly what :func:`gait_search.plan.execute_commands` replays).
    """
    walkers = JointWalkers(_core(problem, None), problem.rules.max_legs, 1)
    rng = np.random.default_rng(seed)
    walkers.reset_rows([0], rng)
    commands = []
    for _ in range(steps):
        c = greedy_commands(net, walkers.obs, problem.rules)
        walkers.step(c, rng)
        commands.append(int(walkers.executed[0]))
    return commands, float(walkers.distance()[0])


def _core(problem: Problem, max_episode_steps) -> EnvCore:
    return EnvCore(problem.geometry, problem.params, problem.rules, False, "x", 0.0, max_episode_steps)


def _gradient_step(net, target, optimizer, buffer, rng, cfg, rules) -> float:
    obs, action, reward, terminal, next_obs, _, discount = buffer.sample_n_step(rng, cfg.batch_size, cfg.n_step,
                                                                                 cfg.gamma)
    n = net.n_legs
    obs_t, next_t = torch.from_numpy(obs), torch.from_numpy(next_obs)
    with torch.no_grad():
        target_next = target(next_t)
        chooser = net(next_t) if cfg.double else target_next  # Double DQN: the online net picks a'
        a_next = torch.from_numpy(bits_of(decode_observations(next_obs, toggle_advantages(chooser), rules), n))
        v_next = target_next.gather(2, a_next.long().unsqueeze(2)).squeeze(2).mean(dim=1)  # mean over branches
        y = (torch.from_numpy(reward) * cfg.reward_scale
             + torch.from_numpy(discount) * (1.0 - torch.from_numpy(terminal)) * v_next)
    a = torch.from_numpy(bits_of(action, n)).long().unsqueeze(2)
    q = net(obs_t).gather(2, a).squeeze(2)  # (B, N): each head's value of its own sub-action
    loss = nn.functional.smooth_l1_loss(q, y.unsqueeze(1).expand_as(q))
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.grad_clip > 0:
        nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
    optimizer.step()
    return float(loss.detach())


def _update_target(target: nn.Module, net: nn.Module, tau: float) -> None:
    """Copy (``tau = 1``) or Polyak-average the online network into the target network."""
    with torch.no_grad():
        for t, o in zip(target.parameters(), net.parameters()):
            t.mul_(1.0 - tau).add_(o, alpha=tau)


def for_joint_commands(config: DQNConfig) -> DQNConfig:
    """``config`` with every setting still at its one-leg default replaced by :data:`BRANCHING_DEFAULTS`
    (what ``walker train-dqn --max-legs K`` trains with: options given explicitly are kept)."""
    one_leg = DQNConfig()
    return replace(config, **{k: v for k, v in BRANCHING_DEFAULTS.items() if getattr(config, k) == getattr(one_leg, k)})


def train_branching_dqn(problem: Problem, config: DQNConfig | None = None, seed: int = 0,
                        out_dir: str | Path | None = None, progress: Callable | None = None) -> Plan:
    """Train the branching DQN on ``problem`` (its rules' ``max_legs`` caps the commands) and return
    the greedy ``config.eval_steps``-step plan of the best-evaluated network (planner ``"dqn"``).

    Runs ``config.episodes`` episodes of ``max_steps`` steps in rounds of ``n_envs`` walkers (a
    share from random modes); every ``eval_every`` episodes the greedy policy is rolled out from
    the standard start and the best network is kept. With ``out_dir``, ``model.pt`` (that network
    and its problem) and ``training.csv`` are written there. ``progress(done, total)`` after each round.
    """
    cfg = config if config is not None else branching_config()
    n, rules = problem.n_cirri, problem.rules
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    with torch_threads(cfg.threads):
        net = BranchingQNetwork(observation_size(n), n, cfg.hidden)
        target = copy.deepcopy(net)
        optimizer = adam(net.parameters(), cfg.learning_rate)
        buffer = ReplayBuffer(cfg.buffer_size, observation_size(n), 1)
        walkers = JointWalkers(_core(problem, cfg.max_steps), rules.max_legs, cfg.n_envs)
        no_mask = np.ones((cfg.n_envs, 1), np.bool_)
        best = (-np.inf, 0, copy.deepcopy(net.state_dict()))
        history, steps_done, grad_steps, episode = [], 0, 0, 0
        while episode < cfg.episodes:
            walkers.reset_rows(range(cfg.n_envs), rng, list(rng.random(cfg.n_envs) < cfg.random_start))
            eps = cfg.epsilon(episode)
            for group in optimizer.param_groups:
                group["lr"] = cfg.learning_rate_at(episode)
            last = np.full(cfg.n_envs, -1, np.int64)
            returns, losses = np.zeros(cfg.n_envs), []
            for t in range(cfg.max_steps):
                obs = walkers.obs.copy()
                requests = greedy_commands(net, obs, rules)
                explore = rng.random(cfg.n_envs) < eps
                if explore.any():
                    requests[explore] = rng.integers(0, 1 << n, int(explore.sum()), dtype=np.int64)
                walkers.step(requests, rng)
                end = np.full(cfg.n_envs, 0.0, np.float32)  # truncation only: never a terminal state
                last = buffer.add_batch(obs, walkers.executed, walkers.rew, end, walkers.obs, no_mask,
                                        last if t else None)
                returns += walkers.rew
                before, steps_done = steps_done, steps_done + cfg.n_envs
                if len(buffer) >= max(cfg.learning_starts, cfg.batch_size):
                    for _ in range(steps_done // cfg.train_every - before // cfg.train_every):
                        losses.append(_gradient_step(net, target, optimizer, buffer, rng, cfg, rules))
                        grad_steps += 1
                        if grad_steps % cfg.target_update == 0:
                            _update_target(target, net, cfg.tau)
            for b in range(min(cfg.n_envs, cfg.episodes - episode)):
                episode += 1
                row = {"episode": episode, "return": float(returns[b]),
                       "loss": float(np.mean(losses)) if losses else None, "epsilon": eps,
                       "eval_distance": None}
                if episode % cfg.eval_every == 0 or episode == cfg.episodes:
                    row["eval_distance"] = distance = greedy_rollout(net, problem, cfg.eval_steps, seed)[1]
                    if distance > best[0]:
                        best = (distance, episode, copy.deepcopy(net.state_dict()))
                history.append(row)
            if progress is not None:
                progress(episode, cfg.episodes)
        net.load_state_dict(best[2])
        commands, distance = greedy_rollout(net, problem, cfg.eval_steps, seed)
    seconds = time.perf_counter() - t0
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        save_torch({"format": BRANCHING_MODEL_FORMAT, "weights": net.state_dict(), "hidden": list(cfg.hidden),
                    "problem": problem_record(problem), "config": cfg.to_dict(), "seed": seed},
                   out / BRANCHING_MODEL_NAME)
        write_training_csv(history, out / CSV_NAME)
    plan_problem = replace(problem, steps=len(commands))
    extras = {"best_eval_distance": best[0], "best_episode": best[1], "episodes_done": episode,
              "training_seconds": seconds, "gradient_steps": grad_steps, "history": history}
    return execute_commands(plan_problem, "dqn", {**cfg.to_dict(), "max_legs": rules.max_legs, "branching": True},
                            commands, seed, seconds, extras)
