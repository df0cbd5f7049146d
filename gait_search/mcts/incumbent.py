"""Fortified rollout (Bertsekas): the search proposes, complete plans decide.

A depth-limited search optimises its window, and a window optimised well cashes in stretch at its
edge at the expense of the steps after it: more simulations, worse gait. The planner therefore
keeps an *incumbent*, a command sequence with its exact return, and executes its first command.
After every search each expanded root child proposes a candidate: the best path stored below it
(the child with the best backed-up value, all the way down), completed by the lag-aware greedy
policy (:func:`gait_search.mcts.proposal.greedy_command`). A candidate replaces the incumbent only
if its exact return is larger, so more simulations can only add or improve candidates.

**What is exact and what is bounded.** Plans are compared over the *completion window*: the next
``min(steps left, COMPLETION_WINDOW)`` commands (100).

* While the steps left fit the window (every walk of up to 100 steps, and the last 100 steps of
  any walk) the comparison is over the rest of the horizon and exact: the executed gait is never
  worse than the greedy plan nor than any complete plan ever evaluated, as before, and the
  results are those of the full-horizon comparison, bit for bit.
* On longer walks a plan's value is its exact x-gain over the window plus :func:`straight_on`,
  the rest of the horizon walked at the window's own speed along the heading the window ends
  with. The x-gain of a long walk is mostly decided by its heading (the fastest cycles turn the
  cell about 0.24 rad per 1000 steps: repeated, they walk in a circle), which a window alone
  does not see; the estimate makes the comparison pay for a heading the window leaves behind. A
  candidate replaces the incumbent only if its value is larger from the same real state, so the
  guarantee holds window by window in that value: more search never makes the chosen window's
  value worse. The commands after the window are the greedy policy's, filled in one per step as
  the window moves on.
* The incumbent is kept and shifted, never recomputed: when the real step went as planned (always
  with reliable commands) its stored states and step gains move on with it, and only the one
  command entering the window is completed (:func:`shift_plan`). Only a failed toggle (the real
  state is not the planned one) replays the window from the real state. A step costs
  ``O(candidates x depth x window)`` whatever the horizon, and the shifted value equals a full
  replay's bit for bit (the same sum of the same gains, in the same order).

Plans are evaluated with the model ``prm`` the caller passes (with ``p_switch = 1``: the most
likely outcome), commands indexed by absolute step (``plan[t]`` is the command after ``t``
commands; ``UNPLANNED`` where the greedy policy is to fill in). The states and gains along a plan
live in rings of ``COMPLETION_WINDOW + 1`` rows indexed by ``step % rows``.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
from numba import njit

from walker.layout import CX, CY, THETA
from gait_search.domain import NO_LEGAL_COMMAND, domain_is_legal, domain_step
from gait_search.mcts.proposal import greedy_command
from gait_search.mcts.tree import copy_state, legal_children, q_value

IMPROVEMENT = 1e-12  # a candidate must beat the incumbent by more than this (float noise is no gain)
UNPLANNED = NO_LEGAL_COMMAND  # a plan entry the greedy completion fills (0 is the empty command)
COMPLETION_WINDOW = 100  # commands over which plans are compared (module docstring: exact up to it)


@njit(cache=True, inline="always")
def window_end(t0, horizon):
    """The end of the completion window that starts after ``t0`` commands."""
    return min(horizon, t0 + COMPLETION_WINDOW)


@njit(cache=True)
def straight_on(s_start, s_end, t0, end, horizon):
    """What a window from ``s_start`` (after ``t0`` commands) to ``s_end`` (after ``end``) leaves the
    rest of the horizon: its own speed (the centre's path over the window, per step) kept for the
    ``horizon - end`` steps after it, along the heading it ends with, as x-gain. 0 when the window
    reaches the horizon."""
    if end >= horizon or end <= t0:
        return 0.0
    speed = np.hypot(s_end[CX] - s_start[CX], s_end[CY] - s_start[CY]) / (end - t0)
    return (horizon - end) * speed * np.cos(s_end[THETA])


@njit(cache=True)
def complete_plan(s0, t0, previous_command, plan, n_given, prm, cfg, rng, sc, states, gains, work):
    """Play ``plan[t0:t0 + n_given]`` from ``s0`` while each is legal, then the lag-aware greedy
    policy to the end of the completion window; ``plan[t0:end]`` become the commands played, the
    rings ``states`` and ``gains`` their states (before each, and at ``end``) and step gains;
    ``work[0]`` counts the commands played (the planner's work, which tests hold to the window).
    Returns the plan's value: its exact x-gain from ``s0`` over the window (plus :func:`straight_on`
    when the window ends before the horizon), or ``-inf`` when it runs out of legal commands.

    A command that is illegal (its state moved: a failed toggle) truncates the given part there.
    """
    s = sc.state
    copy_state(s, s0)
    rows = gains.shape[0]
    value = 0.0
    prev = previous_command
    following = True
    end = window_end(t0, cfg.horizon)
    for t in range(t0, end):
        copy_state(states[t % rows], s)
        count = legal_children(s, prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs, cfg.allow_empty, cfg.list_all,
                               sc.binom, sc.listed)
        if count == 0:
            return -np.inf
        command = plan[t] if following and t < t0 + n_given else UNPLANNED
        if command == UNPLANNED or not domain_is_legal(s, command, prev, cfg.min_attached, cfg.no_repeat,
                                                       cfg.max_legs, cfg.allow_empty):
            following = False
            command = greedy_command(s, prm, t, cfg.horizon, prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs,
                                     cfg.allow_empty, count, sc.listed, rng, sc.trial, sc.draws, sc.keys)
        plan[t] = command
        gains[t % rows] = domain_step(s, command, prm, rng, sc.draws)
        work[0] += 1
        value += gains[t % rows]
        prev = command
    copy_state(states[end % rows], s)
    if end < cfg.horizon:
        value += straight_on(s0, s, t0, end, cfg.horizon)
    return value


@njit(cache=True)
def shift_plan(t, planned_end, plan, prm, cfg, rng, sc, states, gains, work):
    """The incumbent one real step on, as planned: the window ``[t, end)`` keeps the commands, states
    and gains of ``[t, planned_end)`` and the greedy policy fills the rest from the stored state at
    ``planned_end``. Returns the window's value (the same sum, in the same order, as a replay from
    ``states[t]`` would give), or ``-inf`` when no command is legal."""
    rows = gains.shape[0]
    end = window_end(t, cfg.horizon)
    s = sc.state
    copy_state(s, states[planned_end % rows])
    for k in range(planned_end, end):
        prev = plan[k - 1]  # (k > 0: the step before t was executed)
        count = legal_children(s, prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs, cfg.allow_empty, cfg.list_all,
                               sc.binom, sc.listed)
        if count == 0:
            return -np.inf
        plan[k] = greedy_command(s, prm, k, cfg.horizon, prev, cfg.min_attached, cfg.no_repeat, cfg.max_legs,
                                 cfg.allow_empty, count, sc.listed, rng, sc.trial, sc.draws, sc.keys)
        gains[k % rows] = domain_step(s, plan[k], prm, rng, sc.draws)
        work[0] += 1
        copy_state(states[(k + 1) % rows], s)
    value = 0.0
    for k in range(t, end):
        value += gains[k % rows]
    if end < cfg.horizon:
        value += straight_on(states[t % rows], states[end % rows], t, end, cfg.horizon)
    return value


@njit(cache=True)
def best_child(tree, node, gamma, use_max):
    """The visited child of ``node`` with the best backed-up value (the first of equals), or -1."""
    best = -np.inf
    chosen = -1
    for j in range(tree.n_children[node]):
        c = tree.children[node, j]
        if c >= 0 and tree.visits[c] > 0:
            q = q_value(tree, c, gamma, use_max)
            if q > best:
                best, chosen = q, c
    return chosen


@njit(cache=True)
def candidate_order(tree, root, gamma, use_max):
    """The root's slots, best backed-up value first (stable), and those values (``-inf``: not a candidate)."""
    n = tree.n_children[root]
    window = np.full(n, -np.inf)
    for j in range(n):
        c = tree.children[root, j]
        if c >= 0 and tree.visits[c] > 0:
            window[j] = q_value(tree, c, gamma, use_max)
    return np.argsort(-window, kind="mergesort"), window


