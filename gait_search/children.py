"""The children a planner considers at a state: the legal commands, enumerated or sampled, and their scores.

A command is an N-bit mask of legs (:mod:`walker.commands`; 0 is the empty command) and the gait
rules are :mod:`walker.rules`. A planner that expands a state (beam, greedy, MCTS's progressive
widening) takes its children from :func:`children_into`:

* while the legal set holds at most :data:`walker.rules.ENUMERATE_MAX_COMMANDS` commands (its size
  is :func:`walker.rules.legal_count`' total, counted without listing it), every legal command
  is a child, in the order of :func:`walker.rules.legal_commands_into` (by size, then leg order: with
  one leg per step, the legal legs in leg order);
* past that, the children are sampled (:func:`sampled_commands_into`): every legal command of at
  most one leg, the *improving prefixes* (legs ranked by how much their one-leg command beats the
  empty one, added best first while the command stays legal: one child per prefix of two or more
  legs) and ``n_random`` uniform legal commands; duplicates removed.

A uniform legal command (:func:`draw_legal_command`) is the legal command of rank
``floor(u * size)`` in that same order, for one uniform ``u`` from the planner's rng, found by
counting (unranking) rather than listing: O(N^2) for any N and cap, no 2^N table. With one leg
per step it is exactly "a uniform pick among the legal legs in leg order", one uniform per pick.
Counts are float64, so past 2^53 legal commands the draw is uniform up to float rounding.

:func:`score_children` steps children (``numba.prange`` over a fixed number of chunks, each with its
own scratch state, so no child state is stored and the scores do not depend on the thread count)
and scores each like the beam: x one step on plus the committed gain of the next ``horizon``
(<= ``LAG``) steps. The search model is deterministic (planners plan as if every toggle succeeds;
:mod:`gait_search.closed_loop` handles the failures), so children are stepped with zero draws.
"""

from __future__ import annotations

import math

import numpy as np
import numba
from numba import njit, prange

from walker import rules
from walker.layout import THETA
from walker.physics import gait_state_of, n_cirri_of
from walker.rules import ENUMERATE_MAX_COMMANDS, NO_LEGAL_COMMAND, leg_bit
from gait_search.domain import domain_committed_advance, domain_execute, domain_progress
from gait_search.rng import uniform

RANDOM_CHILDREN = 256  # uniform legal commands among the sampled children of one state
SCORE_CHUNKS = 64  # children are stepped in this many chunks, one scratch state each
PARALLEL_MIN_CHILDREN = 4096  # fewer children are scored on one thread


def max_children(n: int, max_legs: int, n_random: int = RANDOM_CHILDREN) -> int:
    """The most children :func:`children_into` gives one state of an N-cirrus walker under a cap of
    ``max_legs`` legs per command: the commands of at most ``max_legs`` legs, while enumerated."""
    return min(rules.command_count(n, max_legs), max(ENUMERATE_MAX_COMMANDS, 1 + n + max(0, n - 1) + n_random))


def launch_threads() -> None:
    """Start numba's parallel threads; call it before the first kernel that may run :func:`score_children`.

    numba starts them when it loads a parallel kernel from its cache (``_reload_parfors``), but a
    kernel that was compiled against an already cached parallel callee does not carry that step, and
    its next load from the cache runs the callee's threads unstarted: a segfault (numba #8578,
    reproduced here: compile :func:`sampled_commands_into` alone, then the beam, then load the beam).
    ``numba.get_num_threads`` is the public call that starts them (once per process; microseconds
    after that)."""
    numba.get_num_threads()


def scratch_states(size: int) -> np.ndarray:
    """The per-chunk scratch of :func:`score_children` for state vectors of ``size``."""
    return np.empty((SCORE_CHUNKS, size))


@njit(cache=True)
def _score_range(states, parent_of, commands, lo, hi, prm, horizon, heading, s, scores):
    """:func:`score_children` of children ``lo .. hi - 1``, one after the other in scratch state ``s``."""
    certain = np.zeros(n_cirri_of(s.shape[0]))
    size = s.shape[0]
    for j in range(lo, hi):
        p = parent_of[j]
        for k in range(size):  # element-wise: a row view per child would cost reference counting
            s[k] = states[p, k]
        domain_execute(s, commands[j], certain, prm)
        x = domain_progress(s)  # read before the committed steps move s on
        scores[j] = x + domain_committed_advance(s, prm, horizon)
        if heading > 0.0:  # long walks: what the heading reached leaves the steps far ahead
            scores[j] += heading * math.cos(s[THETA])


