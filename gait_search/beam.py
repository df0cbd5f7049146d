"""Beam search over gait sequences: the optimality yardstick.

At every step each of the ``width`` kept sequences is extended by every legal command, all
candidates are stepped with the physics kernel, and the ``width`` best survive. Candidates are
ranked by ``x(t+1)`` plus the displacement that is already committed (the next two steps, which no
command can change; clipped to the horizon), i.e. by the exact position two steps ahead. Ties are
broken at random from the seed. At the horizon the ranking is ``x(T)`` itself, the objective.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from walker.physics import CX
from gait_search.domain import Problem, domain_committed, domain_legal, domain_step
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng, randint


@njit(cache=True)
def beam_kernel(s0, prm, steps, width, min_attached, no_repeat, rng):
    """Beam search from state ``s0``.

    Returns ``(legs, x_final, steps_done)``: the 0-based legs of the best sequence, its final x
    and the number of steps completed (less than ``steps`` only if no legal command was left).
    """
    n = (s0.shape[0] - 3) // 7
    size = s0.shape[0]
    states = np.empty((width, size))
    states[0] = s0
    prev = np.full(width, -1, np.int64)
    n_beams = 1
    parent_hist = np.zeros((steps, width), np.int64)
    leg_hist = np.zeros((steps, width), np.int64)
    cap = width * n
    cand = np.empty((cap, size))
    cand_parent = np.empty(cap, np.int64)
    cand_leg = np.empty(cap, np.int64)
    cand_score = np.empty(cap)
    mask = np.zeros(n, np.bool_)
    for t in range(steps):
        nc = 0
        for b in range(n_beams):
            domain_legal(states[b], prev[b], min_attached, no_repeat, mask)
            for k in range(n):
                if mask[k]:
                    cand[nc] = states[b]
                    domain_step(cand[nc], k, prm, rng)
                    cand_score[nc] = cand[nc, CX] + domain_committed(cand[nc], prm, steps - t - 1)
                    cand_parent[nc] = b
                    cand_leg[nc] = k
                    nc += 1
        if nc == 0:
            steps = t
            break
        # random permutation, then a stable sort by score: ties are broken at random
        perm = np.arange(nc)
        for i in range(nc - 1, 0, -1):
            j = randint(rng, i + 1)
            perm[i], perm[j] = perm[j], perm[i]
        order = perm[np.argsort(-cand_score[perm], kind="mergesort")]
        n_beams = min(width, nc)
        for b in range(n_beams):
            c = order[b]
            states[b] = cand[c]
            prev[b] = cand_leg[c]
            parent_hist[t, b] = cand_parent[c]
            leg_hist[t, b] = cand_leg[c]
    legs = np.empty(steps, np.int64)
    b = 0  # beams are sorted: beam 0 is the best
    for t in range(steps - 1, -1, -1):
        legs[t] = leg_hist[t, b]
        b = parent_hist[t, b]
    return legs, states[0, CX], steps


def beam_search(problem: Problem, width: int = 1000, seed: int | None = 0) -> Plan:
    """Beam search of ``width`` over ``problem.steps`` commands (see module docstring)."""
    if width < 1:
        from walker.errors import WalkerInputError
        raise WalkerInputError(f"beam width must be >= 1, not {width}")
    t0 = time.perf_counter()
    legs, _, done = beam_kernel(problem.initial_state(), problem.kernel_params(), problem.steps, int(width),
                                problem.rules.min_attached, problem.rules.no_repeat, make_rng(seed))
    elapsed = time.perf_counter() - t0
    return execute(problem, "beam", {"width": int(width)}, legs[:done] + 1, seed, elapsed)