# the incumbent's bookkeeping, kept in :attr:`IncumbentArrays.meta` so that kernels update it in place
START, END, PREVIOUS, IMPROVEMENTS, REPLAYS, SHIFTS = range(6)


class IncumbentArrays(NamedTuple):
    """What the incumbent is, as the kernels take it (rings of ``COMPLETION_WINDOW + 1`` rows, plans by step)."""

    plan: np.ndarray  # (T,) int64 the incumbent's commands by absolute step (``UNPLANNED``: none yet)
    states: np.ndarray  # (R, S) its states, before each command of the window and at its end
    gains: np.ndarray  # (R,) its step gains
    work: np.ndarray  # (T,) a candidate's commands (scratch)
    path: np.ndarray  # (T,) a root child's best stored path (scratch)
    work_states: np.ndarray  # (R, S) a candidate's states (scratch)
    work_gains: np.ndarray  # (R,) a candidate's gains (scratch)
    played: np.ndarray  # (1,) commands completed so far: initial plans, shifts, replays, candidates
    meta: np.ndarray  # (6,) int64: START, END of the window planned, PREVIOUS command before START, and the
    # counts of IMPROVEMENTS (searches whose candidate won), REPLAYS (windows replayed) and SHIFTS
    value: np.ndarray  # (1,) float64 its value over the window (``-inf``: it ran out of legal commands)


