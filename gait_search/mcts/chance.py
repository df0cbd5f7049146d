"""Chance nodes for failed toggles (``0 < p_switch < 1``): values are expectations over chance.

With unreliable commands a command is a *chance* event: the toggle succeeds with probability
``p = p_switch`` or fails. A tree that steps its snapshot once per child stores one sampled
outcome, and a max backup then credits the search with its luck. Here the decision child of leg
``k`` (``children[n, k] = c``, the *success* outcome, its toggle done) has a sibling outcome
``f = fail_child[c]`` (the same command, its toggle failed; the stretch release of the commanded
cirrus follows from the toggle, so there are exactly two outcomes). The value of the command is

    Q(n, k) = p * (reward[c] + gamma V(c)) + (1 - p) * (reward[f] + gamma V(f))   (both expanded)
    Q(n, k) = reward[c] + gamma V(c)                                           (f not yet expanded)

and a node's value ``V(n) = best_return[n]`` is the max over its decisions of ``Q`` (and of its own
leaf value, as the deterministic max backup keeps it): max only over decisions, expectations over
chance. A simulation descends by UCB1 over decisions, then samples the outcome by its probability
from the tree's rng; a missing failure outcome is expanded as the simulation's leaf. The backup
recomputes ``V`` along the path (a node's parent is the decision node, for both outcomes), so it is
exact for the expanded tree. ``visits`` and ``value_sum`` are kept as in the plain tree.

The tree is rebuilt every real step (no subtree reuse: the real outcome picks one of the two
subtrees, and the extra arrays are not rerooted).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gait_search.domain import domain_execute
from gait_search.mcts.search import evaluate, expand, is_terminal
from gait_search.mcts.tree import Tree, copy_state, grown, init_node
from gait_search.rng import offer_max, uniform

SUCCEEDS, FAILS = 0.0, 1.0  # the toggle uniform of each outcome: below any p_switch > 0, above any p_switch <= 1
NO_OUTCOME = -1  # ``fail_child`` of a node whose failure outcome is not expanded (and of failure nodes)


@njit(cache=True, inline="always")
def chance_q(visits, reward, best_return, fail_child, c, p, gamma):
    """Expected value of the command into success node ``c`` (its failure ``fail_child[c]`` if expanded)."""
    q = reward[c] + gamma * best_return[c]
    f = fail_child[c]
    if f < 0:
        return q
    return p * q + (1.0 - p) * (reward[f] + gamma * best_return[f])


@njit(cache=True, inline="always")
def decision_visits(visits, fail_child, c):
    f = fail_child[c]
    return visits[c] + (visits[f] if f >= 0 else 0)


@njit(cache=True)
def chance_ucb(children, visits, reward, best_return, fail_child, node, p, exploration, gamma, rng, q):
    """UCB1 over the decisions of fully expanded ``node`` on sibling-normalised expected Q (``q``: (N,)
    scratch for the decisions' values, ``nan`` where the leg is no decision)."""
    for k in range(children.shape[1]):
        c = children[node, k]
        q[k] = chance_q(visits, reward, best_return, fail_child, c, p, gamma) if c >= 0 else np.nan
    low = np.nanmin(q)
    scale = np.nanmax(q) - low
    log_n = math.log(visits[node])
    best = -np.inf
    chosen = -1
    ties = 0
    for k in range(children.shape[1]):
        if np.isnan(q[k]):
            continue
        c = children[node, k]
        bonus = exploration * math.sqrt(log_n / decision_visits(visits, fail_child, c))
        best, chosen, ties = offer_max(((q[k] - low) / scale if scale > 0 else 0.5) + bonus, c, best, chosen, ties,
                                       rng)
    return chosen


@njit(cache=True)
def expand_failure(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
                   fail_child, c, idx, prm, min_attached, no_repeat, mask):
    """Row ``idx`` becomes the failure outcome of success node ``c`` (same parent, same command)."""
    node = parent[c]
    leg = action[c]
    copy_state(states[idx], states[node])
    gain = domain_execute(states[idx], leg, FAILS, prm)
    init_node(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
              idx, node, leg, step[node] + 1, gain, min_attached, no_repeat, mask)
    fail_child[c] = idx
    fail_child[idx] = NO_OUTCOME
    return idx


@njit(cache=True)
def chance_backup(parent, step, visits, reward, value_sum, best_return, children, fail_child, leaf_value, leaf, root,
                  value, p, gamma):
    """Record ``value`` as ``leaf``'s leaf value, then recompute ``V`` from ``leaf`` up to ``root``."""
    leaf_value[leaf] = value
    node = leaf
    ret = value
    for _ in range(step[leaf] - step[root] + 1):  # both outcomes of a command sit one step below its node
        visits[node] += 1
        value_sum[node] += ret
        best_return[node] = node_value(children, visits, reward, best_return, fail_child, leaf_value, node, p, gamma)
        ret = reward[node] + gamma * ret
        node = parent[node]


@njit(cache=True, inline="always")
def node_value(children, visits, reward, best_return, fail_child, leaf_value, node, p, gamma):
    """``V(node)``: the max over its decisions of their expected value, and of its own leaf value."""
    v = leaf_value[node]
    for k in range(children.shape[1]):
        if children[node, k] >= 0:
            v = max(v, chance_q(visits, reward, best_return, fail_child, children[node, k], p, gamma))
    return v


@njit(cache=True)
def simulate_chance(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
                    fail_child, leaf_value, n_nodes, root, n_sims, prm, p, horizon, depth, exploration, gamma,
                    leaf_mode, rollout_depth, min_attached, no_repeat, rng):
    """Run up to ``n_sims`` simulations from ``root`` (``prm``: the model with reliable commands, for
    the success outcomes, the leaves and the expansions); returns the new node count."""
    mask = np.zeros(children.shape[1], np.bool_)
    scratch = np.empty(states.shape[1])
    trial = np.empty(states.shape[1])
    q = np.empty(children.shape[1])
    capacity = parent.shape[0]
    limit = min(step[root] + depth, horizon)
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node = root
        leaf = -1
        while leaf < 0:
            if is_terminal(step, n_legal, node, limit):
                leaf = node
            elif n_open[node] > 0:  # a new decision: its success outcome is the leaf
                leaf = expand(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states,
                              children, node, n_nodes, prm, min_attached, no_repeat, rng, mask)
                fail_child[leaf] = NO_OUTCOME
                n_nodes += 1
            else:
                c = chance_ucb(children, visits, reward, best_return, fail_child, node, p, exploration, gamma, rng, q)
                if uniform(rng) < p:
                    node = c
                elif fail_child[c] >= 0:
                    node = fail_child[c]
                else:
                    leaf = expand_failure(parent, action, step, visits, n_legal, n_open, reward, value_sum,
                                          best_return, states, children, fail_child, c, n_nodes, prm, min_attached,
                                          no_repeat, mask)
                    n_nodes += 1
        value = evaluate(action, step, states, leaf, leaf_mode, prm, limit, horizon, rollout_depth, gamma,
                         min_attached, no_repeat, rng, scratch, trial, mask)
        chance_backup(parent, step, visits, reward, value_sum, best_return, children, fail_child, leaf_value, leaf, root,
                      value, p, gamma)
    return n_nodes


class ChanceTree:
    """A plain :class:`Tree` plus the outcome links and leaf values, all grown together."""

    def __init__(self, tree: Tree):
        self.tree = tree
        self.n_nodes = 1
        self.fail_child = np.full(tree.parent.shape[0], NO_OUTCOME, np.int64)
        self.leaf_value = np.full(tree.parent.shape[0], -np.inf)

    @property
    def capacity(self) -> int:
        return self.tree.parent.shape[0]

    def ensure(self, free: int) -> None:
        need = self.n_nodes + free
        capacity = self.tree.parent.shape[0]
        if need > capacity:
            new = max(need, 2 * capacity)
            self.tree = grown(self.tree, self.n_nodes, new)
            self.fail_child = np.concatenate([self.fail_child, np.full(new - capacity, NO_OUTCOME, np.int64)])
            self.leaf_value = np.concatenate([self.leaf_value, np.full(new - capacity, -np.inf)])

    def simulate(self, n_sims, prm, p, horizon, config, leaf_mode, rules, rng) -> int:
        before = self.n_nodes
        self.n_nodes = int(simulate_chance(*self.tree, self.fail_child, self.leaf_value, self.n_nodes, 0, n_sims, prm,
                                           p, horizon, config.depth, config.exploration, config.gamma, leaf_mode,
                                           config.rollout_depth, rules.min_attached, rules.no_repeat, rng))
        return self.n_nodes - before

    def choose(self, p, gamma, rng) -> int:
        """The root's command (0-based) of the best expected value, ties at random; -1 if none
        (UCB1 without exploration: the argmax of the normalised expected values)."""
        t = self.tree
        if t.visits[0] == 0 or t.n_legal[0] == 0:
            return -1
        c = chance_ucb(t.children, t.visits, t.reward, t.best_return, self.fail_child, 0, p, 0.0, gamma, rng,
                       np.empty(t.children.shape[1]))
        return int(t.action[c]) if c >= 0 else -1
