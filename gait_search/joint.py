"""Joint-command kernels for the planners: the legal command set, a uniform legal command, batched children.

A joint command is an N-bit mask (:mod:`walker.commands`: leg 1 the most significant bit, 0 the
empty command), legal by :func:`walker.physics.command_legal`. Nothing here tabulates the 2^N
commands of a large walker:

* :func:`legal_commands_into` enumerates the legal set (submasks of the legs the previous command
  leaves free, ascending), for ``N <= ENUMERATE_MAX_CIRRI`` only (at most 2^16 per state).
* :func:`random_legal_command` draws a command uniformly from the legal set for any N, exactly:
  a legal command is fixed by how many attached legs (``a``) and moving legs (``b``) it toggles
  and which; there are ``C(Na, a) C(Nm, b)`` of each kind (``Na``, ``Nm``: the attached and moving
  legs the previous command leaves free), and the rules depend on ``(a, b)`` alone (``a + b <=
  max_legs``, ``attached - a + b >= min_attached``, ``a + b >= 1`` when ``max_legs = 1``). So
  ``(a, b)`` is drawn with those weights, then a uniform a-subset and b-subset. O(N^2) per draw;
  the weights are float64, so the draw is uniform up to float rounding (relative 1e-16).
* :func:`sampled_commands_into` is the children of a state past ``ENUMERATE_MAX_CIRRI``: the empty
  command, every legal one-leg command, the *improving prefixes* (legs ranked by how much their
  one-leg command beats the empty one, added best first while the command stays legal: one child
  per prefix of two or more legs) and ``n_random`` uniform legal commands; duplicates removed.
* the legal command with the largest sum of per-leg keys is :func:`walker.command_search.best_subset`.
* :func:`score_children` steps every child of one state (``numba.prange`` over a fixed number of
  chunks, each with its own scratch state, so no child state is stored and the scores do not
  depend on the thread count) and scores it like the one-leg beam: x one step on plus the
  committed gain of the next ``horizon`` (<= ``LAG``) steps.

The search model is deterministic (``p_switch = 1``: the closed loop plans that way), so the
children are stepped with zero draws.
"""

from __future__ import annotations

from math import comb

import numpy as np
from numba import njit, prange, uint64

from walker.layout import CX
from walker.physics import (NO_LEG, command_legal, gait_state_of, n_cirri_of, popcount, step_command_inplace,
                            step_inplace)
from walker.command_search import allowed_legs, leg_mask
from gait_search.rng import next_u64, randint, uniform

ENUMERATE_MAX_CIRRI = 16  # up to here every legal command is a child (<= 2^16 per state); past it, sampled
RANDOM_CHILDREN = 256  # uniform legal commands among the sampled children of one state
SCORE_CHUNKS = 64  # children are stepped in this many chunks, one scratch state each
_KEY_LOWEST = uint64(0x7FFFFFFFFFFFFFFF)


def grid_geometry(columns: int = 7, rows: int = 9):
    """A ``columns x rows`` grid of cirri scaled to larson14's span about its centroid: the large
    layout the joint planners are checked on (7 x 9 = 63 cirri, the most a gait state holds)."""
    from walker.geometry import Geometry, default_geometry

    xy = np.array([(i, j) for j in range(rows) for i in range(columns)], float)
    xy -= xy.mean(axis=0)
    xy *= default_geometry().span / np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1)).max()
    return Geometry(tuple(f"c{i + 1}" for i in range(len(xy))), xy + default_geometry().centroid,
                    name=f"grid{len(xy)}")


def binomial_table(n: int) -> np.ndarray:
    """``C(i, j)`` as float64, (n+1, n+1): the weights of :func:`random_legal_command`."""
    return np.array([[float(comb(i, j)) for j in range(n + 1)] for i in range(n + 1)])


def max_children(n: int, n_random: int = RANDOM_CHILDREN) -> int:
    """The most children :func:`children_into` gives one state of an N-cirrus walker."""
    return 1 << n if n <= ENUMERATE_MAX_CIRRI else 1 + 2 * n + n_random


def scratch_states(size: int) -> np.ndarray:
    """The per-chunk scratch of :func:`score_children` for state vectors of ``size``."""
    return np.empty((SCORE_CHUNKS, size))


