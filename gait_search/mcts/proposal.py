"""The lag-aware greedy command, and the per-leg proposal a node samples its children from when it cannot list them.

The greedy command at a state after ``t`` commands is the legal command that moves the cell
farthest ``LAG`` steps ahead (clipped to the horizon): its step's gain plus the committed gain
after it. While the legal set is listed (:data:`.tree.ENUMERATE_MAX_CHILDREN`) it is the exact
argmax over the list, ties broken at random (with one leg per step: over the legal legs in leg
order). Past that it is the best legal command by the summed per-leg *marginals*
(:func:`marginals_into`: ``delta_i`` = the lagged score of toggling leg i alone minus that of the
empty command), found exactly by :func:`gait_search.domain.domain_best_command`.

A node that samples (progressive widening) draws its children from a factorised per-leg proposal,
as in Sampled MuZero (Hubert et al. 2021): leg i gets the logit ``z_i = delta_i / tau`` (clipped
so that its probability stays in ``[P_FLOOR, 1 - P_FLOOR]``). Its first child is the proposal's
mode (the greedy command by marginals), later ones :func:`sample_command`: the best legal command
of the logits plus logistic noise. Uncapped (and with the attachment minimum not binding) that is
exactly the independent Bernoulli(sigmoid(z_i)) draw; under a cap, the K legs with the largest
noisy keys, so small sets are sampled as well as large ones. The rules are met by construction.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from walker.rules import leg_bit
from gait_search.domain import LAG, NO_COMMAND, domain_best_command, domain_committed_advance, domain_step
from gait_search.mcts.tree import ENUMERATE_MAX_CHILDREN, copy_state
from gait_search.rng import offer_max, uniform

# progressive widening (seed 001): a sampling node may hold ceil(PW_K * max(visits, 1)^PW_ALPHA) children
PW_K, PW_ALPHA = 1.0, 0.5
P_FLOOR = 0.04  # every allowed leg keeps this much probability: the marginal misjudges attaching
Z_MAX = math.log((1.0 - P_FLOOR) / P_FLOOR)  # the logit bound that keeps P_FLOOR
TEMPERATURE = 0.5  # tau, in units of the mean |marginal| at the node
DUPLICATE_LIMIT = 16  # samples that repeat a child before a node stops widening


@njit(cache=True, inline="always")
def lagged_score(s, command, prm, t, horizon, rng, trial, draws):
    """The step's gain with ``command`` plus the committed gain up to ``LAG`` steps ahead (clipped
    to the horizon): what the command is worth to the lag-aware greedy."""
    copy_state(trial, s)
    return domain_step(trial, command, prm, rng, draws) + domain_committed_advance(trial, prm,
                                                                                  min(LAG, horizon - t - 1))


@njit(cache=True)
def marginals_into(s, prm, t, horizon, previous_command, no_repeat, out, rng, trial, draws):
    """``out[i]``: the lagged score of toggling leg i alone minus that of the empty command
    (``-inf`` for a leg the no-repeat rule forbids)."""
    n = out.shape[0]
    # (np.int64: a literal 0 would give lagged_score's callees a second, literal compile)
    base = lagged_score(s, np.int64(NO_COMMAND), prm, t, horizon, rng, trial, draws)
    for i in range(n):
        if no_repeat and previous_command & leg_bit(n, i):
            out[i] = -np.inf
        else:
            out[i] = lagged_score(s, leg_bit(n, i), prm, t, horizon, rng, trial, draws) - base


@njit(cache=True)
def greedy_command(s, prm, t, horizon, previous_command, min_attached, no_repeat, max_legs, allow_empty, count,
                   listed, rng, trial, draws, keys):
    """The lag-aware greedy command at ``s`` (module docstring) among its ``count`` (> 0) legal
    commands, listed in ``listed`` when ``count <= ENUMERATE_MAX_CHILDREN``; ``keys`` (N,) scratch."""
    if count <= ENUMERATE_MAX_CHILDREN:
        best = -np.inf
        chosen = NO_COMMAND
        ties = 0
        for j in range(count):
            score = lagged_score(s, listed[j], prm, t, horizon, rng, trial, draws)
            best, chosen, ties = offer_max(score, listed[j], best, chosen, ties, rng)
        return chosen
    marginals_into(s, prm, t, horizon, previous_command, no_repeat, keys, rng, trial, draws)
    return domain_best_command(s, keys, previous_command, min_attached, no_repeat, max_legs, allow_empty)


@njit(cache=True)
def sample_command(s, previous_command, deltas, min_attached, no_repeat, max_legs, allow_empty, rng, keys):
    """A command drawn from the per-leg proposal of marginals ``deltas``, legal by construction
    (``NO_LEGAL_COMMAND`` if none is legal); ``keys`` (N,) scratch.

    Leg i gets the key ``z_i + L_i``, ``z_i = delta_i / tau`` clipped to ``+-Z_MAX`` and ``L_i``
    standard logistic noise; the sample is the best legal command of the keys.
    """
    n = deltas.shape[0]
    scale = 0.0
    finite = 0
    for i in range(n):
        if deltas[i] > -np.inf:
            scale += abs(deltas[i])
            finite += 1
    tau = TEMPERATURE * max(scale / max(finite, 1), 1e-300)
    for i in range(n):
        if deltas[i] == -np.inf:
            keys[i] = -np.inf
            continue
        u = min(max(uniform(rng), 1e-300), 1.0 - 1e-16)
        keys[i] = max(-Z_MAX, min(Z_MAX, deltas[i] / tau)) + math.log(u / (1.0 - u))
    return domain_best_command(s, keys, previous_command, min_attached, no_repeat, max_legs, allow_empty)


@njit(cache=True, inline="always")
def widening_allows(visits, n_children, width):
    """Progressive widening: room for another child at a sampling node's visit count (``width`` slots)."""
    return n_children < min(width, math.ceil(PW_K * max(visits, 1) ** PW_ALPHA))
