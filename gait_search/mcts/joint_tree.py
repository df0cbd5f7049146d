"""Joint-command MCTS, part 1: the growable tree, the per-leg proposal and the legality projection.

A joint command is an N-bit mask (:mod:`walker.commands`, leg 1 the most significant bit), so a
node has up to 2^N children: far too many to tabulate. The tree therefore stores children as a
growable list per node (``first_child`` / ``next_sibling`` arrays): a node holds only the children
progressive widening has let it sample, about ``PW_K * visits^PW_ALPHA`` of them.

Children are sampled from a *proposal*, a factorised per-leg distribution as in Sampled MuZero
(Hubert et al. 2021): leg i gets the logit ``z_i = delta_i / tau`` (clipped so that its
probability stays in ``[P_FLOOR, 1 - P_FLOOR]``), where ``delta_i`` is the lag-aware marginal gain
of toggling leg i alone (its step plus the ``LAG`` committed steps, against the empty command). The
marginals are computed once per node (N + 1 short evaluations) and cached in ``deltas``.

The rules are met by construction, not by repairing a sample: :func:`walker.command_search.best_subset`
finds the legal command with the largest summed per-leg key exactly (the rules depend only on how
many legs are released and attached), in O(N log N). The proposal's mode (:func:`greedy_command`, every node's
first child) is the best subset of the marginals: under a cap ``max_legs`` the K best legs by gain,
the lag-aware joint greedy command. A sample (:func:`sample_command`) is the best subset of the
logits plus logistic noise: uncapped (and with the attachment minimum not binding), exactly the
independent Bernoulli(sigmoid(z_i)) draw; under a cap, the K legs with the largest noisy keys, so
small sets are sampled as well as large ones.
:func:`project` maps any command to the nearest legal one (itself when legal).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from walker.layout import LAG
from walker.params import PRM_P_SWITCH
from walker.physics import command_legal, committed_gain, n_cirri_of, popcount, step_command_inplace
from walker.command_search import NO_LEGAL_COMMAND, best_subset, leg_mask
from gait_search.rng import uniform

NO_NODE = -1  # an empty link (no parent, child or sibling)
NO_COMMAND = NO_LEGAL_COMMAND  # "no command chosen": 0 is a command (the empty one)
# progressive widening (seed 001): a node may hold ceil(PW_K * max(visits, 1)^PW_ALPHA) children
PW_K, PW_ALPHA = 1.0, 0.5
P_FLOOR = 0.04  # every allowed leg keeps this much probability: the marginal misjudges attaching
Z_MAX = math.log((1.0 - P_FLOOR) / P_FLOOR)  # the logit bound that keeps P_FLOOR
TEMPERATURE = 0.5  # tau, in units of the mean |marginal| at the node
DUPLICATE_LIMIT = 16  # samples that repeat a child before a node stops widening
# a node's widening state
OPEN, SATURATED, DEAD = 0, 1, 2

# the arrays of a joint tree, by name and dtype, in argument order (see :class:`JointTree`)
JOINT_FIELDS = {"parent": np.int64, "first_child": np.int64, "next_sibling": np.int64, "action": np.int64,
                "step": np.int64, "visits": np.int64, "n_children": np.int64, "duplicates": np.int64,
                "widening": np.int64, "has_deltas": np.int64, "reward": np.float64, "value_sum": np.float64,
                "best_return": np.float64, "states": np.float64, "deltas": np.float64}
PER_STATE, PER_LEG = ("states",), ("deltas",)  # (M, S) and (M, N) arrays; the others are (M,)


class JointTree(NamedTuple("JointTreeFields", [(name, np.ndarray) for name in JOINT_FIELDS])):
    """The arrays of a joint-command search tree (M nodes; row i describes node i).

    Attributes:
        parent, first_child, next_sibling: (M,) int64 links (``NO_NODE``: none).
        action: (M,) int64 command (bitmask) into the node (the root: the previous command).
        step: (M,) int64 commands executed since the episode start.
        visits, n_children, duplicates, widening: (M,) int64 simulations through it, children
            held, samples that repeated a child, ``OPEN`` / ``SATURATED`` / ``DEAD``.
        reward, value_sum, best_return: (M,) float64 as in :class:`gait_search.mcts.tree.Tree`.
        has_deltas: (M,) int64 whether ``deltas`` of the node are computed.
        states: (M, S) float64 snapshots; deltas: (M, N) float64 per-leg marginal gains.
    """

    __slots__ = ()


def empty_joint_tree(capacity: int, state_size: int, n: int) -> JointTree:
    def shape(name):
        return (capacity, state_size) if name in PER_STATE else (capacity, n) if name in PER_LEG else (capacity,)

    return JointTree(*(np.zeros(shape(name), dtype) for name, dtype in JOINT_FIELDS.items()))


def new_joint_tree(s0: np.ndarray, step0: int, capacity: int, previous_command: int) -> JointTree:
    tree = empty_joint_tree(capacity, s0.shape[0], n_cirri_of(s0.shape[0]))
    tree.states[0] = s0
    init_joint_node(*tree, 0, NO_NODE, previous_command, step0, 0.0)
    return tree


def grown_joint(tree: JointTree, n_nodes: int, capacity: int) -> JointTree:
    """A copy with room for ``capacity`` nodes, the first ``n_nodes`` rows kept (the rest unset)."""
    return JointTree(*(np.concatenate((a[:n_nodes], np.empty((capacity - n_nodes,) + a.shape[1:], a.dtype)))
                       for a in tree))


@njit(cache=True)
def init_joint_node(parent, first_child, next_sibling, action, step, visits, n_children, duplicates, widening,
                    has_deltas, reward, value_sum, best_return, states, deltas, idx, from_node, command, t, gain):
    """Fill row ``idx`` (its state already in place), reached from ``from_node`` by ``command``."""
    parent[idx] = from_node
    first_child[idx] = NO_NODE
    next_sibling[idx] = NO_NODE
    action[idx] = command
    step[idx] = t
    visits[idx] = 0
    n_children[idx] = 0
    duplicates[idx] = 0
    widening[idx] = OPEN
    has_deltas[idx] = 0
    reward[idx] = gain
    value_sum[idx] = 0.0
    best_return[idx] = -np.inf


@njit(cache=True)
def joint_step(s, command, prm, rng, us):
    """One search step with ``command``: failed toggles drawn from the planner's ``rng`` (one uniform
    per commanded leg, in leg order, as the world draws them); ``us`` is (N,) scratch."""
    k = popcount(command)
    for j in range(max(k, 1)):
        us[j] = 0.0 if prm[PRM_P_SWITCH] >= 1.0 else uniform(rng)
    return step_command_inplace(s, command, us, prm)


@njit(cache=True)
def lagged_score(s, command, prm, t, horizon, trial, zeros):
    """The step's gain with ``command`` (toggles succeeding) plus the committed gain up to ``LAG``
    steps ahead (clipped to the horizon): what the command is worth to a lag-aware greedy."""
    trial[:] = s
    return step_command_inplace(trial, command, zeros, prm) + committed_gain(trial, prm, min(LAG, horizon - t - 1))


@njit(cache=True)
def marginals_into(s, prm, t, horizon, previous_command, no_repeat, out, trial, zeros):
    """``out[i]``: the lagged score of toggling leg i alone minus that of the empty command
    (``-inf`` for a leg the no-repeat rule forbids)."""
    n = out.shape[0]
    base = lagged_score(s, np.int64(0), prm, t, horizon, trial, zeros)
    for i in range(n):
        if no_repeat and previous_command & leg_mask(n, i):
            out[i] = -np.inf
        else:
            out[i] = lagged_score(s, leg_mask(n, i), prm, t, horizon, trial, zeros) - base


@njit(cache=True)
def project(gait, command, previous_command, deltas, min_attached, no_repeat, max_legs):
    """The legal command nearest ``command`` (itself if legal), or ``NO_COMMAND``: the
    :func:`best_subset` that keeps the most of its legs, then adds the fewest others (the
    attaches the attachment minimum forces), ties broken by the marginals ``deltas``."""
    n = deltas.shape[0]
    if command_legal(gait, n, command, previous_command, min_attached, no_repeat, max_legs):
        return command
    big = 1.0
    for i in range(n):
        if deltas[i] > -np.inf:
            big += 2.0 * abs(deltas[i])
    keys = np.empty(n)
    for i in range(n):
        keys[i] = deltas[i] + (big if command & leg_mask(n, i) else -big)
    return best_subset(gait, keys, previous_command, min_attached, no_repeat, max_legs)


@njit(cache=True)
def greedy_command(gait, previous_command, deltas, min_attached, no_repeat, max_legs):
    """The proposal's mode: the legal command with the largest summed marginal (every leg with a
    positive marginal when the rules allow; under a cap the ``max_legs`` best), or ``NO_COMMAND``."""
    return best_subset(gait, deltas, previous_command, min_attached, no_repeat, max_legs)


@njit(cache=True)
def sample_command(gait, previous_command, deltas, min_attached, no_repeat, max_legs, rng):
    """A command drawn from the per-leg proposal, legal by construction (``NO_COMMAND`` if none).

    Leg i gets the key ``z_i + L_i``, ``z_i = delta_i / tau`` clipped to ``+-Z_MAX`` and ``L_i``
    standard logistic noise; the sample is the :func:`best_subset` of the keys. Uncapped and
    unconstrained that is every leg with a positive key, i.e. leg i with probability
    ``sigmoid(z_i)`` (in ``[P_FLOOR, 1 - P_FLOOR]``), independently: the factorised Bernoulli.
    Under a cap it keeps the ``max_legs`` largest *noisy* keys, so small sets are sampled as
    readily as large ones (projecting a Bernoulli sample to the best ``max_legs`` would
    almost always give the mode again).
    """
    n = deltas.shape[0]
    scale = 0.0
    finite = 0
    for i in range(n):
        if deltas[i] > -np.inf:
            scale += abs(deltas[i])
            finite += 1
    tau = TEMPERATURE * max(scale / max(finite, 1), 1e-300)
    keys = np.empty(n)
    for i in range(n):
        if deltas[i] == -np.inf:
            keys[i] = -np.inf
            continue
        u = min(max(uniform(rng), 1e-300), 1.0 - 1e-16)
        keys[i] = max(-Z_MAX, min(Z_MAX, deltas[i] / tau)) + math.log(u / (1.0 - u))
    return best_subset(gait, keys, previous_command, min_attached, no_repeat, max_legs)


@njit(cache=True)
def ensure_deltas(has_deltas, step, action, states, deltas, node, prm, horizon, no_repeat, trial, zeros):
    if not has_deltas[node]:
        marginals_into(states[node], prm, step[node], horizon, action[node], no_repeat, deltas[node], trial, zeros)
        has_deltas[node] = 1


@njit(cache=True)
def child_with(first_child, next_sibling, action, node, command):
    """The child of ``node`` reached by ``command``, or ``NO_NODE``."""
    c = first_child[node]
    while c != NO_NODE:
        if action[c] == command:
            return c
        c = next_sibling[c]
    return NO_NODE


@njit(cache=True)
def widening_allows(visits, n_children, node):
    """Progressive widening: room for another child at ``node``'s visit count."""
    return n_children[node] < math.ceil(PW_K * max(visits[node], 1) ** PW_ALPHA)


