"""The search tree as named arrays, in the shape of mctx's ``Tree``, and the kernels that build it.

A tree of capacity M for an N-cirrus walker with state size S is one :class:`Tree` of arrays
indexed by node; node 0 of a fresh tree is the root. The kernels take the arrays they read as
arguments named like the fields (``simulate(*tree, ...)`` passes them all, in field order): numba
reads named arrays as fast as bare ones, while a NamedTuple argument costs a few microseconds per
call and extra reference counting inside the loops.

Invariants: ``children[p, k] = c`` implies ``parent[c] = p`` and ``action[c] = k``; ``visits`` of
a node equals the number of simulations that passed through it; the gait rules enter only through
the ``ILLEGAL`` entries of ``children`` (an action mask, never a penalty). ``value_sum`` and
``best_return`` are measured from the node onward, so they do not depend on where the root is: a
reused subtree keeps exact statistics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from gait_search.domain import domain_legal

# The kernels of one simulation only borrow the tree's arrays (their caller owns them), so they are
# compiled without numba's reference counting (its ``_nrt=False`` option, which numba does not
# document): with it, every array argument costs two atomic operations per call, which made the
# select/expand/evaluate/backup split ~35% slower than the fused loop it replaced. Such a kernel
# must not allocate, not even a temporary (copy states with ``copy_state``); a kernel that
# allocates fails to compile ("NRT required but not enabled").
borrowing_kernel = njit(cache=True, _nrt=False)

UNEXPANDED, ILLEGAL = -1, -2  # entries of ``children`` that are no node: legal and untried, or illegal
NO_PARENT = -1  # ``parent`` of the root


class Tree(NamedTuple):
    """The arrays of a search tree (M nodes; row i describes node i).

    Attributes:
        parent: (M,) int64 node above, ``NO_PARENT`` for the root.
        action: (M,) int64 0-based leg commanded into the node (the root: the previous command).
        step: (M,) int64 commands executed since the episode start.
        visits: (M,) int64 simulations through the node.
        n_legal: (M,) int64 legal commands at the node.
        n_open: (M,) int64 legal commands not yet expanded.
        reward: (M,) float64 x-gain of the step into the node.
        value_sum: (M,) float64 sum of the returns backed up from the node onward.
        best_return: (M,) float64 the largest such return (``-inf`` before the first).
        states: (M, S) float64 the physical state at the node (a snapshot; scoring never replays).
        children: (M, N) int64 child node per leg, or ``UNEXPANDED`` / ``ILLEGAL``.
    """

    parent: np.ndarray
    action: np.ndarray
    step: np.ndarray
    visits: np.ndarray
    n_legal: np.ndarray
    n_open: np.ndarray
    reward: np.ndarray
    value_sum: np.ndarray
    best_return: np.ndarray
    states: np.ndarray
    children: np.ndarray


def empty_tree(capacity: int, state_size: int, n: int) -> Tree:
    """Arrays for ``capacity`` nodes (only rows below the node count are ever read)."""
    ints = [np.zeros(capacity, np.int64) for _ in range(6)]
    floats = [np.zeros(capacity) for _ in range(3)]
    return Tree(*ints, *floats, np.empty((capacity, state_size)), np.empty((capacity, n), np.int64))


def new_tree(s0, step0: int, capacity: int, n: int, min_attached: int, no_repeat: bool, previous_leg: int) -> Tree:
    """A tree holding only a root at state ``s0`` after ``step0`` commands."""
    tree = empty_tree(capacity, s0.shape[0], n)
    tree.states[0] = s0
    init_node(*tree, 0, NO_PARENT, previous_leg, step0, 0.0, min_attached, no_repeat, np.zeros(n, np.bool_))
    return tree


def grown(tree: Tree, n_nodes: int, capacity: int) -> Tree:
    """A copy of ``tree`` with room for ``capacity`` nodes, its first ``n_nodes`` rows kept."""
    out = []
    for a in tree:
        b = np.empty((capacity,) + a.shape[1:], a.dtype)
        b[:n_nodes] = a[:n_nodes]
        out.append(b)
    return Tree(*out)


@borrowing_kernel
def init_node(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
              idx, from_node, leg, t, gain, min_attached, no_repeat, mask):
    """Fill row ``idx`` for the node reached from ``from_node`` by ``leg`` after ``t`` commands
    with reward ``gain`` (its state is in place). ``mask`` (N,) bool is scratch."""
    parent[idx] = from_node
    action[idx] = leg
    step[idx] = t
    visits[idx] = 0
    reward[idx] = gain
    value_sum[idx] = 0.0
    best_return[idx] = -np.inf
    count = domain_legal(states[idx], leg, min_attached, no_repeat, mask)
    for k in range(children.shape[1]):
        children[idx, k] = UNEXPANDED if mask[k] else ILLEGAL
    n_legal[idx] = count
    n_open[idx] = count


@njit(cache=True, inline="always")
def copy_state(dst, src):
    """``dst[:] = src`` for two state vectors, element by element (no temporary)."""
    for j in range(src.shape[0]):
        dst[j] = src[j]


@njit(cache=True, inline="always")
def q_value(visits, reward, value_sum, best_return, c, gamma, use_max):
    """Value of moving to child ``c``: its reward plus the mean (or best) return backed up from it."""
    if use_max:
        return reward[c] + gamma * best_return[c]
    return reward[c] + gamma * value_sum[c] / visits[c]


@njit(cache=True)
def reroot(parent, action, step, visits, n_legal, n_open, reward, value_sum, best_return, states, children,
           new_root, out_parent, out_action, out_step, out_visits, out_n_legal, out_n_open, out_reward,
           out_value_sum, out_best_return, out_states, out_children):
    """Copy the subtree below ``new_root`` into the ``out_*`` arrays (breadth first, new root = 0).

    Statistics are copied unchanged: ``value_sum`` is measured from each node onward, so it is
    exactly what a search rooted at ``new_root`` would have accumulated from the same simulations.
    Returns the number of nodes copied.
    """
    n = children.shape[1]
    queue = np.empty(parent.shape[0], np.int64)
    queue[0] = new_root
    head = 0
    tail = 1
    while head < tail:
        old = queue[head]
        out_action[head] = action[old]
        out_step[head] = step[old]
        out_visits[head] = visits[old]
        out_n_legal[head] = n_legal[old]
        out_n_open[head] = n_open[old]
        out_reward[head] = reward[old]
        out_value_sum[head] = value_sum[old]
        out_best_return[head] = best_return[old]
        out_states[head] = states[old]
        for k in range(n):
            c = children[old, k]
            if c >= 0:
                out_children[head, k] = tail
                out_parent[tail] = head
                queue[tail] = c
                tail += 1
            else:
                out_children[head, k] = c
        head += 1
    out_parent[0] = NO_PARENT
    return tail
