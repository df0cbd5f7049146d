"""The gait rules as numba kernels: the one implementation of which commands are legal.

A command is an N-bit mask over the legs (leg 1 the most significant bit, as in the gait state;
:mod:`walker.commands`), so a successful command takes gait state ``g`` to ``g ^ command``. A
command *releases* the attached legs it names and *attaches* the moving ones. The rules
(:class:`walker.gait.GaitRules`) depend only on how many of each it toggles, which is why they
are one predicate, :func:`sizes_legal`, on those two counts:

* at most ``max_legs`` legs;
* the empty command only when ``allow_empty``;
* at least ``min_attached`` cirri attached after a successful command;

plus, under ``no_repeat``, no leg of the previous command (:func:`allowed_legs`). Everything else
here is derived from those two functions: :func:`command_legal` for one command, the one-leg
view :func:`one_leg_mask_into` (the action mask of ``max_legs = 1``), the size-bounded
enumeration :func:`legal_commands_into`, the count of legal commands by size
(:func:`legal_count`), and the best legal command for additive per-leg scores
(:func:`best_subset`). Nothing tabulates the 2^N commands.

The one draw rule is here too: a step consumes :func:`toggle_draw_count` uniforms, one per
commanded leg in leg order and at least one (so a one-leg gait draws one per step).
"""

from __future__ import annotations

import functools
from math import comb

import numpy as np
from numba import njit

from walker import kernel_cache

kernel_cache.watch_numba()  # this module defines kernels: numba's compiles are watched (the cache lock)

NO_LEGAL_COMMAND = -1  # what a search for a legal command returns when none is legal (0 is the empty command)
ENUMERATE_MAX_COMMANDS = 1 << 16  # the most legal commands a planner enumerates; past it, it samples


@njit(cache=True, inline="always")
def popcount(bits):
    """Number of set bits of a non-negative int64 (clear the lowest set bit until none is left)."""
    count = 0
    while bits != 0:
        bits &= bits - 1
        count += 1
    return count


@njit(cache=True, inline="always")
def leg_bit(n, i):
    """The command bit of 0-based leg ``i`` of an N-cirrus walker (leg 1 is the most significant)."""
    return np.int64(1) << (n - 1 - i)


@njit(cache=True, inline="always")
def all_legs(n):
    """The command of all N legs, ``2^N - 1``, without overflowing int64 at N = 63."""
    return ((np.int64(1) << (n - 1)) - 1) * 2 + 1


@njit(cache=True, inline="always")
def allowed_legs(n, previous_command, no_repeat):
    """The legs a command may use: all N, less the previous command's under ``no_repeat``."""
    return all_legs(n) & ~previous_command if no_repeat else all_legs(n)


@njit(cache=True, inline="always")
def sizes_legal(releases, attaches, attached, min_attached, max_legs, allow_empty):
    """The gait rules on a command that releases ``releases`` of the ``attached`` cirri and attaches
    ``attaches`` moving ones: the one statement of the size and attachment rules."""
    size = releases + attaches
    if size > max_legs or (size == 0 and not allow_empty):
        return False
    return attached - releases + attaches >= min_attached


@njit(cache=True, inline="always")
def command_legal(gait_state, n, command, previous_command, min_attached, no_repeat, max_legs, allow_empty):
    """Whether ``command`` may be given in ``gait_state`` after ``previous_command`` (0: none)."""
    if command & ~allowed_legs(n, previous_command, no_repeat):
        return False
    attaches = popcount(command & gait_state)
    return sizes_legal(popcount(command) - attaches, attaches, n - popcount(gait_state), min_attached, max_legs,
                       allow_empty)


@njit(cache=True)
def one_leg_mask_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, out):
    """``out[i]`` (N,) bool: whether the one-leg command of 0-based leg ``i`` is legal; returns how
    many are. With ``max_legs = 1`` this is the whole action mask (plus the empty command when
    ``allow_empty``)."""
    count = 0
    for i in range(n):
        ok = command_legal(gait_state, n, leg_bit(n, i), previous_command, min_attached, no_repeat, max_legs,
                           allow_empty)
        out[i] = ok
        count += ok
    return count


