"""The leaf values of the MCTS: what a leaf adds for the future below it, by the leaf mode (``LEAF_*``).

- ``LEAF_COMMITTED``: the committed gain (the next ``LAG`` displacements, which no command can change);
- ``LEAF_ZERO``: nothing;
- ``LEAF_ROLLOUT``: a playout of uniform random legal commands, then the committed gain;
- ``LEAF_GREEDY``: a playout of lag-aware greedy commands down to a common depth, then the committed gain;
- ``LEAF_LEARNED``: the committed gain plus the shipped value network (:mod:`gait_search.value`).

Every mode works at every cap on legs per command: a playout lists the legal commands while they are few
and draws a uniform legal command past that.
"""

from __future__ import annotations

from numba import njit

from walker.physics import gait_state_of
from gait_search.children import draw_legal_command
from gait_search.domain import domain_committed, domain_committed_advance, domain_step
from gait_search.mcts.modes import LEAF_COMMITTED, LEAF_GREEDY, LEAF_LEARNED, LEAF_ROLLOUT
from gait_search.mcts.proposal import greedy_command
from gait_search.mcts.tree import ENUMERATE_MAX_CHILDREN, copy_state, legal_children
from gait_search.rng import randint
from gait_search.value.net import learned_leaf


@njit(cache=True)
def playout_value(s, prm, t, stop, previous_command, greedy, cfg, rng, sc):
    """The return of playing from ``s`` (after ``t`` commands) until step ``stop``, then the committed gain.

    The commands are uniform random legal ones, or the lag-aware greedy ones when ``greedy``. A
    playout that finds no legal command ends there (without the committed part).
    """
    copy_state(sc.state, s)
    value = 0.0
    discount = 1.0
    prev = previous_command
    while t < stop:
        count = legal_children(sc.state, prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs, cfg.allow_empty,
                               cfg.list_all, sc.binom, sc.listed)
        if count == 0:
            return value
        if greedy:
            command = greedy_command(sc.state, prm, t, cfg.horizon, prev, cfg.min_attached, cfg.no_repeat,
                                     cfg.max_legs, cfg.allow_empty, count, sc.listed, rng, sc.trial, sc.draws, sc.keys)
        elif count <= ENUMERATE_MAX_CHILDREN:
            command = sc.listed[randint(rng, count)]
        else:
            command = draw_legal_command(gait_state_of(sc.state), sc.draws.shape[0], prev, cfg.min_attached,
                                         cfg.no_repeat, cfg.max_legs, cfg.allow_empty, float(count), sc.binom, rng)
        value += discount * domain_step(sc.state, command, prm, rng, sc.draws)
        discount *= cfg.gamma
        prev = command
        t += 1
    return value + discount * domain_committed_advance(sc.state, prm, cfg.horizon - t)


@njit(cache=True, inline="always")
def evaluate(tree, node, prm, limit, cfg, rng, sc, net, inv_len, rim):
    """The leaf's value: what the leaf mode (``LEAF_*``) adds for the future below ``node``.

    ``LEAF_GREEDY`` plays down to ``limit + rollout_depth``, so leaves reached at different depths
    are valued over the same number of future steps and compare fairly. ``LEAF_LEARNED`` is
    :func:`gait_search.value.net.learned_leaf` with the weights ``net`` (``inv_len``, ``rim``: the
    observation's scales).
    """
    t = tree.step[node]
    s = tree.states[node]
    mode = cfg.leaf_mode
    if mode == LEAF_ROLLOUT or mode == LEAF_GREEDY:
        # (one call site, the flag a run-time bool: a literal True/False would compile playout_value twice)
        greedy = mode == LEAF_GREEDY
        stop = min((limit if greedy else t) + cfg.rollout_depth, cfg.horizon)
        return playout_value(s, prm, t, stop, tree.action[node], greedy, cfg, rng, sc)
    if mode == LEAF_LEARNED:
        return learned_leaf(s, tree.action[node], cfg.horizon - t, prm, inv_len, rim, net, sc.obs, sc.features,
                            sc.hidden1, sc.hidden2)
    return static_leaf(s, t, prm, cfg)


@njit(cache=True, inline="always")
def plays_leaf(cfg):
    """Whether the leaf mode plays (or reads a network): else :func:`static_leaf` values the leaf."""
    return cfg.leaf_mode == LEAF_ROLLOUT or cfg.leaf_mode == LEAF_GREEDY or cfg.leaf_mode == LEAF_LEARNED


@njit(cache=True, inline="always")
def static_leaf(s, t, prm, cfg):
    """The leaf value of the modes that play nothing: the committed gain (``LEAF_COMMITTED``) or zero."""
    if cfg.leaf_mode == LEAF_COMMITTED:
        return domain_committed(s, prm, cfg.horizon - t)
    return 0.0
