"""The MCTS kernels: one simulation is select, expand, evaluate, backup (mctx's split), on a :class:`.tree.Tree`.

- :func:`select` descends from the root by UCB1 on min-max-normalised Q among siblings
  (``Q(p, c) = reward[c] + gamma * V[c]``, with ``V = value_sum / visits`` for the ``mean`` backup or
  ``V = best_return`` for the ``max`` backup; with chance nodes the expectation over outcomes,
  :mod:`.chance`) while the node may not add a child, stopping at the depth limit or the horizon;
  with chance nodes it draws each command's outcome on the way;
- :func:`expand` adds a child there: a random untried listed command, or for a sampling node the
  proposal's next command (:mod:`.proposal`; a repeat adds nothing and the descent goes on);
- :func:`evaluate` values the leaf by the leaf mode (:mod:`.leaf`);
- :func:`backup` adds the return to every node on the path (with chance nodes: recomputes ``V``).

:func:`simulate` runs that loop; :func:`choose` picks the real command at the root. Every tie
(selection, expansion order, final choice) is broken at random from the seed. The kernels take
the tree (a :class:`.tree.Tree`), the settings (a :class:`Settings`) and preallocated scratch
(a :class:`Scratch`): nothing is allocated per simulation.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from gait_search.domain import NO_LEGAL_COMMAND, domain_best_command, domain_legal_commands, domain_step
from gait_search.mcts.chance import chance_backup, chance_q, decision_visits, draw_outcome, expand_outcome, outcome_of
from gait_search.mcts.leaf import evaluate, plays_leaf, static_leaf
from gait_search.mcts.modes import FINAL_BEST, FINAL_VISITS, general_loop
from gait_search.mcts.proposal import DUPLICATE_LIMIT, marginals_into, sample_command, widening_allows
from gait_search.mcts.tree import (ENUMERATE_MAX_CHILDREN, NOT_OPENED, UNEXPANDED, Tree, child_of, copy_state,
                                   init_node, init_row, legal_children, q_of)
from gait_search.rng import offer_max, randint


class Settings(NamedTuple):
    """The search's settings as the kernels take them (:class:`gait_search.configs.MCTSConfig` and the rules)."""

    horizon: int  # T: commands in the episode
    depth: int  # simulations stop this many commands below the root
    exploration: float
    gamma: float
    use_max: bool  # the max backup (else the mean)
    leaf_mode: int  # LEAF_*
    rollout_depth: int
    min_attached: int
    no_repeat: bool
    max_legs: int
    allow_empty: bool
    list_all: bool  # no legal set of the problem exceeds ENUMERATE_MAX_CHILDREN: never count first
    p_chance: float  # p_switch for chance nodes; 0: none (a step's outcome is sampled into the child)


class Scratch(NamedTuple):
    """Preallocated work arrays of the kernels (:func:`gait_search.mcts.driver.scratch_for`)."""

    state: np.ndarray  # (S,) a playout's state
    trial: np.ndarray  # (S,) a scored step's state
    draws: np.ndarray  # (N,) toggle uniforms of one step
    keys: np.ndarray  # (N,) per-leg keys and marginals
    listed: np.ndarray  # (ENUMERATE_MAX_CHILDREN,) legal commands of a playout state
    q: np.ndarray  # (W,) the children's Q at one node
    binom: np.ndarray  # (N+1, N+1) binomial table (legal-set sizes)
    obs: np.ndarray  # the learned value's observation, features and hidden rows
    features: np.ndarray
    hidden1: np.ndarray
    hidden2: np.ndarray


@njit(cache=True, inline="always")
def open_node(tree, node, prm, cfg, rng, sc):
    """Look at the legal set of ``node``: list it into its slots, or prepare its proposal."""
    count = legal_children(tree.states[node], tree.action[node], cfg.min_attached, cfg.no_repeat, cfg.max_legs,
                           cfg.allow_empty, cfg.list_all, sc.binom, tree.commands[node])
    tree.n_legal[node] = count
    if count <= ENUMERATE_MAX_CHILDREN:
        list_slots(tree.children, tree.n_children, tree.n_open, node, count)
    else:
        marginals_into(tree.states[node], prm, tree.step[node], cfg.horizon, tree.action[node], cfg.no_repeat,
                       tree.proposal[node], rng, sc.trial, sc.draws)
        tree.n_open[node] = DUPLICATE_LIMIT


@njit(cache=True, inline="always")
def list_slots(children, n_children, n_open, node, count):
    """The ``count`` listed commands of ``node`` (already in its row of ``commands``) become its untried slots."""
    for j in range(count):
        children[node, j] = UNEXPANDED
    n_children[node] = count
    n_open[node] = count