@njit(cache=True)
def subtree_order(first_child, next_sibling, root):
    """The nodes of the subtree below ``root``, breadth first (siblings in list order)."""
    order = np.empty(first_child.shape[0], np.int64)
    order[0] = root
    head, tail = 0, 1
    while head < tail:
        c = first_child[order[head]]
        while c != NO_NODE:
            order[tail] = c
            tail += 1
            c = next_sibling[c]
        head += 1
    return order[:tail]


LINKS = ("parent", "first_child", "next_sibling")  # the fields that hold node numbers


def rerooted(tree: JointTree, new_root: int) -> tuple[JointTree, int]:
    """The subtree below ``new_root`` as a tree of the same capacity (breadth first, new root 0),
    statistics unchanged (they are measured from each node onward), and its node count."""
    order = subtree_order(tree.first_child, tree.next_sibling, new_root)
    renumber = np.full(len(tree.parent) + 1, NO_NODE, np.int64)  # index -1 (NO_NODE) stays NO_NODE
    renumber[order] = np.arange(len(order))
    out = []
    for name, a in zip(JOINT_FIELDS, tree):
        b = np.empty_like(a)
        b[:len(order)] = renumber[a[order]] if name in LINKS else a[order]
        out.append(b)
    out[0][0] = NO_NODE  # the new root has no parent and no siblings
    out[2][0] = NO_NODE
    return JointTree(*out), len(order)

