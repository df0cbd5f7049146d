"""Beam search over gait sequences (the optimality yardstick) and the greedy planner (width 1).

At every step each of the ``width`` kept sequences is extended by every legal command, all
candidates are stepped with the physics kernel, and the ``width`` best survive. Candidates are
ranked by ``x(t+1)`` plus the displacement that is already committed (``lookahead`` = 2: the next
two steps, which no command can change, clipped to the horizon), i.e. by the exact position two
steps ahead; at the horizon the ranking is ``x(T)`` itself, the objective. Ties are broken at
random from the seed (or by lowest leg, like Python's ``max``, with ``random_ties=False``).

Greedy is beam search of width 1. With ``lookahead=0`` it ranks by the immediate reward, which no
command can change (a command moves the cell two steps later), so every choice is a tie: that is
the study's one-step greedy planner (0.09 in 20 steps with lowest-leg ties).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from walker.errors import WalkerInputError
from walker.physics import CX
from gait_search.domain import Problem, domain_committed, domain_legal, domain_step
from gait_search.options import GREEDY_SCORES, TIE_RULES
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng, randint


@njit(cache=True)
def beam_step(states, prev, n_beams, t, steps, lookahead, random_ties, prm, min_attached, no_repeat, rng,
              cand, cand_parent, cand_leg, cand_score, parent_out, leg_out):
    """Extend the ``n_beams`` rows of ``states`` by one command; returns the new beam count.

    ``states`` (W, S) and ``prev`` (W,) are replaced by the survivors, best first; ``parent_out``
    and ``leg_out`` (W,) record where each survivor came from. Returns 0 when no command is legal.
    """
    width = states.shape[0]
    n = (states.shape[1] - 3) // 7
    mask = np.zeros(n, np.bool_)
    horizon = min(lookahead, steps - t - 1)
    nc = 0
    for b in range(n_beams):
        domain_legal(states[b], prev[b], min_attached, no_repeat, mask)
        for k in range(n):
            if mask[k]:
                cand[nc] = states[b]
                domain_step(cand[nc], k, prm, rng)
                cand_score[nc] = cand[nc, CX] + domain_committed(cand[nc], prm, horizon)
                cand_parent[nc] = b
                cand_leg[nc] = k
                nc += 1
    if nc == 0:
        return 0
    perm = np.arange(nc)
    if random_ties:  # a random permutation before a stable sort breaks ties at random
        for i in range(nc - 1, 0, -1):
            j = randint(rng, i + 1)
            perm[i], perm[j] = perm[j], perm[i]
    order = perm[np.argsort(-cand_score[perm], kind="mergesort")]
    kept = min(width, nc)
    for b in range(kept):
        c = order[b]
        states[b] = cand[c]
        prev[b] = cand_leg[c]
        parent_out[b] = cand_parent[c]
        leg_out[b] = cand_leg[c]
    return kept


def _search(problem: Problem, width: int, lookahead: int, random_ties: bool, seed, progress=None):
    """Run the beam; returns (1-based legs, interrupted). Ctrl-C keeps the best partial sequence."""
    n, size = problem.n_cirri, problem.initial_state().shape[0]
    prm, rules, rng = problem.kernel_params(), problem.rules, make_rng(seed)
    states = np.empty((width, size))
    states[0] = problem.initial_state()
    prev = np.full(width, -1, np.int64)
    cap = width * n
    cand, cand_parent, cand_leg, cand_score = (np.empty((cap, size)), np.empty(cap, np.int64),
                                               np.empty(cap, np.int64), np.empty(cap))
    parents = np.zeros((problem.steps, width), np.int64)
    legs = np.zeros((problem.steps, width), np.int64)
    n_beams, done, interrupted = 1, 0, False
    try:
        for t in range(problem.steps):
            kept = beam_step(states, prev, n_beams, t, problem.steps, lookahead, random_ties, prm,
                             rules.min_attached, rules.no_repeat, rng, cand, cand_parent, cand_leg, cand_score,
                             parents[t], legs[t])
            if kept == 0:
                break
            n_beams, done = kept, t + 1
            if progress is not None:
                progress(done, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    seq = np.empty(done, np.int64)
    b = 0  # survivors are sorted: row 0 is the best
    for t in range(done - 1, -1, -1):
        seq[t] = legs[t, b]
        b = parents[t, b]
    return seq + 1, interrupted


def _plan(problem, name, settings, width, lookahead, random_ties, seed, progress) -> Plan:
    t0 = time.perf_counter()
    legs, interrupted = _search(problem, width, lookahead, random_ties, seed, progress)
    elapsed = time.perf_counter() - t0
    if interrupted:
        problem = Problem(problem.geometry, problem.params, problem.rules, len(legs))
    return execute(problem, name, settings, legs, seed, elapsed, {"interrupted": interrupted})


def beam_search(problem: Problem, width: int = 1000, seed: int | None = 0, progress=None) -> Plan:
    """Beam search of ``width`` over ``problem.steps`` commands (see module docstring)."""
    if width < 1:
        raise WalkerInputError(f"beam width must be >= 1, not {width}")
    return _plan(problem, "beam", {"width": int(width)}, int(width), 2, True, seed, progress)


def greedy_plan(problem: Problem, score: str = "lagged", ties: str = "random", seed: int | None = 0,
                progress=None) -> Plan:
    """One-step greedy: the command whose own effect is best.

    ``score="lagged"`` ranks a command by the displacement it causes (x two steps ahead, exactly
    known); ``"immediate"`` by the reward of the step itself (the study's planner; it cannot see
    any command's effect). ``ties``: ``random`` (from the seed) or ``lowest`` leg.
    """
    if score not in GREEDY_SCORES:
        raise WalkerInputError(f"greedy score must be one of {', '.join(GREEDY_SCORES)}, not {score!r}")
    if ties not in TIE_RULES:
        raise WalkerInputError(f"tie rule must be one of {', '.join(TIE_RULES)}, not {ties!r}")
    return _plan(problem, "greedy", {"score": score, "ties": ties}, 1, 2 if score == "lagged" else 0,
                 ties == "random", seed, progress)
