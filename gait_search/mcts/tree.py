"""The search tree as named arrays, in the shape of mctx's ``Tree``: its nodes, their children (commands) and outcomes.

A tree of capacity M for an N-cirrus walker with state size S is one :class:`Tree` of arrays
indexed by node; node 0 of a fresh tree is the root. A child is reached by a *command* (an N-bit
mask of legs, :mod:`walker.commands`); row ``children[p]`` holds the child nodes of ``p`` and
``commands[p]`` their commands, ``W`` slots per node.

A node is *opened* (its legal set looked at) the first time a simulation passes through it:

* while its legal set holds at most :data:`ENUMERATE_MAX_CHILDREN` commands, every legal command
  gets a slot, in the order of :func:`walker.rules.legal_commands_into` (by size, then leg order:
  with one leg per step, the legal legs in leg order), each ``UNEXPANDED`` until a simulation adds
  it; the node tries all of them before selection descends below it (classic UCT);
* past that, the node *widens progressively*: its children are sampled from a per-leg proposal
  (:mod:`.proposal`) into its slots as its visit count allows.

With ``p_switch < 1`` and chance nodes (:mod:`.chance`) a command has several outcomes (the
toggles that failed): the slot's child is the outcome where every toggle succeeded, and the others
hang from it by ``next_outcome``, all with the same parent.

Invariants: ``children[p, j] = c >= 0`` implies ``parent[c] = p`` and ``action[c] = commands[p, j]``;
``visits`` of a node equals the number of simulations that passed through it; the gait rules enter
only through which commands get slots (never as a penalty). ``value_sum`` and ``best_return`` are
measured from the node onward, so they do not depend on where the root is: a reused subtree keeps
exact statistics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from walker.rules import command_count
from gait_search.domain import domain_legal_commands, domain_legal_count

# A node lists its legal commands (and tries each) while it has at most this many; past it, it
# samples them by progressive widening. One leg per step always lists (N <= 63 legal legs), as
# UCT did; a joint walker of 14 cirri (thousands of legal commands) samples, because a search of
# a few hundred simulations cannot try thousands of children, and the proposal's first child (the
# lag-aware greedy command) is what it should try first.
ENUMERATE_MAX_CHILDREN = 64
SAMPLED_CHILDREN = 64  # slots of a node that samples: the most children progressive widening gives it

UNEXPANDED = -1  # a slot whose command no simulation has tried yet
NO_NODE = -1  # no parent (the root), no further outcome
NOT_OPENED = -1  # ``n_legal`` of a node whose legal set has not been looked at yet


class Tree(NamedTuple):
    """The arrays of a search tree (M nodes; row i describes node i; W slots per node).

    Attributes:
        parent: (M,) int64 node above, ``NO_NODE`` for the root.
        action: (M,) int64 command into the node (the root: the previous command, 0 at the start).
        step: (M,) int64 commands executed since the episode start.
        visits: (M,) int64 simulations through the node.
        n_legal: (M,) int64 legal commands at the node (``NOT_OPENED`` before it is opened).
        n_open: (M,) int64 how many more children the node may add: untried listed commands, or
            for a sampling node the samples that may still repeat a child before it stops widening.
        n_children: (M,) int64 slots in use.
        reward: (M,) float64 x-gain of the step into the node.
        value_sum: (M,) float64 sum of the returns backed up from the node onward.
        best_return: (M,) float64 the largest such return (``-inf`` before the first).
        failed: (M,) int64 the legs whose toggle failed on the way into the node (0: none).
        next_outcome: (M,) int64 the next outcome of the same command (``NO_NODE``: none).
        leaf_value: (M,) float64 the node's own leaf value (chance nodes' backup; ``-inf``: none).
        states: (M, S) float64 the physical state at the node (a snapshot; scoring never replays).
        proposal: (M, N) float64 per-leg marginal gains of a sampling node (:mod:`.proposal`).
        children: (M, W) int64 child node per slot, or ``UNEXPANDED``.
        commands: (M, W) int64 command per slot.
    """

    parent: np.ndarray
    action: np.ndarray
    step: np.ndarray
    visits: np.ndarray
    n_legal: np.ndarray
    n_open: np.ndarray
    n_children: np.ndarray
    reward: np.ndarray
    value_sum: np.ndarray
    best_return: np.ndarray
    failed: np.ndarray
    next_outcome: np.ndarray
    leaf_value: np.ndarray
    states: np.ndarray
    proposal: np.ndarray
    children: np.ndarray
    commands: np.ndarray


def slots_per_node(n: int, max_legs: int, allow_empty: bool) -> int:
    """W: the most children one node may hold (:func:`walker.rules.command_count`, up to the listing and sampling limits)."""
    return min(command_count(n, max_legs, allow_empty), max(ENUMERATE_MAX_CHILDREN, SAMPLED_CHILDREN))


def new_tree(s0, step0: int, capacity: int, n: int, width: int, previous_command: int) -> Tree:
    """A tree of ``capacity`` nodes of ``width`` slots holding only a root at state ``s0`` after
    ``step0`` commands (not opened yet; only rows below the node count are ever read)."""
    ints = [np.zeros(capacity, np.int64) for _ in range(7)]
    floats = [np.zeros(capacity) for _ in range(3)]
    chance = [np.zeros(capacity, np.int64), np.zeros(capacity, np.int64), np.zeros(capacity)]
    tree = Tree(*ints, *floats, *chance, np.empty((capacity, s0.shape[0])), np.empty((capacity, n)),
                np.empty((capacity, width), np.int64), np.empty((capacity, width), np.int64))
    tree.states[0] = s0
    init_node(tree, 0, NO_NODE, previous_command, step0, 0.0, 0)
    return tree


def grown(tree: Tree, n_nodes: int, capacity: int) -> Tree:
    """A copy of ``tree`` with room for ``capacity`` nodes, its first ``n_nodes`` rows kept."""
    out = []
    for a in tree:
        b = np.empty((capacity,) + a.shape[1:], a.dtype)
        b[:n_nodes] = a[:n_nodes]
        out.append(b)
    return Tree(*out)


@njit(cache=True, inline="always")
def init_node(tree, idx, from_node, command, t, gain, failed):
    """Fill row ``idx`` (its state in place) for the node reached from ``from_node`` by ``command``
    after ``t`` commands, with reward ``gain`` and the failed toggles ``failed``."""
    init_row(tree.parent, tree.action, tree.step, tree.visits, tree.n_legal, tree.n_open, tree.n_children, tree.reward,
             tree.value_sum, tree.best_return, tree.failed, tree.next_outcome, tree.leaf_value, idx, from_node, command,
             t, gain, failed)


@njit(cache=True, inline="always")
def init_row(parent, action, step, visits, n_legal, n_open, n_children, reward, value_sum, best_return, failed_legs,
             next_outcome, leaf_value, idx, from_node, command, t, gain, failed):
    """:func:`init_node` on the tree's arrays themselves (the simulation loop's form: a kernel that
    takes the :class:`Tree` tuple pays a reference count per array at every call)."""
    parent[idx] = from_node
    action[idx] = command
    step[idx] = t
    visits[idx] = 0
    n_legal[idx] = NOT_OPENED
    n_open[idx] = 0
    n_children[idx] = 0
    reward[idx] = gain
    value_sum[idx] = 0.0
    best_return[idx] = -np.inf
    failed_legs[idx] = failed
    next_outcome[idx] = NO_NODE
    leaf_value[idx] = -np.inf


@njit(cache=True, inline="always")
def legal_children(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, list_all, binom, out):
    """The size of the legal set at ``s``; when it is at most ``ENUMERATE_MAX_CHILDREN`` its
    commands are listed into ``out`` too. ``list_all``: no legal set of this problem is larger,
    so the count is skipped."""
    if not list_all:
        total = domain_legal_count(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom)
        if total > ENUMERATE_MAX_CHILDREN:
            return np.int64(min(total, 2.0 ** 62))
    return domain_legal_commands(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, out)


@njit(cache=True, inline="always")
def copy_state(dst, src):
    """``dst[:] = src`` for two state vectors, element by element (no temporary)."""
    for j in range(src.shape[0]):
        dst[j] = src[j]


@njit(cache=True, inline="always")
def q_value(tree, c, gamma, use_max):
    """Value of moving to child ``c``: its reward plus the mean (or best) return backed up from it."""
    return q_of(tree.reward, tree.value_sum, tree.best_return, tree.visits, c, gamma, use_max)


@njit(cache=True, inline="always")
def q_of(reward, value_sum, best_return, visits, c, gamma, use_max):
    """:func:`q_value` on the tree's arrays (for loops that must not take the :class:`Tree` tuple)."""
    if use_max:
        return reward[c] + gamma * best_return[c]
    return reward[c] + gamma * value_sum[c] / visits[c]