@njit(cache=True, inline="always")
def legal_commands_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, out):
    """Every legal command into ``out``, by size and, within a size, in leg order (leg 1 first;
    the empty command first when legal); returns how many. Only combinations of at most
    ``max_legs`` of the allowed legs are walked, so ``max_legs = 1`` costs N tests, not 2^N.
    ``out`` must hold them all: size it by :func:`legal_count` (at most
    ``ENUMERATE_MAX_COMMANDS`` when a planner enumerates).

    Inlined, with the sets of one leg or none listed here and larger sets by
    :func:`_combinations_into`: planners list a node's commands in their innermost loops, and one
    leg per step must cost what the plain mask cost."""
    allowed = allowed_legs(n, previous_command, no_repeat)
    attached = n - popcount(gait_state)
    count = 0
    if sizes_legal(0, 0, attached, min_attached, max_legs, allow_empty):
        out[count] = 0
        count += 1
    release_ok = sizes_legal(1, 0, attached, min_attached, max_legs, allow_empty)
    attach_ok = sizes_legal(0, 1, attached, min_attached, max_legs, allow_empty)
    for i in range(n):  # one leg: the allowed legs in leg order
        b = leg_bit(n, i)
        if allowed & b and (attach_ok if gait_state & b else release_ok):
            out[count] = b
            count += 1
    return _combinations_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, allowed,
                              out, count)


@njit(cache=True)
def _combinations_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, allowed, out,
                       count):
    """The legal commands of 2 to ``max_legs`` legs, appended to ``out[count:]``; returns the new count."""
    m = popcount(allowed)
    if min(max_legs, m) < 2:
        return count
    legs = np.empty(n, np.int64)  # the allowed legs, 0-based, in leg order
    m = 0
    for i in range(n):
        if allowed & leg_bit(n, i):
            legs[m] = i
            m += 1
    pick = np.empty(min(max_legs, m), np.int64)  # indices into legs: one combination
    for k in range(2, min(max_legs, m) + 1):
        for j in range(k):
            pick[j] = j
        while True:
            command = np.int64(0)
            for j in range(k):
                command |= leg_bit(n, legs[pick[j]])
            if command_legal(gait_state, n, command, previous_command, min_attached, no_repeat, max_legs,
                             allow_empty):
                out[count] = command
                count += 1
            j = k - 1  # next combination in lexicographic order
            while j >= 0 and pick[j] == m - k + j:
                j -= 1
            if j < 0:
                break
            pick[j] += 1
            for r in range(j + 1, k):
                pick[r] = pick[r - 1] + 1
    return count


@njit(cache=True)
def legal_count(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom):
    """The size of the legal set, counted without listing it: the commands that release ``r`` and
    attach ``a`` of the allowed legs number ``C(releasable, r) C(attachable, a)``, summed over the
    pairs :func:`sizes_legal` accepts (``r + a <= max_legs``: O(K^2) pairs). ``binom`` is
    :func:`binomial_table` of N; float64, so past 2^53 commands the count is rounded."""
    allowed = allowed_legs(n, previous_command, no_repeat)
    n_release, n_attach = popcount(allowed & ~gait_state), popcount(allowed & gait_state)
    attached = n - popcount(gait_state)
    total = 0.0
    for r in range(min(n_release, max_legs) + 1):
        for a in range(min(n_attach, max_legs - r) + 1):
            if sizes_legal(r, a, attached, min_attached, max_legs, allow_empty):
                total += binom[n_release, r] * binom[n_attach, a]
    return total


@functools.lru_cache(maxsize=None)
def binomial_table(n: int) -> np.ndarray:
    """``C(i, j)`` as float64, (n+1, n+1): the weights of :func:`legal_count`. Built once per
    N and shared (never written: not flagged read-only, which numba would compile as another type),
    since every planning call of every planner asks for it."""
    return np.array([[float(comb(i, j)) for j in range(n + 1)] for i in range(n + 1)])


def command_count(n: int, max_legs: int, allow_empty: bool = True) -> int:
    """How many commands of at most ``max_legs`` of N legs there are (the empty one only when
    ``allow_empty``): a bound on every legal set."""
    return sum(comb(n, k) for k in range(0 if allow_empty else 1, min(n, max_legs) + 1))


