"""Fortified rollout (Bertsekas): the search proposes, complete plans decide.

A depth-limited search optimises its window, and a window optimised well cashes in stretch at its
edge at the expense of the steps after it: more simulations, worse gait. The planner therefore
keeps an *incumbent*, a complete command sequence to the horizon with its exact return, and
executes its first command. After every search each expanded root child proposes a candidate: the
best path stored below it (the child with the best backed-up value, all the way down), completed
by the lag-aware greedy policy to the horizon. A candidate replaces the incumbent only if its exact
return is larger, so the executed gait is never worse than greedy nor than any complete plan ever
evaluated, and more simulations can only add or improve candidates.

Plans are evaluated with the model ``prm`` the caller passes (with ``p_switch = 1``: the most
likely outcome), legs 0-based and indexed by absolute step (``legs[t]`` is the command after
``t`` commands).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gait_search.domain import domain_legal, domain_n_actions, domain_step
from gait_search.mcts.search import greedy_leg
from gait_search.mcts.tree import copy_state, q_value

IMPROVEMENT = 1e-12  # a candidate must beat the incumbent by more than this (float noise is no gain)


@njit(cache=True)
def complete_plan(s0, t0, horizon, previous_leg, legs, n_given, prm, min_attached, no_repeat, rng, scratch, trial,
                  mask):
    """Play ``legs[t0:t0 + n_given]`` from ``s0`` while each is legal, then the lagged-greedy policy
    to the horizon; ``legs[t0:horizon]`` become the commands played. Returns the plan's exact
    return (the x-gain from ``s0``), or ``-inf`` when it runs out of legal commands.

    A command that is illegal (its state moved: a failed toggle) truncates the given part there.
    """
    copy_state(scratch, s0)
    value = 0.0
    prev = previous_leg
    following = True
    for t in range(t0, horizon):
        if domain_legal(scratch, prev, min_attached, no_repeat, mask) == 0:
            return -np.inf
        leg = legs[t] if following and t < t0 + n_given else -1
        if leg < 0 or not mask[leg]:
            following = False
            leg = greedy_leg(scratch, prm, t, horizon, rng, trial, mask)
        legs[t] = leg
        value += domain_step(scratch, leg, prm, rng)
        prev = leg
    return value


@njit(cache=True)
def best_child(visits, reward, value_sum, best_return, children, node, gamma, use_max):
    """The visited child of ``node`` with the best backed-up value (the first of equals), or -1."""
    best = -np.inf
    chosen = -1
    for k in range(children.shape[1]):
        c = children[node, k]
        if c >= 0 and visits[c] > 0:
            q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
            if q > best:
                best, chosen = q, c
    return chosen


@njit(cache=True)
def fortify(action, step, visits, reward, value_sum, best_return, states, children, root, horizon, prm, gamma,
            use_max, n_candidates, min_attached, no_repeat, rng, incumbent, incumbent_return):
    """Offer the candidates of the ``n_candidates`` best root children (by backed-up value; 0: all)
    against the incumbent ``incumbent[step[root]:]`` worth ``incumbent_return``: each child's best
    stored path and each of its prefixes, greedily completed (a prefix of length 1 is Bertsekas'
    one-step rollout of the greedy policy; the whole path is what the window search found). The best replaces the incumbent in place if it is better.
    Returns ``(new incumbent return, whether a candidate replaced it)``.
    """
    t0 = step[root]
    n = children.shape[1]
    work = np.empty_like(incumbent)
    path = np.empty_like(incumbent)
    scratch = np.empty(states.shape[1])
    trial = np.empty(states.shape[1])
    mask = np.zeros(n, np.bool_)
    window = np.full(n, -np.inf)  # root children's backed-up values; -inf: not a candidate
    for k in range(n):
        c = children[root, k]
        if c >= 0 and visits[c] > 0:
            window[k] = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
    order = np.argsort(-window, kind="mergesort")
    best = incumbent_return
    replaced = False
    for i in range(n if n_candidates == 0 else min(n_candidates, n)):
        k = order[i]
        if window[k] == -np.inf:
            break
        depth = 0
        node = children[root, k]
        while node >= 0:
            path[depth] = action[node]
            depth += 1
            node = best_child(visits, reward, value_sum, best_return, children, node, gamma, use_max)
        for d in range(depth, 0, -1):  # the whole path, then each shorter prefix: less window-exploiting
            for i in range(d):
                work[t0 + i] = path[i]
            value = complete_plan(states[root], t0, horizon, action[root], work, d, prm, min_attached, no_repeat,
                                  rng, scratch, trial, mask)
            if value > best + IMPROVEMENT:
                best = value
                replaced = True
                for t in range(t0, horizon):
                    incumbent[t] = work[t]
    return best, replaced


@njit(cache=True)
def replan_incumbent(s, t0, horizon, previous_leg, incumbent, prm, min_attached, no_repeat, rng):
    """The incumbent's exact return from the real state ``s``: its commands while they stay legal,
    then greedy (after a failed toggle a command may have become illegal; entries < 0 are no
    command yet: a fresh incumbent is the greedy plan). Updates it in place."""
    scratch = np.empty(s.shape[0])
    trial = np.empty(s.shape[0])
    mask = np.zeros(domain_n_actions(s), np.bool_)
    return complete_plan(s, t0, horizon, previous_leg, incumbent, horizon - t0, prm, min_attached, no_repeat, rng,
                         scratch, trial, mask)