@njit(cache=True, parallel=True)
def _score_chunks(states, parent_of, commands, count, prm, horizon, heading, scratch, scores):
    chunks = scratch.shape[0]
    per = (count + chunks - 1) // chunks
    for c in prange(chunks):
        _score_range(states, parent_of, commands, c * per, min(count, (c + 1) * per), prm, horizon, heading,
                     scratch[c], scores)


@njit(cache=True)
def score_children(states, parent_of, commands, count, prm, horizon, heading, scratch, scores):
    """``scores[j]``: x after ``commands[j]`` from ``states[parent_of[j]]`` plus the committed gain of
    ``horizon`` more steps (the deterministic search model: zero draws), plus ``heading`` times the
    cosine of the heading then (``heading > 0``: the beam on long walks). Each child is scored on
    its own, so the scores are the same on any number of threads; fewer than
    :data:`PARALLEL_MIN_CHILDREN` are scored on one (starting threads would cost more)."""
    if count < PARALLEL_MIN_CHILDREN:
        _score_range(states, parent_of, commands, np.int64(0), count, prm, horizon, heading, scratch[0], scores)
    else:
        _score_chunks(states, parent_of, commands, count, prm, horizon, heading, scratch, scores)


@njit(cache=True)
def _completions(release_left, attach_left, size_left, releases, attaches, attached, binom, min_attached, max_legs,
                 allow_empty):
    """How many ways ``size_left`` more legs can be taken from ``release_left`` attached and
    ``attach_left`` moving legs so that the command (``releases``/``attaches`` so far) is legal."""
    total = 0.0
    for r in range(min(size_left, release_left) + 1):
        a = size_left - r
        if a <= attach_left and rules.sizes_legal(releases + r, attaches + a, attached, min_attached, max_legs,
                                                  allow_empty):
            total += binom[release_left, r] * binom[attach_left, a]
    return total


@njit(cache=True, inline="always")
def uniform_rank(rng, total):
    """``floor(u * total)`` for one uniform ``u`` from ``rng``, kept below ``total``: the rank of a
    uniform pick among ``total`` legal commands (as a float: legal sets can exceed int64's exact range)."""
    return min(np.floor(uniform(rng) * total), total - 1.0)


@njit(cache=True)
def draw_legal_command(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, total, binom,
                       rng):
    """A uniform legal command: the one of rank ``floor(u * total)`` in the order of
    :func:`walker.rules.legal_commands_into`, ``total`` (> 0) being the size of the legal set
    (:func:`walker.rules.legal_count`); one uniform from ``rng`` (module docstring)."""
    allowed = rules.allowed_legs(n, previous_command, no_repeat)
    attached = n - rules.popcount(gait_state)
    n_release, n_attach = rules.popcount(allowed & ~gait_state), rules.popcount(allowed & gait_state)
    target = uniform_rank(rng, total)
    # (int64 zeros, not literals: numba would compile _completions once per literal it is first typed with)
    size, zero = np.int64(0), np.int64(0)
    while True:  # the block of commands of ``size`` legs that holds the target
        block = _completions(n_release, n_attach, size, zero, zero, attached, binom, min_attached, max_legs,
                             allow_empty)
        if target < block or size == min(max_legs, n_release + n_attach):
            break
        target -= block
        size += 1
    command, releases, attaches = np.int64(0), 0, 0
    release_left, attach_left = n_release, n_attach
    for i in range(n):  # lexicographic in leg order: take leg i when the target lies among its completions
        b = leg_bit(n, i)
        if size == 0:
            break
        if not allowed & b:
            continue
        moving = (gait_state & b) != 0
        if moving:
            attach_left -= 1
        else:
            release_left -= 1
        with_leg = _completions(release_left, attach_left, size - 1, releases + (not moving), attaches + moving,
                                attached, binom, min_attached, max_legs, allow_empty)
        if target < with_leg:
            command |= b
            size -= 1
            releases += not moving
            attaches += moving
        else:
            target -= with_leg
    return command