def incumbent_arrays(steps: int, state_size: int, played: np.ndarray | None = None) -> IncumbentArrays:
    """Arrays for an incumbent of a ``steps``-command walk (no plan yet), counting its work in
    ``played`` (a fresh counter by default)."""
    rows = COMPLETION_WINDOW + 1
    return IncumbentArrays(np.full(steps, UNPLANNED, np.int64), np.empty((rows, state_size)), np.empty(rows),
                           np.empty(steps, np.int64), np.empty(steps, np.int64), np.empty((rows, state_size)),
                           np.empty(rows), np.zeros(1, np.int64) if played is None else played,
                           np.zeros(6, np.int64), np.full(1, -np.inf))


@njit(cache=True, inline="always")
def same_state(a, b):
    """``np.array_equal`` of two state vectors (NaN equals nothing), without leaving the kernel."""
    for j in range(a.shape[0]):
        if a[j] != b[j]:
            return False
    return True


@njit(cache=True)
def as_planned(inc, state, t, previous_command):
    """Whether the walk reached step ``t`` in ``state`` as the incumbent planned (so its window can be shifted)."""
    meta = inc.meta
    if not np.isfinite(inc.value[0]) or not meta[START] <= t <= meta[START] + 1 or t > meta[END]:
        return False
    before = inc.plan[t - 1] if t > meta[START] else meta[PREVIOUS]
    return previous_command == before and same_state(state, inc.states[t % inc.gains.shape[0]])


@njit(cache=True)
def reevaluate(inc, state, t, previous_command, model, cfg, rng, sc):
    """The incumbent's value from the real ``state`` after ``t`` commands: shifted when the step went as
    planned, else replayed (a failed toggle moves it; an illegal command is re-completed)."""
    meta = inc.meta
    if as_planned(inc, state, t, previous_command):
        if t > meta[START]:
            meta[SHIFTS] += 1
            inc.value[0] = shift_plan(t, meta[END], inc.plan, model, cfg, rng, sc, inc.states, inc.gains, inc.played)
    else:
        meta[REPLAYS] += 1
        inc.value[0] = complete_plan(state, t, previous_command, inc.plan, max(0, meta[END] - t), model, cfg, rng, sc,
                                     inc.states, inc.gains, inc.played)
    meta[START] = t
    meta[END] = window_end(t, cfg.horizon)
    meta[PREVIOUS] = previous_command


@njit(cache=True)
def offer(inc, tree, first, stop, model, cfg, rng, sc):
    """Offer the candidates ranked ``first .. stop - 1`` among the root children (by backed-up value)
    against the incumbent: each child's best stored path and each of its prefixes, greedily
    completed (a prefix of length 1 is Bertsekas' one-step rollout of the greedy policy; the whole
    path is what the window search found). The best replaces the incumbent (plan, states, gains)
    in place if it is better; its ``work``, ``path`` and ``work_`` rings are scratch, ``played``
    counts the commands completed. Returns whether the ranks ran out before ``stop``."""
    t0 = tree.step[0]
    end = window_end(t0, cfg.horizon)
    order, window = candidate_order(tree, 0, cfg.gamma, cfg.use_max)
    best = inc.value[0]
    replaced = False
    exhausted = stop >= order.shape[0]
    rows = inc.gains.shape[0]
    for i in range(first, min(stop, order.shape[0])):
        j = order[i]
        if window[j] == -np.inf:
            exhausted = True
            break
        depth = 0
        node = tree.children[0, j]
        while node >= 0:
            inc.path[depth] = tree.action[node]
            depth += 1
            node = best_child(tree, node, cfg.gamma, cfg.use_max)
        for d in range(depth, 0, -1):  # the whole path, then each shorter prefix: less window-exploiting
            for k in range(d):
                inc.work[t0 + k] = inc.path[k]
            value = complete_plan(tree.states[0], t0, tree.action[0], inc.work, d, model, cfg, rng, sc,
                                  inc.work_states, inc.work_gains, inc.played)
            if value > best + IMPROVEMENT:
                best = value
                replaced = True
                for t in range(t0, end):
                    inc.plan[t] = inc.work[t]
                    copy_state(inc.states[t % rows], inc.work_states[t % rows])
                    inc.gains[t % rows] = inc.work_gains[t % rows]
                copy_state(inc.states[end % rows], inc.work_states[end % rows])
    inc.value[0] = best
    inc.meta[IMPROVEMENTS] += replaced
    return exhausted


