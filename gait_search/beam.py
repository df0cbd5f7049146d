"""Beam search over gait sequences (the optimality yardstick) and the greedy planner (width 1).

At every step each of the ``width`` kept sequences is extended by each of its children
(:mod:`gait_search.children`: every legal command while the legal set is small, sampled ones past
:data:`walker.rules.ENUMERATE_MAX_COMMANDS`; with one leg per step, the legal legs in leg order),
all children are scored at once (stepped in parallel and dropped: only the survivors are stepped
again) and the ``width`` best survive. Children are ranked by ``x(t+1)`` plus the displacement that
is already committed (``lookahead = LAG``: the next two steps, which no command can change, clipped
to the horizon), i.e. by the exact position ``LAG`` steps ahead; at the horizon the ranking is
``x(T)`` itself, the objective. Ties are broken at random from the seed (a random permutation of
all children, then a stable sort: the plan does not depend on the thread count), or with
``random_ties=False`` by the first child in the order above (parent first, then the lowest legs,
like Python's ``max``). More than :data:`STRAIGHT_ON_AFTER` steps from the end a child's score also
values its heading (:func:`heading_weight`): over thousands of steps a cycle that turns the cell a
little walks in a circle, which the position two steps ahead cannot show.

When commands may fail (``p_switch < 1``) both run closed loop: they plan as if every command
succeeds, execute with the world's toggle draws, and re-plan from the real state whenever an
outcome differs from the plan. With ``p_switch = 1`` nothing ever differs: one search. A re-plan
looks at most :data:`gait_search.closed_loop.REPLAN_WINDOW` commands ahead (the rest of the horizon
when it is shorter), so a long unreliable walk costs time linear in its length.

Greedy is beam search of width 1. With ``lookahead=0`` it ranks by the immediate reward, which no
command can change (a command moves the cell ``LAG`` steps later), so every choice is a tie: that
is the study's one-step greedy planner (0.09 in 20 steps with lowest-leg ties).

Settings: :class:`gait_search.configs.BeamConfig` and :class:`gait_search.configs.GreedyConfig`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np
from numba import njit

from walker.layout import CX
from walker.rules import binomial_table
from gait_search.children import (children_into, launch_threads, max_children, sampling_children, scratch_states,
                                  score_children)
from gait_search.closed_loop import closed_loop, executors, replan_problem
from gait_search.configs import BeamConfig, GreedyConfig
from gait_search.domain import LAG, Problem, domain_execute, domain_n_legs
from gait_search.plan import Plan, execute, steps_per_call, warm_up
from gait_search.rng import make_rng, randint

# past this many steps before the end, a child's score also values its heading (heading_weight): a
# long walk's x is decided by where the cell points, which the committed steps cannot see
STRAIGHT_ON_AFTER = 100

@njit(cache=True)
def _grown(a, need):
    """``a``, or a copy at least twice as long when it holds fewer than ``need`` entries."""
    if need <= a.shape[0]:
        return a
    out = np.empty(max(need, 2 * a.shape[0]), a.dtype)
    out[:a.shape[0]] = a
    return out


@njit(cache=True)
def _keep_best(pool_score, pool_pos, m, width):
    """Sort the ``m`` pool entries by (score descending, position ascending) and keep ``width``.
    Entries equal in score are already in position order (later entries come later), so a stable
    sort by score is enough; returns the count kept."""
    order = np.argsort(-pool_score[:m], kind="mergesort")
    kept = min(m, width)
    sel = order[:kept]
    pool_score[:kept], pool_pos[:kept] = pool_score[sel].copy(), pool_pos[sel].copy()
    return kept


@njit(cache=True)
def _best_first(scores, perm, width):
    """``perm[i]`` for the ``width`` best positions ``i`` by ``scores[perm[i]]``, best first, equal
    scores in position order: the first ``width`` of a stable sort of ``scores[perm]`` by descending
    score. A pool of the best (at most 2 ``width``) is kept while the children are read once, so
    millions of children cost one pass, not a sort or a copy of them all."""
    # (counters start as int64, not a literal 0: numba compiles a callee once more for each literal argument)
    m, full, threshold = np.int64(0), False, -np.inf
    pool_score, pool_pos = np.empty(2 * width + 1), np.empty(2 * width + 1, np.int64)
    for i in range(scores.shape[0]):
        v = scores[perm[i]]
        if full and not v > threshold:  # no better than the width-th so far, and later: out
            continue
        pool_score[m], pool_pos[m] = v, i
        m += 1
        if m > 2 * width:
            m = _keep_best(pool_score, pool_pos, m, width)
            full, threshold = True, pool_score[m - 1]
    m = _keep_best(pool_score, pool_pos, m, width)
    return perm[pool_pos[:m]]


@njit(cache=True)
def _beam_step(states, prev, n_beams, horizon, heading, random_ties, prm, min_attached, no_repeat, max_legs, allow_empty,
               n_random, binom, rng, scratch, child_cmd, child_score, next_states, parent_out, command_out,
               cand_parent, cand_cmd, scores, perm):
    """One step of :func:`beam_steps`: extend the ``n_beams`` rows of ``states`` (``prev``: their last
    commands) by every child; keep the ``width`` best (``width`` = rows of ``states``), best first.
    Returns the new beam count (0 when no command is legal) and the candidate buffers, grown when
    too short. ``parent_out`` and ``command_out`` (W,) record where each survivor came from."""
    width = states.shape[0]
    most = child_cmd.shape[0]  # the most children of one state
    nc = np.int64(0)
    for b in range(n_beams):
        cand_cmd = _grown(cand_cmd, nc + most)  # the children are listed in place
        count = children_into(states[b], prev[b], min_attached, no_repeat, max_legs, allow_empty, n_random, binom,
                              rng, prm, horizon, scratch, cand_cmd[nc:], child_score)
        cand_parent = _grown(cand_parent, nc + count)
        cand_parent[nc:nc + count] = b
        nc += count
    if nc == 0:
        return 0, cand_parent, cand_cmd, scores, perm
    scores, perm = _grown(scores, nc), _grown(perm, nc)
    score_children(states, cand_parent, cand_cmd, nc, prm, horizon, heading, scratch, scores)
    for i in range(nc):
        perm[i] = i
    if random_ties:  # a random permutation before a stable sort breaks ties at random
        for i in range(nc - 1, 0, -1):
            j = randint(rng, i + 1)
            perm[i], perm[j] = perm[j], perm[i]
    order = _best_first(scores[:nc], perm[:nc], width)
    kept = order.shape[0]
    certain = np.zeros(domain_n_legs(states[0]))  # the search model: every toggle succeeds
    for j in range(kept):
        c = order[j]
        next_states[j] = states[cand_parent[c]]
        domain_execute(next_states[j], cand_cmd[c], certain, prm)
        parent_out[j], command_out[j] = cand_parent[c], cand_cmd[c]
    states[:kept] = next_states[:kept]
    prev[:kept] = command_out[:kept]
    return kept, cand_parent, cand_cmd, scores, perm


@njit(cache=True, inline="always")
def heading_weight(best, x_start, t_start, t, steps):
    """What the heading is worth to a child at step ``t`` of a walk of ``steps`` (:func:`score_children`
    adds this times its heading's cosine): the steps beyond the next :data:`STRAIGHT_ON_AFTER`,
    walked at the best beam's speed so far (``best``: its state; the search started at
    ``x_start`` after ``t_start`` commands). 0 within that many steps of the end, so walks of
    up to that many steps are ranked by their x alone."""
    beyond = steps - (t + 1) - STRAIGHT_ON_AFTER
    if beyond <= 0 or t <= t_start:
        return 0.0
    return beyond * max(0.0, best[CX] - x_start) / (t - t_start)


@njit(cache=True)
def beam_steps(states, prev, n_beams, t_from, t_to, steps, walk_steps, lookahead, random_ties, prm, min_attached,
               no_repeat, max_legs, allow_empty, n_random, binom, rng, scratch, child_cmd, child_score, next_states,
               parents, commands, cand_parent, cand_cmd, scores, perm, x_start, t_start):
    """Steps ``t_from .. t_to - 1`` of a beam over a horizon of ``steps``: at each, every kept row of
    ``states`` (``prev``: their last commands) is extended by each of its children, and the
    ``width`` best (``width`` = rows of ``states``) are kept, best first; ``parents[t]`` and
    ``commands[t]`` (W,) record where each survivor came from. Children are ranked by x one step on
    plus the committed gain of ``min(lookahead, steps - t - 1)`` more steps, and by their heading
    (:func:`heading_weight`) as far as the whole walk, of ``walk_steps``, goes on (a closed loop's
    re-plan window ends before the walk does).

    Several steps per call, because calling a kernel with this many arguments costs about as much
    as a greedy step. Returns (the beam count, the steps done: ``t_to``, or the step where no
    command was legal, and the candidate buffers, grown when too short; the caller keeps them for
    the next call, so that millions of children do not cost fresh memory every step)."""
    for t in range(t_from, t_to):
        horizon = max(0, min(lookahead, steps - t - 1))
        kept, cand_parent, cand_cmd, scores, perm = _beam_step(
            states, prev, n_beams, horizon, heading_weight(states[0], x_start, t_start, t, walk_steps), random_ties, prm,
            min_attached, no_repeat, max_legs, allow_empty,
            n_random, binom, rng, scratch, child_cmd, child_score, next_states, parents[t], commands[t], cand_parent,
            cand_cmd, scores, perm)
        if kept == 0:
            return n_beams, t, cand_parent, cand_cmd, scores, perm
        n_beams = kept
    return n_beams, t_to, cand_parent, cand_cmd, scores, perm


def _best_sequence(choices, parents, t0: int, done: int) -> np.ndarray:
    """The commands of steps ``t0 .. done - 1`` that lead to the best survivor (row 0: they are sorted)."""
    seq = np.empty(done - t0, np.int64)
    b = 0
    for t in range(done - 1, t0 - 1, -1):
        seq[t - t0] = choices[t, b]
        b = parents[t, b]
    return seq


def _search(problem: Problem, width: int, lookahead: int, random_ties: bool, rng, progress=None, start=None,
            walk_steps=None):
    """Run the beam; returns (commands, interrupted). Ctrl-C keeps the best partial sequence.

    ``start = (state, previous command, commands done, kernel params)`` searches the rest of the
    horizon from there (the closed loop's re-plans); by default, the whole horizon from the start.
    ``walk_steps``: the whole walk's horizon, when ``problem`` is a re-plan window of it (the
    heading is valued as far as the walk goes on, not the window).
    """
    n, rules = problem.n_cirri, problem.rules
    s0, prev0, t0, prm = start or (problem.initial_state(), problem.previous_command, 0, problem.kernel_params())
    size = s0.shape[0]
    states, next_states = np.empty((width, size)), np.empty((width, size))
    states[0] = s0
    prev = np.full(width, prev0, np.int64)
    children = max_children(n, rules.max_legs)
    child_cmd, child_score = np.empty(children, np.int64), np.empty(children)
    binom, scratch = binomial_table(n), scratch_states(size)
    n_random = sampling_children(n, rules.max_legs)  # None: the children are always all listed
    cand_parent, cand_cmd = np.empty(children, np.int64), np.empty(children, np.int64)
    cand_score, perm = np.empty(children), np.empty(children, np.int64)
    parents = np.zeros((problem.steps, width), np.int64)
    commands = np.zeros((problem.steps, width), np.int64)
    n_beams, done, interrupted = 1, t0, False
    chunk = 1  # steps per kernel call (steps_per_call)
    launch_threads()  # the beam kernels call score_children's parallel loop
    try:
        while done < problem.steps:
            started = time.perf_counter()
            n_beams, reached, cand_parent, cand_cmd, cand_score, perm = beam_steps(
                states, prev, n_beams, done, min(problem.steps, done + chunk), problem.steps,
                problem.steps if walk_steps is None else walk_steps, lookahead, random_ties,
                prm, *rules.kernel_args, n_random, binom, rng, scratch, child_cmd, child_score, next_states,
                parents, commands, cand_parent, cand_cmd, cand_score, perm, s0[CX], t0)
            stuck = reached < min(problem.steps, done + chunk)
            chunk, done = steps_per_call(reached - done, time.perf_counter() - started), reached
            if progress is not None:
                progress(done, problem.steps)
            if stuck:
                break
    except KeyboardInterrupt:
        interrupted = True
    return _best_sequence(commands, parents, t0, done), interrupted


def _plan(problem, name, settings, width, lookahead, random_ties, seed, progress) -> Plan:
    rng = make_rng(seed)
    warm_up(_search, replace(problem, steps=1), 1, lookahead, random_ties, rng)  # kernels loaded, not timed
    t0 = time.perf_counter()
    extras = {}
    if problem.params.p_switch >= 1.0:  # a deterministic walker: the plan is what happens
        commands, interrupted = _search(problem, width, lookahead, random_ties, rng, progress)
    else:  # the world's draws are walker.commands.toggle_draws': `walker simulate --seed` replays the run
        model, execute_planned, execute_real = executors(problem, seed)
        commands, interrupted, extras["replans"] = closed_loop(
            problem, lambda state, prev, t: _search(replan_problem(problem, t), width, lookahead, random_ties, rng,
                                                    None, (state, prev, t, model), problem.steps),
            execute_planned, execute_real, progress)
    elapsed = time.perf_counter() - t0
    return execute(problem, name, settings, commands, seed, elapsed, {"interrupted": interrupted, **extras})


def beam_plan(problem: Problem, config: BeamConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Beam search of ``config.width`` over ``problem.steps`` commands (see module docstring)."""
    config = config or BeamConfig()
    width = config.resolved_width(problem.rules)
    return _plan(problem, "beam", {"width": width}, width, LAG, True, seed, progress)


def beam_search(problem: Problem, width: int = 1000, seed: int | None = 0, progress=None) -> Plan:
    """:func:`beam_plan` with the width as an argument (the notebooks' and benchmarks' spelling)."""
    return beam_plan(problem, BeamConfig(width=width), seed, progress)


def greedy_plan(problem: Problem, config: GreedyConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """One-step greedy: the command whose own effect is best.

    ``score="lagged"`` ranks a command by the displacement it causes (x ``LAG`` steps ahead,
    exactly known); ``"immediate"`` by the reward of the step itself (the study's planner; it
    cannot see any command's effect). ``ties``: ``random`` (from the seed) or ``lowest`` legs.
    """
    config = config or GreedyConfig()
    return _plan(problem, "greedy", asdict(config), 1, LAG if config.score == "lagged" else 0,
                 config.ties == "random", seed, progress)