@njit(cache=True)
def legal_commands_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, out):
    """Every legal command (ascending bitmasks) into ``out`` (>= 2^N long); returns how many."""
    allowed = allowed_legs(n, previous_command, no_repeat)
    count = 0
    sub = np.int64(0)
    while True:  # the submasks of ``allowed`` in ascending order
        if command_legal(gait_state, n, sub, previous_command, min_attached, no_repeat, max_legs):
            out[count] = sub
            count += 1
        if sub == allowed:
            return count
        sub = (sub - allowed) & allowed


@njit(cache=True, inline="always")
def _sizes_legal(a, b, attached, min_attached, max_legs):
    size = a + b
    return size <= max_legs and (size >= 1 or max_legs > 1) and attached - a + b >= min_attached


@njit(cache=True)
def _random_subset(mask, n, k, rng):
    """A uniform k-subset of the set bits of ``mask`` (partial Fisher-Yates over them)."""
    bits = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        if mask & leg_mask(n, i):
            bits[m] = leg_mask(n, i)
            m += 1
    out = np.int64(0)
    for j in range(k):
        r = j + randint(rng, m - j)
        bits[j], bits[r] = bits[r], bits[j]
        out |= bits[j]
    return out


@njit(cache=True)
def _free_legs(gait_state, n, previous_command, no_repeat):
    """The attached and the moving legs a command may toggle now (bitmasks)."""
    allowed = allowed_legs(n, previous_command, no_repeat)
    return allowed & ~gait_state, allowed & gait_state


@njit(cache=True)
def legal_size_weights(gait_state, n, previous_command, min_attached, no_repeat, max_legs, binom, cum):
    """How many legal commands toggle ``a`` attached and ``b`` moving legs, cumulated over the
    pairs in (a, b) order into ``cum`` ((N+1)^2 long, pair ``a (N+1) + b``); returns the total."""
    free_attached, free_moving = _free_legs(gait_state, n, previous_command, no_repeat)
    na, nm = popcount(free_attached), popcount(free_moving)
    attached = n - popcount(gait_state)
    total = 0.0
    for a in range(n + 1):
        for b in range(n + 1):
            if a <= na and b <= nm and _sizes_legal(a, b, attached, min_attached, max_legs):
                total += binom[na, a] * binom[nm, b]
            cum[a * (n + 1) + b] = total
    return total


@njit(cache=True)
def draw_legal_command(gait_state, n, previous_command, no_repeat, cum, total, rng):
    """A uniform legal command, given :func:`legal_size_weights` ``cum`` and ``total`` (> 0)."""
    pair = min(np.searchsorted(cum, uniform(rng) * total, side="right"), cum.shape[0] - 1)
    while pair > 0 and cum[pair] == cum[pair - 1]:  # a target rounded up to the total: the last legal pair
        pair -= 1
    free_attached, free_moving = _free_legs(gait_state, n, previous_command, no_repeat)
    a, b = pair // (n + 1), pair % (n + 1)
    return _random_subset(free_attached, n, a, rng) | _random_subset(free_moving, n, b, rng)


@njit(cache=True)
def random_legal_command(gait_state, n, previous_command, min_attached, no_repeat, max_legs, binom, rng):
    """A command drawn uniformly from the legal set (module docstring); -1 when none is legal."""
    cum = np.empty((n + 1) * (n + 1))
    total = legal_size_weights(gait_state, n, previous_command, min_attached, no_repeat, max_legs, binom, cum)
    if total == 0.0:
        return np.int64(-1)
    return draw_legal_command(gait_state, n, previous_command, no_repeat, cum, total, rng)


@njit(cache=True, parallel=True)
def score_children(parent, commands, count, prm, horizon, scratch, scores):
    """``scores[j]``: x after ``commands[j]`` from ``parent`` plus the gain of ``horizon`` more steps."""
    chunks = scratch.shape[0]
    zeros = np.zeros(n_cirri_of(parent.shape[0]))  # the search model: every toggle succeeds
    per = (count + chunks - 1) // chunks
    for c in prange(chunks):
        s = scratch[c]
        for j in range(c * per, min(count, (c + 1) * per)):
            s[:] = parent
            step_command_inplace(s, commands[j], zeros, prm)
            x = s[CX]
            gain = 0.0
            for _ in range(horizon):
                gain += step_inplace(s, NO_LEG, 0.0, prm)
            scores[j] = x + gain


