"""Joint-command MCTS, part 2: one simulation (select with widening, expand, evaluate, backup),
the root choice and the greedy plan completion, on a :class:`.joint_tree.JointTree`.

Selection descends while the node may not widen: UCB1 on sibling-normalised Q over the node's
children list (as :func:`gait_search.mcts.search.ucb_child`). A node the widening schedule allows
another child gets one: its first child is the proposal's mode (the lag-aware joint greedy
command), later ones are samples from the proposal; a sample that repeats a child counts as a
duplicate and the descent goes on by UCB (after ``DUPLICATE_LIMIT`` of them the node stops
widening). The new child is the simulation's leaf, valued by the leaf mode (committed gain, or the
joint greedy played on, then the committed gain), and the return is backed up to the root.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from walker.physics import command_legal, committed_gain, gait_state_of, n_cirri_of, step_command_inplace
from gait_search.mcts.joint_tree import (DEAD, DUPLICATE_LIMIT, NO_COMMAND, NO_NODE, OPEN, SATURATED, child_with,
                                         ensure_deltas, greedy_command, init_joint_node, joint_step, marginals_into,
                                         sample_command, widening_allows)
from gait_search.mcts.incumbent import IMPROVEMENT
from gait_search.mcts.modes import FINAL_BEST, FINAL_VISITS, LEAF_GREEDY
from gait_search.mcts.tree import q_value
from gait_search.rng import offer_max

SAMPLE_TRIES = 8  # proposal draws for a node's first child when its mode is illegal


@njit(cache=True)
def ucb_joint(first_child, next_sibling, visits, reward, value_sum, best_return, p, exploration, gamma, use_max,
              rng):
    """UCB1 child of ``p`` on sibling-normalised Q, over its children list; ties at random."""
    qmin, qmax = np.inf, -np.inf
    c = first_child[p]
    while c != NO_NODE:
        q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
        qmin, qmax = min(qmin, q), max(qmax, q)
        c = next_sibling[c]
    scale = qmax - qmin
    log_n = math.log(max(visits[p], 1))
    best, chosen, ties = -np.inf, NO_NODE, 0
    c = first_child[p]
    while c != NO_NODE:
        q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
        score = ((q - qmin) / scale if scale > 0 else 0.5) + exploration * math.sqrt(log_n / visits[c])
        best, chosen, ties = offer_max(score, c, best, chosen, ties, rng)
        c = next_sibling[c]
    return chosen


@njit(cache=True)
def new_command(gait, node, first_child, next_sibling, action, n_children, duplicates, widening, deltas,
                min_attached, no_repeat, max_legs, rng):
    """The command of ``node``'s next child (``NO_COMMAND``: none new this time; ``widening``
    updated when the node turns out saturated or dead)."""
    prev = action[node]
    d = deltas[node]
    if n_children[node] == 0:
        command = greedy_command(gait, prev, d, min_attached, no_repeat, max_legs)
        for _ in range(SAMPLE_TRIES):
            if command != NO_COMMAND:
                break
            command = sample_command(gait, prev, d, min_attached, no_repeat, max_legs, rng)
        if command == NO_COMMAND:
            widening[node] = DEAD
        return command
    command = sample_command(gait, prev, d, min_attached, no_repeat, max_legs, rng)
    if command == NO_COMMAND or child_with(first_child, next_sibling, action, node, command) != NO_NODE:
        duplicates[node] += 1
        if duplicates[node] >= DUPLICATE_LIMIT:
            widening[node] = SATURATED
        return NO_COMMAND
    return command


@njit(cache=True)
def greedy_playout(s, prm, t, stop, horizon, previous_command, min_attached, no_repeat, max_legs, gamma, scratch,
                   trial, zeros, d):
    """The joint greedy played from ``s`` (after ``t`` commands) to step ``stop``, then the committed
    gain (toggles succeed: a valuation, not a draw)."""
    scratch[:] = s
    value, discount, prev = 0.0, 1.0, previous_command
    while t < stop:
        marginals_into(scratch, prm, t, horizon, prev, no_repeat, d, trial, zeros)
        command = greedy_command(gait_state_of(scratch), prev, d, min_attached, no_repeat, max_legs)
        if command == NO_COMMAND:
            return value
        value += discount * step_command_inplace(scratch, command, zeros, prm)
        discount *= gamma
        prev = command
        t += 1
    return value + discount * committed_gain(scratch, prm, horizon - t)


@njit(cache=True)
def simulate_joint(parent, first_child, next_sibling, action, step, visits, n_children, duplicates, widening,
                   has_deltas, reward, value_sum, best_return, states, deltas, n_nodes, n_sims, prm, model, horizon,
                   depth, exploration, gamma, use_max, leaf_mode, rollout_depth, min_attached, no_repeat, max_legs,
                   rng):
    """Run up to ``n_sims`` simulations from the root (node 0); returns the new node count. ``model``
    is ``prm`` with reliable toggles (for the marginals and greedy valuations)."""
    n = deltas.shape[1]
    scratch = np.empty(states.shape[1])
    trial = np.empty(states.shape[1])
    us = np.zeros(n)
    zeros = np.zeros(n)
    d = np.empty(n)
    capacity = parent.shape[0]
    limit = min(step[0] + depth, horizon)
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node = 0
        leaf = False
        while step[node] < limit and widening[node] != DEAD:
            if widening[node] == OPEN and widening_allows(visits, n_children, node):
                ensure_deltas(has_deltas, step, action, states, deltas, node, model, horizon, no_repeat, trial,
                              zeros)
                command = new_command(gait_state_of(states[node]), node, first_child, next_sibling, action,
                                      n_children, duplicates, widening, deltas, min_attached, no_repeat, max_legs,
                                      rng)
                if command != NO_COMMAND:
                    child = n_nodes
                    n_nodes += 1
                    states[child] = states[node]
                    gain = joint_step(states[child], command, prm, rng, us)
                    init_joint_node(parent, first_child, next_sibling, action, step, visits, n_children,
                                    duplicates, widening, has_deltas, reward, value_sum, best_return, states, deltas,
                                    child, node, command, step[node] + 1, gain)
                    next_sibling[child] = first_child[node]
                    first_child[node] = child
                    n_children[node] += 1
                    node = child
                    leaf = True
                    break
            if n_children[node] == 0:
                break  # dead (nothing legal): the node is a leaf
            node = ucb_joint(first_child, next_sibling, visits, reward, value_sum, best_return, node, exploration,
                             gamma, use_max, rng)
        t = step[node]
        if leaf_mode == LEAF_GREEDY and leaf:
            value = greedy_playout(states[node], model, t, min(limit + rollout_depth, horizon), horizon,
                                   action[node], min_attached, no_repeat, max_legs, gamma, scratch, trial, zeros, d)
        else:
            value = committed_gain(states[node], prm, horizon - t)
        while True:  # backup
            visits[node] += 1
            value_sum[node] += value
            best_return[node] = max(best_return[node], value)
            if node == 0:
                break
            value = reward[node] + gamma * value
            node = parent[node]
    return n_nodes


@njit(cache=True)
def choose_joint(first_child, next_sibling, action, visits, reward, value_sum, best_return, final_mode, gamma, rng):
    """The root's command by the final mode (``FINAL_*``), ties at random; ``NO_COMMAND`` if none."""
    best, chosen, ties = -np.inf, NO_COMMAND, 0
    c = first_child[0]
    while c != NO_NODE:
        if visits[c] > 0:
            if final_mode == FINAL_VISITS:
                score = float(visits[c])
            else:
                score = q_value(visits, reward, value_sum, best_return, c, gamma, final_mode == FINAL_BEST)
            best, chosen, ties = offer_max(score, action[c], best, chosen, ties, rng)
        c = next_sibling[c]
    return chosen