@njit(cache=True)
def random_legal_command(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom, rng,
                         listed=None):
    """A command drawn uniformly from the legal set (:func:`draw_legal_command`), or
    ``NO_LEGAL_COMMAND`` (nothing drawn) when none is legal. With ``listed`` (int64 scratch) a legal
    set that fits is listed and indexed at the same rank instead of unranked (the same command for
    the same uniform, in N tests at one leg per step)."""
    total = rules.legal_count(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom)
    if total == 0.0:
        return np.int64(NO_LEGAL_COMMAND)
    if listed is not None and total <= listed.shape[0]:
        target = uniform_rank(rng, total)
        rules.legal_commands_into(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty,
                                  listed)
        return listed[int(target)]
    return draw_legal_command(gait_state, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, total,
                              binom, rng)


@njit(cache=True)
def sampled_commands_into(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, n_random, binom, rng,
                          prm, horizon, scratch, out, scores):
    """The sampled children of state ``s`` (module docstring) into ``out`` (ascending bitmasks);
    returns how many. ``out`` and ``scores`` hold at least ``1 + 2 N + n_random``."""
    n = n_cirri_of(s.shape[0])
    g = gait_state_of(s)
    out[0] = 0  # the empty command: the reference of the one-leg gains (kept only when legal)
    count = np.int64(1)
    for i in range(n):
        if rules.command_legal(g, n, leg_bit(n, i), previous_command, min_attached, no_repeat, max_legs, allow_empty):
            out[count] = leg_bit(n, i)
            count += 1
    parent_of = np.zeros(count, np.int64)
    score_children(s.reshape((1, s.shape[0])), parent_of, out, count, prm, horizon, 0.0, scratch, scores)
    gains = scores[1:count] - scores[0]
    command = np.int64(0)
    for r in np.argsort(-gains, kind="mergesort"):
        if gains[r] <= 0.0:
            break
        wider = command | out[1 + r]
        if rules.command_legal(g, n, wider, previous_command, min_attached, no_repeat, max_legs, allow_empty):
            command = wider
            if rules.popcount(command) >= 2:
                out[count] = command
                count += 1
    if not rules.command_legal(g, n, np.int64(0), previous_command, min_attached, no_repeat, max_legs, allow_empty):
        out[0] = out[count - 1]  # the empty command is no child here: the last one takes its place
        count -= 1
    total = rules.legal_count(g, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom)
    if total > 0.0:
        for _ in range(n_random):
            out[count] = draw_legal_command(g, n, previous_command, min_attached, no_repeat, max_legs, allow_empty,
                                            total, binom, rng)
            count += 1
    unique = np.unique(out[:count])
    out[:unique.shape[0]] = unique
    return unique.shape[0]


def sampling_children(n: int, max_legs: int):
    """``n_random`` for :func:`children_into`: :data:`RANDOM_CHILDREN`, or None where no legal set of an
    N-cirrus walker under the cap can outgrow the enumeration (up to 16 cirri at any cap, 63 at a cap of 2):
    then the sampling is not even compiled (numba drops the branch on ``n_random is None``)."""
    return None if rules.command_count(n, max_legs) <= ENUMERATE_MAX_COMMANDS else RANDOM_CHILDREN


@njit(cache=True)
def children_into(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, n_random, binom, rng, prm,
                  horizon, scratch, out, scores):
    """The children of state ``s`` after ``previous_command`` into ``out``: every legal command while
    there are at most ``ENUMERATE_MAX_COMMANDS``, else :func:`sampled_commands_into` (``n_random`` None:
    never, :func:`sampling_children`); returns how many (``out`` holds :func:`max_children`).
    ``scores`` is scratch for the sampling."""
    n = n_cirri_of(s.shape[0])
    g = gait_state_of(s)
    if n_random is None:
        return rules.legal_commands_into(g, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, out)
    total = rules.legal_count(g, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, binom)
    if total <= ENUMERATE_MAX_COMMANDS:
        return rules.legal_commands_into(g, n, previous_command, min_attached, no_repeat, max_legs, allow_empty, out)
    return sampled_commands_into(s, previous_command, min_attached, no_repeat, max_legs, allow_empty, n_random, binom,
                                 rng, prm, horizon, scratch, out, scores)