@njit(cache=True, inline="always")
def may_widen(n_legal, n_open, visits, n_children, node, width):
    """Whether ``node`` may add a child now (an untried listed command, or progressive widening's room)."""
    if n_open[node] == 0:
        return False
    return n_legal[node] <= ENUMERATE_MAX_CHILDREN or widening_allows(visits[node], n_children[node], width)


@njit(cache=True, inline="always")
def ucb_child(tree, p, exploration, cfg, rng, q):
    """UCB1 child of ``p`` on sibling-normalised Q; ties broken at random. ``q`` (W,) scratch."""
    if cfg.p_chance <= 0.0:
        return ucb_child_arrays(tree.children, tree.n_children, tree.visits, tree.reward, tree.value_sum,
                                tree.best_return, p, exploration, cfg.gamma, cfg.use_max, rng, q)
    qmin = np.inf
    qmax = -np.inf
    for j in range(tree.n_children[p]):
        c = tree.children[p, j]
        if c >= 0:
            q[j] = chance_q(tree, c, cfg.p_chance, cfg.gamma)
            qmin = min(qmin, q[j])
            qmax = max(qmax, q[j])
    log_n = math.log(tree.visits[p])
    best = -np.inf
    chosen = -1
    ties = 0
    for j in range(tree.n_children[p]):
        c = tree.children[p, j]
        if c >= 0:
            score = ucb_score(q[j], qmin, qmax, log_n, decision_visits(tree, c), exploration)
            best, chosen, ties = offer_max(score, c, best, chosen, ties, rng)
    return chosen


@njit(cache=True, inline="always")
def ucb_score(q, qmin, qmax, log_n, n_c, exploration):
    """UCB1 of a child of value ``q`` among siblings in ``[qmin, qmax]`` with ``n_c`` of the ``exp(log_n)`` visits."""
    scale = qmax - qmin
    return ((q - qmin) / scale if scale > 0 else 0.5) + exploration * math.sqrt(log_n / n_c)


@njit(cache=True, inline="always")
def ucb_child_arrays(children, n_children, visits, reward, value_sum, best_return, p, exploration, gamma, use_max, rng,
                     q):
    """:func:`ucb_child` of a tree without chance nodes, on the tree's arrays (the simulation loop's form)."""
    qmin = np.inf
    qmax = -np.inf
    for j in range(n_children[p]):
        c = children[p, j]
        if c >= 0:
            q[j] = q_of(reward, value_sum, best_return, visits, c, gamma, use_max)
            qmin = min(qmin, q[j])
            qmax = max(qmax, q[j])
    log_n = math.log(visits[p])
    best = -np.inf
    chosen = -1
    ties = 0
    for j in range(n_children[p]):
        c = children[p, j]
        if c >= 0:
            score = ucb_score(q[j], qmin, qmax, log_n, visits[c], exploration)
            best, chosen, ties = offer_max(score, c, best, chosen, ties, rng)
    return chosen


@njit(cache=True, inline="always")
def add_child(tree, node, j, command, idx, prm, rng, sc):
    """Row ``idx`` becomes the child of ``node`` in slot ``j`` by ``command`` (its snapshot stepped once)."""
    gain = stepped_copy(tree.states, idx, node, command, prm, rng, sc.draws)
    init_node(tree, idx, node, command, tree.step[node] + 1, gain, 0)
    tree.commands[node, j] = command
    tree.children[node, j] = idx
    return idx


@njit(cache=True, inline="always")
def stepped_copy(states, idx, node, command, prm, rng, draws):
    """Row ``idx`` of ``states`` becomes that of ``node`` after ``command``; returns the step's gain."""
    copy_state(states[idx], states[node])
    return domain_step(states[idx], command, prm, rng, draws)


@njit(cache=True, inline="always")
def untried_slot(children, n_open, n_children, node, rng):
    """A uniform pick among the untried slots of listed ``node``, in slot order (one ``randint``);
    it counts as tried."""
    pick = randint(rng, n_open[node])
    for j in range(n_children[node]):
        if children[node, j] == UNEXPANDED:
            if pick == 0:
                n_open[node] -= 1
                return j
            pick -= 1
    return -1


@njit(cache=True, inline="always")
def expand(tree, node, idx, prm, cfg, rng, sc):
    """Add row ``idx`` as a new child of ``node`` and return it, or ``UNEXPANDED`` when a sampling
    node's proposal repeated a child (nothing added)."""
    if tree.n_legal[node] <= ENUMERATE_MAX_CHILDREN:  # a listing node
        j = untried_slot(tree.children, tree.n_open, tree.n_children, node, rng)
        return add_child(tree, node, j, tree.commands[node, j], idx, prm, rng, sc)
    s = tree.states[node]
    prev = tree.action[node]
    if tree.n_children[node] == 0:  # the proposal's mode first: the greedy command by marginals
        command = domain_best_command(s, tree.proposal[node], prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs,
                                      cfg.allow_empty)
    else:
        command = sample_command(s, prev, tree.proposal[node], cfg.min_attached, cfg.no_repeat, cfg.max_legs,
                                 cfg.allow_empty, rng, sc.keys)
        if command == NO_LEGAL_COMMAND or child_of(tree, node, command) != UNEXPANDED:
            tree.n_open[node] -= 1  # a repeat: the node is saturated after DUPLICATE_LIMIT of them
            return UNEXPANDED
    j = tree.n_children[node]
    tree.n_children[node] += 1
    if tree.n_children[node] == tree.children.shape[1]:
        tree.n_open[node] = 0
    return add_child(tree, node, j, command, idx, prm, rng, sc)