@njit(cache=True)
def best_subset(gait_state, keys, previous_command, min_attached, no_repeat, max_legs, allow_empty, ranked=None):
    """The legal command with the largest sum of its legs' ``keys`` (``-inf``: a leg it may not
    use), or ``NO_LEGAL_COMMAND``: exact for an additive score, in O(N K) for any N and cap K.

    For a given count of releases ``r`` and attaches ``a`` the best command takes the ``r`` best
    releases and the ``a`` best attaches; :func:`sizes_legal` admits an interval of ``a`` for each
    ``r`` (its conditions are linear in ``a``), and the prefix sums of the ranked attach keys are
    concave, so each ``r`` is tried with the count of positive attach keys clipped to that interval.
    Only the K best of each kind are ever used, so only they are ranked (:func:`_rank_into`: in
    the order of a stable sort by descending key, NaN last); at one leg per step that is one pass
    over the legs. ``ranked``: (5, N + 1) float64 scratch (allocated when not given), for callers
    in inner loops.
    """
    n = keys.shape[0]
    if ranked is None:
        ranked = np.empty((5, n + 1))
    limit = min(max_legs, n)
    allowed = allowed_legs(n, previous_command, no_repeat)
    n_release, n_attach, kept_release, kept_attach, positive_attaches = 0, 0, 0, 0, 0
    for i in range(n):
        b = leg_bit(n, i)
        if not allowed & b or keys[i] == -np.inf:
            continue
        if gait_state & b:  # a moving leg: the command attaches it
            kept_attach = _rank_into(ranked, _ATTACHES, kept_attach, limit, keys[i], i)
            positive_attaches += keys[i] > 0
            n_attach += 1
        else:
            kept_release = _rank_into(ranked, _RELEASES, kept_release, limit, keys[i], i)
            n_release += 1
    ranked[_ATTACH_SUM, 0] = 0.0  # prefix sums of the ranked attach keys
    for j in range(kept_attach):
        ranked[_ATTACH_SUM, j + 1] = ranked[_ATTACH_SUM, j] + ranked[_ATTACHES, j]
    attached = n - popcount(gait_state)
    best, best_r, best_a = -np.inf, -1, -1
    release_sum = 0.0
    for r in range(min(n_release, max_legs) + 1):
        if r > 0:
            release_sum += ranked[_RELEASES, r - 1]
        lo, hi = -1, -1  # the interval of attach counts the rules admit with r releases
        for a in range(min(n_attach, max_legs - r) + 1):
            if sizes_legal(r, a, attached, min_attached, max_legs, allow_empty):
                if lo < 0:
                    lo = a
                hi = a
        if lo < 0:
            continue
        a = min(max(positive_attaches, lo), hi)
        if release_sum + ranked[_ATTACH_SUM, a] > best:
            best, best_r, best_a = release_sum + ranked[_ATTACH_SUM, a], r, a
    if best_r < 0:
        return NO_LEGAL_COMMAND
    command = np.int64(0)
    for j in range(best_r):
        command |= leg_bit(n, int(ranked[_RELEASES + 1, j]))
    for j in range(best_a):
        command |= leg_bit(n, int(ranked[_ATTACHES + 1, j]))
    return command


_RELEASES, _ATTACHES, _ATTACH_SUM = 0, 2, 4  # best_subset's scratch rows: keys (the row after: their legs), sums


@njit(cache=True, inline="always")
def _rank_into(ranked, row, count, limit, k, i):
    """Insert leg ``i`` of key ``k`` into the ``count`` ranked entries of ``ranked[row]`` (their legs in
    the row after; descending, ties and NaNs in leg order, NaN after every number: a stable sort of
    ``-key``), keeping at most ``limit``; returns the new count. Legs arrive in leg order, so ``i``
    goes after its equals."""
    pos = count
    while pos > 0 and (ranked[row, pos - 1] < k or (ranked[row, pos - 1] != ranked[row, pos - 1] and k == k)):
        pos -= 1  # the entry before is strictly worse than k: k goes in front of it
    if pos >= limit:
        return count
    for j in range(min(count, limit - 1), pos, -1):
        ranked[row, j], ranked[row + 1, j] = ranked[row, j - 1], ranked[row + 1, j - 1]
    ranked[row, pos], ranked[row + 1, pos] = k, i
    return min(count + 1, limit)


@njit(cache=True, inline="always")
def toggle_draw_count(command):
    """The one draw rule: a step consumes one uniform per commanded leg, and at least one."""
    return max(1, popcount(command))