@njit(cache=True)
def sampled_commands_into(s, gait_state, previous_command, min_attached, no_repeat, max_legs, n_random, binom,
                          rng, prm, horizon, scratch, out, scores):
    """The sampled children of state ``s`` (module docstring) into ``out``; returns how many."""
    n = n_cirri_of(s.shape[0])
    out[0] = 0  # the empty command (legal: sampling is for max_legs > 1 only)
    count = 1
    for i in range(n):
        if command_legal(gait_state, n, leg_mask(n, i), previous_command, min_attached, no_repeat, max_legs):
            out[count] = leg_mask(n, i)
            count += 1
    score_children(s, out, count, prm, horizon, scratch, scores)
    singles = count
    gains = scores[1:singles] - scores[0]
    command = np.int64(0)
    for r in np.argsort(-gains, kind="mergesort"):
        if gains[r] <= 0.0:
            break
        wider = command | out[1 + r]
        if command_legal(gait_state, n, wider, previous_command, min_attached, no_repeat, max_legs):
            command = wider
            if popcount(command) >= 2:
                out[count] = command
                count += 1
    cum = np.empty((n + 1) * (n + 1))
    total = legal_size_weights(gait_state, n, previous_command, min_attached, no_repeat, max_legs, binom, cum)
    for _ in range(n_random):
        out[count] = draw_legal_command(gait_state, n, previous_command, no_repeat, cum, total, rng)
        count += 1
    unique = np.unique(out[:count])
    out[:unique.shape[0]] = unique
    return unique.shape[0]


@njit(cache=True)
def tie_key(seed_word, t, parent, command, random_ties):
    """The rank among equal scores (smaller first): a hash of (seed, step, parent, command), or with
    ``random_ties=False`` the largest bitmask first (the lowest legs, as one-leg ``lowest`` ties)."""
    if not random_ties:
        return _KEY_LOWEST - uint64(command)
    word = np.empty(1, np.uint64)
    word[0] = seed_word ^ (uint64(t) << uint64(40)) ^ uint64(parent)
    word[0] = next_u64(word) ^ uint64(command)
    return next_u64(word)


@njit(cache=True)
def _keep_best(score, key, parent, command, m, width):
    """Sort the first ``m`` pool entries by (score descending, key) and keep ``width``; returns the count."""
    order = np.argsort(key[:m], kind="mergesort")
    order = order[np.argsort(-score[order], kind="mergesort")]
    kept = min(m, width)
    sel = order[:kept]
    score[:kept], key[:kept] = score[sel].copy(), key[sel].copy()
    parent[:kept], command[:kept] = parent[sel].copy(), command[sel].copy()
    return kept


@njit(cache=True)
def joint_beam_step(states, prev, n_beams, t, horizon, prm, min_attached, no_repeat, max_legs, n_random, binom,
                    rng, seed_word, random_ties, scratch, child_cmd, child_score, pool_score, pool_key, pool_parent,
                    pool_cmd, next_states, parent_out, command_out):
    """Extend the ``n_beams`` rows of ``states`` (prev: their last commands) by every child; keep the
    ``width`` best (``width`` = rows of ``states``), best first. Children are scored and dropped at
    once: only the pool of the best (2 width + one state's children) is kept. Returns the count."""
    width, n = states.shape[0], n_cirri_of(states.shape[1])
    m, threshold = 0, -np.inf
    for b in range(n_beams):
        g = gait_state_of(states[b])
        if n <= ENUMERATE_MAX_CIRRI:
            count = legal_commands_into(g, n, prev[b], min_attached, no_repeat, max_legs, child_cmd)
        else:
            count = sampled_commands_into(states[b], g, prev[b], min_attached, no_repeat, max_legs, n_random, binom,
                                          rng, prm, horizon, scratch, child_cmd, child_score)
        score_children(states[b], child_cmd, count, prm, horizon, scratch, child_score)
        for j in range(count):
            if child_score[j] >= threshold:
                pool_score[m], pool_parent[m], pool_cmd[m] = child_score[j], b, child_cmd[j]
                pool_key[m] = tie_key(seed_word, t, b, child_cmd[j], random_ties)
                m += 1
        if m > 2 * width:
            m = _keep_best(pool_score, pool_key, pool_parent, pool_cmd, m, width)
            threshold = pool_score[m - 1]
    m = _keep_best(pool_score, pool_key, pool_parent, pool_cmd, m, width)
    zeros = np.zeros(n)
    for j in range(m):
        next_states[j] = states[pool_parent[j]]
        step_command_inplace(next_states[j], pool_cmd[j], zeros, prm)
        parent_out[j], command_out[j] = pool_parent[j], pool_cmd[j]
    states[:m] = next_states[:m]
    prev[:m] = command_out[:m]
    return m
