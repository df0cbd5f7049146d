"""The two Q heads of the one DQN training loop: what differs between one leg and several per command.

The loop (:mod:`gait_search.dqn.train`), the replay buffer, checkpoints, ``model.pt``, the logs
and the greedy rollout are shared; a head says how the network's outputs become actions, how
it explores and what its TD loss regresses. :func:`head_for` picks the head from the rules:

- :class:`FlatHead` (``max_legs = 1``): one Q-value per action of ``Discrete(N)`` (``N + 1`` with
  the empty step), the masked Double DQN. Actions are action indices.
- :class:`BranchingHead` (``max_legs > 1``): the action-branching network
  (:class:`~gait_search.dqn.network.BranchingQNetwork`, ``2 N`` outputs where a flat head would
  need ``2^N``). Actions are command bitmasks.

  - **Decoding a legal command**: the per-leg argmax would toggle every leg whose toggle
    advantage ``Q_d(s, 1) - Q_d(s, 0)`` is positive; the rules couple the legs, so the decoded
    command is the *legal* command of highest summed advantage, found exactly by
    :func:`walker.rules.best_subset` (the env's :meth:`~walker.env.EuplotesEnv.best_command`).
    Unmasked (the study's penalty mode) it is the per-leg argmax.
  - **Target**: the paper's mean over branches, ``y = r + gamma * (1/N) sum_d Q_d^-(s', a'_d)``,
    with ``a'`` decoded from the online network at ``s'`` (Double DQN; the target network without
    ``double``); each head's ``Q_d(s, a_d)`` regresses on the same ``y`` (Huber, mean over heads).
  - **Exploration**: uniform random per-leg scores in [-1, 1], decoded like the network's: a
    random legal command (each leg about as likely in as out, as far as the rules allow).
"""

from __future__ import annotations

import numpy as np
import torch

from walker.env import bits_of, mask_of
from walker.env.core import OneLegActions
from walker.env.kernels import best_commands_rows
from walker.layout import OBS_MODES, OBS_PREVIOUS, obs_slice
from walker.rules import NO_LEGAL_COMMAND
from gait_search.dqn.config import BRANCHING_HEAD, FLAT_HEAD, head_name
from gait_search.dqn.network import BranchingQNetwork, QNetwork, masked_greedy, td_targets

TOGGLE = 1  # a branch's output 1: toggle the cirrus; output 0: leave it


class FlatHead:
    """One Q-value per action of the one-leg action space (see the module docstring)."""

    name = FLAT_HEAD

    def __init__(self, n_cirri: int, n_actions: int, rules, masked: bool):
        self.n, self.n_actions, self.rules, self.masked = n_cirri, n_actions, rules, masked
        self._space = OneLegActions(n_cirri, n_actions > n_cirri)  # the env's action space: actions -> commands

    def network(self, obs_dim: int, hidden) -> QNetwork:
        return QNetwork(obs_dim, self.n_actions, hidden)

    def greedy(self, net, obs: np.ndarray, legal: np.ndarray) -> np.ndarray:
        """The greedy actions among the ``legal`` ones (B, n_actions) bool."""
        with torch.no_grad():
            q = net(torch.from_numpy(obs)).numpy()
        return masked_greedy(q, legal)

    def act(self, net, obs, legal, epsilon: float, rng: np.random.Generator) -> np.ndarray:
        """Per walker, the greedy legal action, or with probability ``epsilon`` a uniform legal one."""
        actions = self.greedy(net, obs, legal)
        explore = rng.random(len(actions)) < epsilon
        for b in np.flatnonzero(explore):
            choices = np.flatnonzero(legal[b])
            if choices.size:  # none: the walker's episode has ended, its action is ignored
                actions[b] = choices[rng.integers(len(choices))]
        return actions

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        return actions

    def commands(self, actions: np.ndarray) -> np.ndarray:
        """Actions -> the commands they ask for (bitmasks; the empty action: 0)."""
        return self._space.commands(np.asarray(actions, np.int64), len(actions))

    def q_and_target(self, online, target, obs, act, rew, term, nxt, nmask, discount, cfg):
        """Q of the batch's actions and their masked (Double) DQN targets (one pass of the online
        network over both ends of the transitions)."""
        b = len(act)
        nxt_t = torch.from_numpy(nxt)
        both = online(torch.cat([torch.from_numpy(obs), nxt_t]))  # Q(s, .) and the online Q(s', .)
        q = both[:b].gather(1, torch.from_numpy(act)[:, None]).squeeze(1)
        with torch.no_grad():
            y = td_targets(both[b:].detach(), target(nxt_t), torch.from_numpy(rew), torch.from_numpy(term),
                           torch.from_numpy(nmask), torch.from_numpy(discount), cfg.reward_scale, cfg.double)
        return q, y


