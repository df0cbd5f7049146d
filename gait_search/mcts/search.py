"""The MCTS kernels: one simulation is select, expand, evaluate, backup (mctx's split), on a :class:`Tree`.

Each kernel takes the tree arrays it reads, named like the :class:`Tree` fields.

- :func:`select` descends from the root by UCB1 on min-max-normalised Q among siblings
  (``Q(p, c) = reward[c] + gamma * V[c]``, with ``V = value_sum / visits`` for the ``mean`` backup or
  ``V = best_return`` for the ``max`` backup) while the node is fully expanded, stopping at the
  depth limit or the horizon;
- :func:`expand` adds a random untried legal child there (its snapshot stepped once);
- :func:`evaluate` values the leaf by the leaf mode (``LEAF_*`` in :mod:`.modes`; ``LEAF_LEARNED``:
  :func:`gait_search.value.net.learned_leaf`, called by :func:`simulate` with the weights);
- :func:`backup` adds the return to every node on the path.

:func:`simulate` runs that loop; :func:`choose` picks the real command at the root. Every tie
(selection, expansion order, final choice) is broken at random from the seed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gait_search.domain import LAG, domain_committed, domain_legal, domain_step
from gait_search.mcts.modes import (BACKUP_MAX, FINAL_BEST, FINAL_VISITS, LEAF_COMMITTED, LEAF_GREEDY,
                                    LEAF_LEARNED, LEAF_ROLLOUT)
from gait_search.mcts.tree import UNEXPANDED, borrowing_kernel, copy_state, init_node, q_value
from gait_search.rng import offer_max, random_true
from gait_search.value.net import learned_leaf


@borrowing_kernel
def ucb_child(children, visits, reward, value_sum, best_return, p, exploration, gamma, use_max, rng):
    """UCB1 child of fully expanded node ``p`` on sibling-normalised Q; ties broken at random."""
    n = children.shape[1]
    qmin = np.inf
    qmax = -np.inf
    for k in range(n):
        c = children[p, k]
        if c >= 0:
            q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
            qmin = min(qmin, q)
            qmax = max(qmax, q)
    scale = qmax - qmin
    log_n = math.log(visits[p])
    best = -np.inf
    chosen = -1
    ties = 0
    for k in range(n):
        c = children[p, k]
        if c < 0:
            continue
        q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
        score = ((q - qmin) / scale if scale > 0 else 0.5) + exploration * math.sqrt(log_n / visits[c])
        best, chosen, ties = offer_max(score, c, best, chosen, ties, rng)
    return chosen


@njit(cache=True, inline="always")
def is_terminal(step, n_legal, node, limit):
    """No simulation goes below ``node``: the depth limit (or horizon) is reached, or nothing is legal."""
    return step[node] >= limit or n_legal[node] == 0


@borrowing_kernel
def select(step, visits, n_legal, n_open, reward, value_sum, best_return, children, root, limit, exploration, gamma,
           use_max, rng):
    """Descend from ``root`` by UCB1 to a node that is terminal or has an untried legal child."""
    node = root
    while not is_terminal(step, n_legal, node, limit) and n_open[node] == 0:
        node = ucb_child(children, visits, reward, value_sum, best_return, node, exploration, gamma, use_max, rng)
    return node


@borrowing_kernel
def expand(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
           node, child, prm, min_attached, no_repeat, rng, mask):
    """Make row ``child`` a random untried legal child of ``node``; returns ``child``."""
    for k in range(mask.shape[0]):
        mask[k] = children[node, k] == UNEXPANDED
    leg = random_true(mask, n_open[node], rng)
    copy_state(states[child], states[node])
    gain = domain_step(states[child], leg, prm, rng)
    init_node(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
              child, node, leg, step[node] + 1, gain, min_attached, no_repeat, mask)
    children[node, leg] = child
    n_open[node] -= 1
    return child


@borrowing_kernel
def greedy_leg(s, prm, t, horizon, rng, trial, mask):
    """The lagged-greedy command at ``s`` after ``t`` commands: the legal leg (``mask``) that moves
    the cell farthest ``LAG`` steps ahead (clipped to the horizon), ties at random."""
    best = -np.inf
    best_leg = -1
    ties = 0
    for k in range(mask.shape[0]):
        if not mask[k]:
            continue
        copy_state(trial, s)
        score = domain_step(trial, k, prm, rng) + domain_committed(trial, prm, min(LAG, horizon - t - 1))
        best, best_leg, ties = offer_max(score, k, best, best_leg, ties, rng)
    return best_leg


@borrowing_kernel
def playout_value(s, prm, t, stop, horizon, previous_leg, greedy, min_attached, no_repeat, gamma, rng, scratch,
                  trial, mask):
    """The return of playing from ``s`` (after ``t`` commands) until step ``stop``, then the committed gain.

    The commands are random legal ones, or lagged-greedy ones when ``greedy``. A playout that
    finds no legal command ends there (without the committed part).
    """
    copy_state(scratch, s)
    value = 0.0
    discount = 1.0
    prev = previous_leg
    while t < stop:
        count = domain_legal(scratch, prev, min_attached, no_repeat, mask)
        if count == 0:
            return value
        if greedy:
            leg = greedy_leg(scratch, prm, t, horizon, rng, trial, mask)
        else:
            leg = random_true(mask, count, rng)
        value += discount * domain_step(scratch, leg, prm, rng)
        discount *= gamma
        prev = leg
        t += 1
    return value + discount * domain_committed(scratch, prm, horizon - t)


@borrowing_kernel
def evaluate(action, step, states, node, leaf_mode, prm, limit, horizon, rollout_depth, gamma, min_attached,
             no_repeat, rng, scratch, trial, mask):
    """The leaf's value: what the leaf mode (``LEAF_*``) adds for the future below ``node``.

    ``LEAF_GREEDY`` plays down to ``limit + rollout_depth``, so leaves reached at different depths
    are valued over the same number of future steps and compare fairly.
    """
    t = step[node]
    if leaf_mode == LEAF_COMMITTED:
        return domain_committed(states[node], prm, horizon - t)
    if leaf_mode == LEAF_ROLLOUT:
        return playout_value(states[node], prm, t, min(t + rollout_depth, horizon), horizon, action[node], False,
                             min_attached, no_repeat, gamma, rng, scratch, trial, mask)
    if leaf_mode == LEAF_GREEDY:
        return playout_value(states[node], prm, t, min(limit + rollout_depth, horizon), horizon, action[node], True,
                             min_attached, no_repeat, gamma, rng, scratch, trial, mask)
    return 0.0


@borrowing_kernel
def backup(parent, visits, reward, value_sum, best_return, node, root, value, gamma):
    """Add the return ``value`` (from ``node`` onward) to every node from ``node`` up to ``root``."""
    while True:
        visits[node] += 1
        value_sum[node] += value
        best_return[node] = max(best_return[node], value)
        if node == root:
            break
        value = reward[node] + gamma * value
        node = parent[node]


@njit(cache=True)
def simulate(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
             n_nodes, root, n_sims, prm, horizon, depth, exploration, gamma, backup_mode, leaf_mode, rollout_depth,
             min_attached, no_repeat, rng):
    """Run up to ``n_sims`` simulations from ``root``; returns the new node count.

    Stops early when the tree is full (a simulation adds at most one node). Every leaf mode but
    ``LEAF_LEARNED``, which needs the weights: :func:`simulate_valued`.
    """
    one, nothing, nothing2 = np.ones(1), np.zeros(1), np.zeros((1, 1))  # placeholder weights, never read
    return simulate_valued(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states,
                           children, n_nodes, root, n_sims, prm, horizon, depth, exploration, gamma, backup_mode,
                           leaf_mode, rollout_depth, min_attached, no_repeat, rng,
                           (one, one, nothing2, nothing, nothing2, nothing, nothing, nothing), 1.0, 1.0)


@njit(cache=True)
def simulate_valued(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
                    n_nodes, root, n_sims, prm, horizon, depth, exploration, gamma, backup_mode, leaf_mode,
                    rollout_depth, min_attached, no_repeat, rng, net, inv_len, rim):
    """:func:`simulate` with the learned value: ``net`` (the weights of
    :class:`gait_search.value.net.ValueNet` as a tuple), ``inv_len`` and ``rim`` (the observation's
    scales) serve ``LEAF_LEARNED``; the other leaf modes ignore them.
    """
    mask = np.zeros(children.shape[1], np.bool_)
    scratch = np.empty(states.shape[1])
    trial = np.empty(states.shape[1])
    obs = np.empty(net[0].shape[0] - 1, np.float32)  # the value's scratch: observation, features, hidden rows
    features = np.empty(net[0].shape[0])
    hidden1, hidden2 = np.empty(net[3].shape[0]), np.empty(net[3].shape[0])
    capacity = parent.shape[0]
    limit = min(step[root] + depth, horizon)
    use_max = backup_mode == BACKUP_MAX
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node = select(step, visits, n_legal, n_open, reward, value_sum, best_return, children, root, limit,
                      exploration, gamma, use_max, rng)
        if not is_terminal(step, n_legal, node, limit):  # the new child is the leaf of this simulation
            node = expand(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states,
                          children, node, n_nodes, prm, min_attached, no_repeat, rng, mask)
            n_nodes += 1
        if leaf_mode == LEAF_LEARNED:
            value = learned_leaf(states[node], action[node], horizon - step[node], prm, inv_len, rim, net, obs,
                                 features, hidden1, hidden2)
        else:
            value = evaluate(action, step, states, node, leaf_mode, prm, limit, horizon, rollout_depth, gamma,
                             min_attached, no_repeat, rng, scratch, trial, mask)
        backup(parent, visits, reward, value_sum, best_return, node, root, value, gamma)
    return n_nodes


@njit(cache=True)
def choose(visits, reward, value_sum, best_return, children, root, final_mode, gamma, rng):
    """The root's command by the final mode (``FINAL_*``), ties at random; -1 if none was visited."""
    best = -np.inf
    chosen = -1
    ties = 0
    for k in range(children.shape[1]):
        c = children[root, k]
        if c < 0 or visits[c] == 0:
            continue
        if final_mode == FINAL_VISITS:
            score = float(visits[c])
        else:
            score = q_value(visits, reward, value_sum, best_return, c, gamma, final_mode == FINAL_BEST)
        best, chosen, ties = offer_max(score, k, best, chosen, ties, rng)
    return chosen
