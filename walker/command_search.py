"""Numba kernels over joint commands (:mod:`walker.commands`): leg bits, the legs a command may use,
and the best legal command for additive per-leg scores.

:func:`best_subset` is the one "best legal command" search: the joint env's legality projection,
the branching DQN's decoding, CMA-ES's decoding and the joint MCTS's proposals all call it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from walker.physics import popcount

NO_LEGAL_COMMAND = -1  # what a search for a legal command returns when none is legal (0: the empty command)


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