@njit(cache=True, inline="always")
def select(tree, root, n_nodes, limit, prm, cfg, rng, sc):
    """Descend from ``root`` to this simulation's leaf; returns ``(leaf, n_nodes)``.

    A node is opened when first reached; one that may add a child does (the new child is the
    leaf), else UCB1 picks the child to descend to (with chance nodes, then the outcome, expanded
    as the leaf when it is new). A terminal node is the leaf itself.
    """
    step, n_legal, n_open, visits, n_children = tree.step, tree.n_legal, tree.n_open, tree.visits, tree.n_children
    width = tree.children.shape[1]
    node = root
    while True:
        if step[node] >= limit:
            return node, n_nodes
        if n_legal[node] == NOT_OPENED:
            open_node(tree, node, prm, cfg, rng, sc)
        if n_legal[node] == 0:
            return node, n_nodes
        if may_widen(n_legal, n_open, visits, n_children, node, width):
            child = expand(tree, node, n_nodes, prm, cfg, rng, sc)
            if child != UNEXPANDED:
                return child, n_nodes + 1
        c = ucb_child(tree, node, cfg.exploration, cfg, rng, sc.q)
        if cfg.p_chance > 0.0:
            failed = draw_outcome(tree.action[c], sc.draws.shape[0], cfg.p_chance, rng)
            o = outcome_of(tree, c, failed)
            if o < 0:
                return expand_outcome(tree, c, failed, n_nodes, prm, sc.draws), n_nodes + 1
            c = o
        node = c


@njit(cache=True, inline="always")
def backup(tree, node, root, value, cfg):
    """Add the return ``value`` (from ``node`` onward) to every node from ``node`` up to ``root``."""
    if cfg.p_chance > 0.0:
        chance_backup(tree, node, root, value, cfg.p_chance, cfg.gamma)
        return
    backup_arrays(tree.visits, tree.value_sum, tree.best_return, tree.reward, tree.parent, node, root, value, cfg.gamma)


@njit(cache=True, inline="always")
def backup_arrays(visits, value_sum, best_return, reward, parent, node, root, value, gamma):
    """:func:`backup` of a tree without chance nodes, on the tree's arrays (the simulation loop's form)."""
    while True:
        visits[node] += 1
        value_sum[node] += value
        best_return[node] = max(best_return[node], value)
        if node == root:
            break
        value = reward[node] + gamma * value
        node = parent[node]


def simulate(tree, n_nodes, root, n_sims, prm, cfg, rng, sc, net, inv_len, rim):
    """Run up to ``n_sims`` simulations from ``root`` (fewer when the tree fills up: one node each);
    returns the new node count. The driver's entry: the tuples travel as fields (:func:`_simulate_fields`)."""
    return _simulate_fields(n_nodes, root, n_sims, prm, rng, inv_len, rim, general_loop(cfg), *tree, *cfg, *sc, *net)


# where each tuple's fields end in :func:`_simulate_fields`' ``fields`` (globals: numba slices tuples by constants)
_TREE_END = len(Tree._fields)
_SETTINGS_END = _TREE_END + len(Settings._fields)
_SCRATCH_END = _SETTINGS_END + len(Scratch._fields)


@njit(cache=True)
def _simulate_fields(n_nodes, root, n_sims, prm, rng, inv_len, rim, general, *fields):
    """:func:`simulate_tuples` given the tuples field by field: numba types a tuple argument in Python
    (~9 us a call for these 50 fields; a one-leg step's whole search is ~100 us), bare arrays in C."""
    tree = Tree(*fields[:_TREE_END])
    cfg = Settings(*fields[_TREE_END:_SETTINGS_END])
    sc = Scratch(*fields[_SETTINGS_END:_SCRATCH_END])
    net = fields[_SCRATCH_END:]
    return simulate_tuples(tree, n_nodes, root, n_sims, prm, cfg, rng, sc, net, inv_len, rim, general)


