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
* :func:`best_subset` is the legal command with the largest sum of per-leg keys, exactly, for any
  N (the joint MCTS proposal's mode and projection, and CMA-ES's decoding of a preference row).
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
from gait_search.rng import next_u64, randint, uniform

ENUMERATE_MAX_CIRRI = 16  # up to here every legal command is a child (<= 2^16 per state); past it, sampled
RANDOM_CHILDREN = 256  # uniform legal commands among the sampled children of one state
SCORE_CHUNKS = 64  # children are stepped in this many chunks, one scratch state each
_KEY_LOWEST = uint64(0x7FFFFFFFFFFFFFFF)
NO_LEGAL_COMMAND = -1  # what a search for a legal command returns when none is legal (0: the empty command)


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


@njit(cache=True, inline="always")
def leg_mask(n, i):
    """The bit of 0-based leg ``i`` (leg 1 is the most significant of the N bits)."""
    return np.int64(1) << (n - 1 - i)


@njit(cache=True, inline="always")
def allowed_legs(n, previous_command, no_repeat):
    """The legs a command may use: all N, less the previous command's under ``no_repeat``."""
    full = ((np.int64(1) << (n - 1)) - 1) * 2 + 1  # 2^N - 1 without overflowing at N = 63
    return full & ~previous_command if no_repeat else full


@njit(cache=True)
def best_subset(gait, keys, previous_command, min_attached, no_repeat, max_legs):
    """The legal command with the largest sum of its legs' ``keys`` (``-inf``: a leg it may not
    use), or ``NO_LEGAL_COMMAND``: exact for an additive score, in O(N log N) for any N.

    The rules depend only on how many attached legs ``r`` it releases and moving legs ``a`` it
    attaches (``r + a <= max_legs``, ``attached - r + a >= min_attached``, ``r + a >= 1`` when
    ``max_legs = 1``), and for given ``(r, a)`` the best command takes the ``r`` best releases and
    the ``a`` best attaches. So each ``r`` is tried with the best feasible ``a`` (the count of
    positive attach keys, clipped to the feasible range: the prefix sums are concave).
    """
    n = keys.shape[0]
    allowed = allowed_legs(n, previous_command, no_repeat)
    release_key, attach_key = np.empty(n), np.empty(n)
    release_bit, attach_bit = np.empty(n, np.int64), np.empty(n, np.int64)
    n_release, n_attach = 0, 0
    for i in range(n):
        b = leg_mask(n, i)
        if not allowed & b or keys[i] == -np.inf:
            continue
        if gait & b:  # a moving leg: the command attaches it
            attach_key[n_attach], attach_bit[n_attach] = keys[i], b
            n_attach += 1
        else:
            release_key[n_release], release_bit[n_release] = keys[i], b
            n_release += 1
    by_release = np.argsort(-release_key[:n_release], kind="mergesort")
    by_attach = np.argsort(-attach_key[:n_attach], kind="mergesort")
    attach_sum = np.zeros(n_attach + 1)
    positive_attaches = 0
    for j in range(n_attach):
        attach_sum[j + 1] = attach_sum[j] + attach_key[by_attach[j]]
        positive_attaches += attach_key[by_attach[j]] > 0
    slack = n - popcount(gait) - min_attached  # releases the attached count can spare
    need = 1 if max_legs <= 1 else 0  # the empty command is legal only with max_legs > 1
    best, best_r, best_a = -np.inf, -1, -1
    release_sum = 0.0
    for r in range(min(n_release, max_legs) + 1):
        if r > 0:
            release_sum += release_key[by_release[r - 1]]
        lo, hi = max(0, r - slack, need - r), min(n_attach, max_legs - r)
        if lo > hi:
            continue
        a = min(max(positive_attaches, lo), hi)
        if release_sum + attach_sum[a] > best:
            best, best_r, best_a = release_sum + attach_sum[a], r, a
    if best_r < 0:
        return NO_LEGAL_COMMAND
    command = np.int64(0)
    for j in range(best_r):
        command |= release_bit[by_release[j]]
    for j in range(best_a):
        command |= attach_bit[by_attach[j]]
    return command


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