@njit(cache=True)
def complete_joint(s0, t0, horizon, previous_command, commands, n_given, model, min_attached, no_repeat, max_legs):
    """Play ``commands[t0:t0 + n_given]`` from ``s0`` while each is legal, then the joint greedy to
    the horizon, writing the commands played into ``commands[t0:horizon]``. Returns the exact
    return under ``model`` (reliable toggles), or ``-inf`` if no legal command is left."""
    n = n_cirri_of(s0.shape[0])
    scratch = s0.copy()
    trial = np.empty(s0.shape[0])
    zeros = np.zeros(n)
    d = np.empty(n)
    value, prev, following = 0.0, previous_command, True
    for t in range(t0, horizon):
        gait = gait_state_of(scratch)
        command = commands[t] if following and t < t0 + n_given else NO_COMMAND
        if command != NO_COMMAND and not command_legal(gait, n, command, prev, min_attached, no_repeat, max_legs):
            command = NO_COMMAND  # illegal here (a failed toggle moved the state)
        if command == NO_COMMAND:
            following = False
            marginals_into(scratch, model, t, horizon, prev, no_repeat, d, trial, zeros)
            command = greedy_command(gait, prev, d, min_attached, no_repeat, max_legs)
            if command == NO_COMMAND:
                return -np.inf
        commands[t] = command
        value += step_command_inplace(scratch, command, zeros, model)
        prev = command
    return value