@njit(cache=True)
def simulate_tuples(tree, n_nodes, root, n_sims, prm, cfg, rng, sc, net, inv_len, rim, general):
    """:func:`simulate` (the kernel, for callers in numba); ``general``: :func:`.modes.general_loop` of ``cfg``."""
    if general is None:  # (the general loop below is then not compiled)
        return simulate_listed(tree, n_nodes, root, n_sims, prm, cfg, rng, sc, net, inv_len, rim)
    capacity = tree.parent.shape[0]
    limit = min(tree.step[root] + cfg.depth, cfg.horizon)
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node, n_nodes = select(tree, root, n_nodes, limit, prm, cfg, rng, sc)
        value = evaluate(tree, node, prm, limit, cfg, rng, sc, net, inv_len, rim)
        backup(tree, node, root, value, cfg)
    return n_nodes


@njit(cache=True)
def simulate_listed(tree, n_nodes, root, n_sims, prm, cfg, rng, sc, net, inv_len, rim):
    """:func:`simulate` where every node lists its children and there are no chance nodes: the same
    select, expand, evaluate and backup (the same draws, the same tree), on the tree's arrays.

    Why a second loop: numba counts a reference to every array of a tuple (the tree's 17, the
    scratch's 12) each time a kernel takes the tuple, and the tuple-taking kernels cost one-leg
    search 2.5 times its time. Only the playing leaf modes (:func:`evaluate`) take tuples here.
    """
    (parent, action, step, visits, n_legal, n_open, n_children, reward, value_sum, best_return, failed, next_outcome,
     leaf_value, states, _, children, commands) = tree
    q, draws = sc.q, sc.draws
    capacity = parent.shape[0]
    limit = min(step[root] + cfg.depth, cfg.horizon)
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node = root  # select (as :func:`select` on a listed tree)
        while step[node] < limit:
            if n_legal[node] == NOT_OPENED:
                count = domain_legal_commands(states[node], action[node], cfg.min_attached, cfg.no_repeat,
                                              cfg.max_legs, cfg.allow_empty, commands[node])
                n_legal[node] = count
                list_slots(children, n_children, n_open, node, count)
            if n_legal[node] == 0:
                break
            if n_open[node] > 0:  # expand (as :func:`expand`): the new child is the leaf
                j = untried_slot(children, n_open, n_children, node, rng)
                command = commands[node, j]
                gain = stepped_copy(states, n_nodes, node, command, prm, rng, draws)
                init_row(parent, action, step, visits, n_legal, n_open, n_children, reward, value_sum, best_return,
                         failed, next_outcome, leaf_value, n_nodes, node, command, step[node] + 1, gain, 0)
                children[node, j] = n_nodes
                node = n_nodes
                n_nodes += 1
                break
            node = ucb_child_arrays(children, n_children, visits, reward, value_sum, best_return, node,
                                    cfg.exploration, cfg.gamma, cfg.use_max, rng, q)
        if plays_leaf(cfg):
            value = evaluate(tree, node, prm, limit, cfg, rng, sc, net, inv_len, rim)
        else:
            value = static_leaf(states[node], step[node], prm, cfg)
        backup_arrays(visits, value_sum, best_return, reward, parent, node, root, value, cfg.gamma)
    return n_nodes


@njit(cache=True)
def choose(tree, root, final_mode, cfg, general, rng):
    """The root's command by the final mode (``FINAL_*``), ties at random; ``NO_LEGAL_COMMAND`` if
    none was visited. With chance nodes: the best expected value (UCB1 without exploration).
    ``general``: :func:`.modes.general_loop` of ``cfg`` (``None``: the chance branch is not compiled)."""
    if general is not None and cfg.p_chance > 0.0:
        if tree.visits[root] == 0 or tree.n_legal[root] <= 0:
            return NO_LEGAL_COMMAND
        c = ucb_child(tree, root, 0.0, cfg, rng, np.empty(tree.children.shape[1]))
        return tree.action[c] if c >= 0 else NO_LEGAL_COMMAND
    return choose_arrays(tree.children, tree.n_children, tree.commands, tree.visits, tree.reward, tree.value_sum,
                         tree.best_return, root, final_mode, cfg.gamma, rng)


@njit(cache=True)
def choose_arrays(children, n_children, commands, visits, reward, value_sum, best_return, root, final_mode, gamma, rng):
    """:func:`choose` without chance nodes, on the tree's arrays: what the driver calls every real
    step (numba types a :class:`Tree` argument far slower than bare arrays)."""
    best = -np.inf
    chosen = NO_LEGAL_COMMAND
    ties = 0
    for j in range(n_children[root]):
        c = children[root, j]
        if c < 0 or visits[c] == 0:
            continue
        if final_mode == FINAL_VISITS:
            score = float(visits[c])
        else:
            score = q_of(reward, value_sum, best_return, visits, c, gamma, final_mode == FINAL_BEST)
        best, chosen, ties = offer_max(score, commands[root, j], best, chosen, ties, rng)
    return chosen