class BranchingHead:
    """One two-output branch per leg, over command bitmasks (see the module docstring)."""

    name = BRANCHING_HEAD

    def __init__(self, n_cirri: int, rules, masked: bool):
        self.n, self.rules, self.masked = n_cirri, rules, masked

    def network(self, obs_dim: int, hidden) -> BranchingQNetwork:
        return BranchingQNetwork(obs_dim, self.n, hidden)

    def decode(self, obs: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """The command of highest summed per-leg ``keys`` (B, N) in the observed states: the legal
        one when masked (the modes and the previous command are fields of the observation; the
        empty command where nothing is legal), the per-leg argmax otherwise."""
        if not self.masked:
            return mask_of(keys > 0)
        n = self.n
        gait = mask_of(obs[:, obs_slice(OBS_MODES, n)] > 0.5)
        previous = mask_of(obs[:, obs_slice(OBS_PREVIOUS, n)] > 0.5)
        out = best_commands_rows(gait, previous, np.ascontiguousarray(keys, np.float64), *self.rules.kernel_args,
                                 np.empty(len(gait), np.int64))
        return np.where(out == NO_LEGAL_COMMAND, 0, out)

    def greedy(self, net, obs: np.ndarray, legal=None) -> np.ndarray:
        with torch.no_grad():
            q = net(torch.from_numpy(obs))
        return self.decode(obs, toggle_advantages(q))

    def act(self, net, obs, legal, epsilon: float, rng: np.random.Generator) -> np.ndarray:
        with torch.no_grad():
            keys = toggle_advantages(net(torch.from_numpy(obs)))
        explore = rng.random(len(keys)) < epsilon
        keys[explore] = rng.uniform(-1.0, 1.0, (int(explore.sum()), self.n))
        return self.decode(obs, keys)

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        return bits_of(actions, self.n)

    def commands(self, actions: np.ndarray) -> np.ndarray:
        return np.asarray(actions, np.int64)

    def q_and_target(self, online, target, obs, act, rew, term, nxt, nmask, discount, cfg):
        """Each branch's Q of its own sub-action (B, N) and the shared mean-over-branches target."""
        b = len(act)
        nxt_t = torch.from_numpy(nxt)
        both = online(torch.cat([torch.from_numpy(obs), nxt_t]))  # (2B, N, 2)
        q = both[:b].gather(2, torch.from_numpy(bits_of(act, self.n)).long().unsqueeze(2)).squeeze(2)
        with torch.no_grad():
            target_next = target(nxt_t)
            chooser = both[b:].detach() if cfg.double else target_next  # Double DQN: the online net picks a'
            a_next = torch.from_numpy(bits_of(self.decode(nxt, toggle_advantages(chooser)), self.n)).long()
            v_next = target_next.gather(2, a_next.unsqueeze(2)).squeeze(2).mean(dim=1)
            y = (torch.from_numpy(rew) * cfg.reward_scale
                 + torch.from_numpy(discount) * (1.0 - torch.from_numpy(term)) * v_next)
        return q, y.unsqueeze(1).expand_as(q)


def toggle_advantages(q: torch.Tensor) -> np.ndarray:
    """(B, N, 2) Q -> (B, N) float64 ``Q_d(s, toggle) - Q_d(s, leave)``: the decoding scores."""
    return (q[..., TOGGLE] - q[..., 1 - TOGGLE]).double().numpy()


def head_for(rules, n_cirri: int, n_actions: int, masked: bool) -> FlatHead | BranchingHead:
    """The head :func:`~gait_search.dqn.config.head_name` names for ``rules``. ``n_actions``: the
    flat head's outputs (the env's ``Discrete`` size)."""
    if head_name(n_cirri, rules) == FlatHead.name:
        return FlatHead(n_cirri, n_actions, rules, masked)
    return BranchingHead(n_cirri, rules, masked)