@njit(cache=True)
def best_joint_child(first_child, next_sibling, visits, reward, value_sum, best_return, node, gamma, use_max):
    """The visited child of ``node`` with the best backed-up value (the first of equals), or ``NO_NODE``."""
    best, chosen = -np.inf, NO_NODE
    c = first_child[node]
    while c != NO_NODE:
        if visits[c] > 0:
            q = q_value(visits, reward, value_sum, best_return, c, gamma, use_max)
            if q > best:
                best, chosen = q, c
        c = next_sibling[c]
    return chosen


@njit(cache=True)
def fortify_joint(first_child, next_sibling, action, step, visits, reward, value_sum, best_return, states, horizon,
                  model, gamma, use_max, n_candidates, min_attached, no_repeat, max_legs, incumbent,
                  incumbent_return):
    """Bertsekas' fortified rollout (:mod:`gait_search.mcts.incumbent`) for joint commands: the best
    stored path below each of the ``n_candidates`` best root children (0: all), and each of its
    prefixes (as the one-leg :func:`gait_search.mcts.incumbent.fortify`), completed by the joint
    greedy, replaces the incumbent ``incumbent[step[0]:]`` if its exact return is larger.
    Returns ``(new incumbent return, whether it was replaced)``."""
    t0 = step[0]
    count = 0
    c = first_child[0]
    while c != NO_NODE:
        count += 1
        c = next_sibling[c]
    roots = np.empty(count, np.int64)
    window = np.empty(count)
    count = 0
    c = first_child[0]
    while c != NO_NODE:
        roots[count] = c
        window[count] = q_value(visits, reward, value_sum, best_return, c, gamma, use_max) if visits[c] > 0 \
            else -np.inf
        count += 1
        c = next_sibling[c]
    order = np.argsort(-window, kind="mergesort")
    work = incumbent.copy()
    path = np.empty_like(incumbent)
    best, replaced = incumbent_return, False
    for i in range(count if n_candidates == 0 else min(n_candidates, count)):
        if window[order[i]] == -np.inf:
            break
        depth = 0
        node = roots[order[i]]
        while node != NO_NODE:
            path[depth] = action[node]
            depth += 1
            node = best_joint_child(first_child, next_sibling, visits, reward, value_sum, best_return, node, gamma,
                                    use_max)
        for d in range(depth, 0, -1):  # the whole path, then each shorter prefix: less window-exploiting
            work[t0:t0 + d] = path[:d]
            value = complete_joint(states[0], t0, horizon, action[0], work, d, model, min_attached, no_repeat,
                                   max_legs)
            if value > best + IMPROVEMENT:
                best, replaced = value, True
                incumbent[t0:horizon] = work[t0:horizon]
    return best, replaced