@njit(cache=True, inline="always")
def planned_command(inc, t):
    """The incumbent's command after ``t`` commands, or ``NO_LEGAL_COMMAND`` when it has none."""
    return inc.plan[t] if np.isfinite(inc.value[0]) else NO_LEGAL_COMMAND


@njit(cache=True, inline="always")
def candidate_stop(n_children, candidates):
    """How many root children are offered (``candidates``; 0: all)."""
    return n_children if candidates == 0 else min(candidates, n_children)


class Incumbent:
    """The fortified rollout's incumbent plan: a command sequence over the completion window and its
    exact return under the model with reliable commands (the most likely outcome), kept and shifted
    from step to step (module docstring). Its arrays are :attr:`arrays`; the walk's kernels
    (:mod:`.walk`) update them, and the methods here call the same kernels from Python.

    The first is the better of the greedy plan under the rules' cap (``cfg``) and the greedy plan
    of one leg per step (``one_leg``: legal under any cap), so the loop never starts below one
    cirrus at a time. ``candidates``: root children offered per search (0: all).
    """

    def __init__(self, problem, candidates: int, cfg, one_leg, scratch, state: np.ndarray, rng):
        # its own random stream (greedy ties): the tree's draws stay those of the search without it
        self.candidates, self.cfg, self.scratch, self.rng = candidates, cfg, scratch, rng
        self.model = problem.reliable_kernel_params()
        played, best = np.zeros(1, np.int64), None  # (one work counter for both first plans)
        for settings in (cfg,) if one_leg is None else (cfg, one_leg):
            arrays = incumbent_arrays(problem.steps, state.shape[0], played)
            arrays.value[0] = complete_plan(state, 0, problem.previous_command, arrays.plan, 0, self.model, settings,
                                            self.rng, scratch, arrays.states, arrays.gains, played)
            if best is None or arrays.value[0] > best.value[0]:
                best = arrays
        self.arrays = best
        best.meta[END] = window_end(0, cfg.horizon)  # the window planned: [START, END)
        best.meta[PREVIOUS] = problem.previous_command
        self.candidate_seconds = 0.0  # the last candidate's completion time (time budgets)

    @property
    def value(self) -> float:
        return float(self.arrays.value[0])

    @property
    def improvements(self) -> int:
        return int(self.arrays.meta[IMPROVEMENTS])

    @property
    def replays(self) -> int:
        return int(self.arrays.meta[REPLAYS])

    @property
    def shifts(self) -> int:
        return int(self.arrays.meta[SHIFTS])

    def reevaluate(self, state: np.ndarray, t: int, previous_command: int) -> None:
        """:func:`reevaluate` (its value from the real state)."""
        reevaluate(self.arrays, state, t, previous_command, self.model, self.cfg, self.rng, self.scratch)

    def offer(self, tree, deadline: float | None = None) -> int:
        """Let the tree's candidates challenge it (with a ``deadline`` on :func:`time.perf_counter`:
        one at a time, while the next one is expected to end in time); returns the command to
        execute now (``NO_LEGAL_COMMAND``: none)."""
        stop = int(candidate_stop(int(tree.n_children[0]), self.candidates))
        if deadline is None:
            offer(self.arrays, tree, 0, stop, self.model, self.cfg, self.rng, self.scratch)
        else:
            for i in range(stop):
                began = time.perf_counter()
                if began + self.candidate_seconds > deadline:
                    break
                exhausted = offer(self.arrays, tree, i, i + 1, self.model, self.cfg, self.rng, self.scratch)
                self.candidate_seconds = time.perf_counter() - began
                if exhausted:
                    break
        return int(planned_command(self.arrays, int(tree.step[0])))