@njit(cache=True, inline="always")
def child_of(tree, node, command):
    """The child of ``node`` reached by ``command`` (its every-toggle-succeeded outcome), or ``UNEXPANDED``."""
    for j in range(tree.n_children[node]):
        if tree.commands[node, j] == command:
            return tree.children[node, j]
    return UNEXPANDED


@njit(cache=True)
def reroot(tree, new_root, out, queue):
    """Copy the subtree below ``new_root`` into the arrays of ``out`` (breadth first, new root = 0).

    Statistics are copied unchanged: ``value_sum`` is measured from each node onward, so it is
    exactly what a search rooted at ``new_root`` would have accumulated from the same simulations.
    ``queue`` is (M,) int64 scratch. Returns the number of nodes copied.
    """
    queue[0] = new_root
    head = 0
    tail = 1
    while head < tail:
        old = queue[head]
        out.action[head] = tree.action[old]
        out.step[head] = tree.step[old]
        out.visits[head] = tree.visits[old]
        out.n_legal[head] = tree.n_legal[old]
        out.n_open[head] = tree.n_open[old]
        out.n_children[head] = tree.n_children[old]
        out.reward[head] = tree.reward[old]
        out.value_sum[head] = tree.value_sum[old]
        out.best_return[head] = tree.best_return[old]
        out.failed[head] = tree.failed[old]
        out.next_outcome[head] = NO_NODE  # (chance trees are rebuilt every step, never rerooted)
        out.leaf_value[head] = tree.leaf_value[old]
        copy_state(out.states[head], tree.states[old])
        if tree.n_legal[old] > ENUMERATE_MAX_CHILDREN:
            copy_state(out.proposal[head], tree.proposal[old])
        for j in range(tree.n_children[old]):
            c = tree.children[old, j]
            out.commands[head, j] = tree.commands[old, j]
            if c >= 0:
                out.children[head, j] = tail
                out.parent[tail] = head
                queue[tail] = c
                tail += 1
            else:
                out.children[head, j] = c
        head += 1
    out.parent[0] = NO_NODE
    return tail
