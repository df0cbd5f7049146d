"""Depth-limited Monte Carlo tree search with a rolling horizon, on snapshot-holding array trees.

The tree
--------
A tree of capacity M for an N-cirrus walker with state size S lives in four arrays:

=============  ============  ===================================================================
array          shape         content
=============  ============  ===================================================================
``node_int``   (M, 6) int64  ``PARENT, ACTION`` (0-based leg into the node), ``STEP`` (commands
                             executed since the episode start), ``VISITS``, ``N_LEGAL``, ``N_OPEN``
                             (legal children not yet expanded)
``node_val``   (M, 3) f64    ``REWARD`` (x-gain of the step into the node), ``WSUM`` (sum of the
                             returns backed up *from* the node) and ``BEST`` (the largest such
                             return); both are root-independent, so a reused subtree keeps exact
                             statistics
``states``     (M, S) f64    the physical state at the node (a snapshot; scoring never replays)
``children``   (M, N) int64  child index, ``UNEXPANDED`` (legal, not yet tried) or ``ILLEGAL``
=============  ============  ===================================================================

Invariants: node 0 of a fresh tree is the root; ``children[p, k] = c`` implies
``node_int[c, PARENT] = p`` and ``node_int[c, ACTION] = k``; ``VISITS`` of a node equals the
number of simulations that passed through it; the gait rules enter only through the
``ILLEGAL`` entries (an action mask, never a penalty).

One simulation: descend from the root by UCB1 on min-max-normalised Q among siblings
(``Q(p, c) = REWARD[c] + gamma * V[c]`` with ``V = WSUM / VISITS`` for the ``mean`` backup or
``V = BEST`` for the ``max`` backup), expanding a random untried legal child
as soon as a node has one; stop at the depth limit or the horizon; evaluate the leaf
(``zero``, ``committed``: the displacement already fixed by the forces in place, or ``rollout``:
random legal commands, then the committed part); back the return up. Every tie (selection,
expansion order, final choice) is broken at random from the seed.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from walker.errors import WalkerInputError
from walker.physics import step_inplace
from gait_search.domain import Problem, domain_committed, domain_legal, domain_step
from gait_search.options import BACKUPS, FINAL_CHOICES, LEAF_MODES
from gait_search.plan import Plan, execute, world_draws
from gait_search.rng import make_rng, randint, uniform

PARENT, ACTION, STEP, VISITS, N_LEGAL, N_OPEN = range(6)
REWARD, WSUM, BEST = range(3)
UNEXPANDED, ILLEGAL = -1, -2


@dataclass(frozen=True)
class MCTSConfig:
    """Settings of the rolling-horizon MCTS. The defaults were chosen by sweeps on the default layout
    at the study's budget (depth 4, 100 simulations per step); see the README.

    Attributes:
        depth: search depth below the current state (commands looked ahead).
        simulations: simulations per real step (ignored when ``time_budget`` is set).
        time_budget: seconds of search per real step instead of a simulation count.
        exploration: UCB1 constant on sibling-normalised values (so it is free of the reward
            scale); large values make the search nearly breadth-first, which suits this
            deterministic, deceptive objective.
        gamma: discount of future rewards inside the tree.
        leaf: leaf evaluation: ``zero`` (the study's), ``committed`` (the displacement the forces in
            place will still produce: exact, as a command acts two steps later), ``rollout``
            (``rollout_depth`` random legal commands, then the committed part) or ``greedy`` (the
            lag-aware greedy policy down to the depth limit plus ``rollout_depth`` steps: every
            leaf valued over the same span; slower, the strongest).
        rollout_depth: see ``leaf``.
        final: how the command is chosen at the root: most ``visits``, best mean ``value``, or
            ``best`` return seen below it.
        backup: what a node's value is: the ``mean`` of the returns through it (classic UCT) or
            their ``max`` (suits a deterministic model: a good path is not averaged away).
        reuse: keep the subtree below the command taken.
    """

    depth: int = 4
    simulations: int = 100
    time_budget: float | None = None
    exploration: float = 4.0
    gamma: float = 1.0
    leaf: str = "committed"
    rollout_depth: int = 4
    final: str = "best"
    backup: str = "max"
    reuse: bool = True

    def __post_init__(self) -> None:
        if self.depth < 1:
            raise WalkerInputError(f"depth must be >= 1, not {self.depth}")
        if self.time_budget is None and self.simulations < 1:
            raise WalkerInputError(f"simulations must be >= 1, not {self.simulations}")
        if self.time_budget is not None and not self.time_budget > 0:
            raise WalkerInputError(f"time budget must be > 0 seconds, not {self.time_budget}")
        if self.exploration < 0:
            raise WalkerInputError(f"exploration must be >= 0, not {self.exploration}")
        if not 0 < self.gamma <= 1:
            raise WalkerInputError(f"gamma must lie in (0, 1], not {self.gamma}")
        if self.leaf not in LEAF_MODES:
            raise WalkerInputError(f"leaf evaluation must be one of {', '.join(LEAF_MODES)}, not {self.leaf!r}")
        if self.final not in FINAL_CHOICES:
            raise WalkerInputError(f"final choice must be one of {', '.join(FINAL_CHOICES)}, not {self.final!r}")
        if self.backup not in BACKUPS:
            raise WalkerInputError(f"backup must be one of {', '.join(BACKUPS)}, not {self.backup!r}")
        if self.rollout_depth < 0:
            raise WalkerInputError(f"rollout depth must be >= 0, not {self.rollout_depth}")


# ---------------------------------------------------------------------------------------------
# kernels

@njit(cache=True)
def _init_node(node_int, node_val, states, children, idx, parent, action, step, reward,
               min_attached, no_repeat, mask):
    node_int[idx, PARENT] = parent
    node_int[idx, ACTION] = action
    node_int[idx, STEP] = step
    node_int[idx, VISITS] = 0
    node_val[idx, REWARD] = reward
    node_val[idx, WSUM] = 0.0
    node_val[idx, BEST] = -np.inf
    n_legal = domain_legal(states[idx], action, min_attached, no_repeat, mask)
    for k in range(children.shape[1]):
        children[idx, k] = UNEXPANDED if mask[k] else ILLEGAL
    node_int[idx, N_LEGAL] = n_legal
    node_int[idx, N_OPEN] = n_legal


@njit(cache=True)
def new_tree(s0, step0, capacity, n, min_attached, no_repeat, previous_leg):
    """A tree holding only a root at state ``s0`` after ``step0`` commands."""
    node_int = np.zeros((capacity, 6), np.int64)
    node_val = np.zeros((capacity, 3))
    states = np.empty((capacity, s0.shape[0]))
    children = np.empty((capacity, n), np.int64)
    states[0] = s0
    _init_node(node_int, node_val, states, children, 0, -1, previous_leg, step0, 0.0,
               min_attached, no_repeat, np.zeros(n, np.bool_))
    return node_int, node_val, states, children


@njit(cache=True, inline="always")
def _q(node_int, node_val, c, gamma, use_max):
    """Value of moving to child ``c``: its reward plus the mean (or best) return backed up from it."""
    if use_max:
        return node_val[c, REWARD] + gamma * node_val[c, BEST]
    return node_val[c, REWARD] + gamma * node_val[c, WSUM] / node_int[c, VISITS]


@njit(cache=True, inline="always")
def _offer(score, item, best, chosen, ties, rng):
    """One step of a running argmax that breaks ties uniformly at random (reservoir sampling).

    Returns the new ``(best, chosen, ties)``; start from ``(-inf, -1, 0)``.
    """
    if score > best:
        return score, item, 1
    if score == best:
        ties += 1
        if randint(rng, ties) == 0:
            return best, item, ties
    return best, chosen, ties


@njit(cache=True)
def _select(node_int, node_val, children, p, exploration, gamma, use_max, rng):
    """UCB1 child of fully expanded node ``p`` on sibling-normalised Q; ties broken at random."""
    n = children.shape[1]
    qmin = np.inf
    qmax = -np.inf
    for k in range(n):
        c = children[p, k]
        if c >= 0:
            q = _q(node_int, node_val, c, gamma, use_max)
            qmin = min(qmin, q)
            qmax = max(qmax, q)
    scale = qmax - qmin
    log_n = math.log(node_int[p, VISITS])
    best = -np.inf
    chosen = -1
    ties = 0
    for k in range(n):
        c = children[p, k]
        if c < 0:
            continue
        q = _q(node_int, node_val, c, gamma, use_max)
        score = ((q - qmin) / scale if scale > 0 else 0.5) + exploration * math.sqrt(log_n / node_int[c, VISITS])
        best, chosen, ties = _offer(score, c, best, chosen, ties, rng)
    return chosen


@njit(cache=True)
def _rollout_value(s, prm, step, horizon, rollout_depth, previous_leg, min_attached, no_repeat, gamma, rng,
                   scratch, mask):
    """Random legal commands for ``rollout_depth`` steps (within the horizon), then the committed gain."""
    scratch[:] = s
    value = 0.0
    discount = 1.0
    prev = previous_leg
    n = mask.shape[0]
    steps = min(rollout_depth, horizon - step)
    for _ in range(steps):
        n_legal = domain_legal(scratch, prev, min_attached, no_repeat, mask)
        if n_legal == 0:
            return value
        pick = randint(rng, n_legal)
        leg = -1
        for k in range(n):
            if mask[k]:
                if pick == 0:
                    leg = k
                    break
                pick -= 1
        value += discount * domain_step(scratch, leg, prm, rng)
        discount *= gamma
        prev = leg
        step += 1
    return value + discount * domain_committed(scratch, prm, horizon - step)


@njit(cache=True)
def _greedy_value(s, prm, step, limit, horizon, previous_leg, min_attached, no_repeat, gamma, rng, scratch, trial,
                  mask):
    """Follow the lagged-greedy policy from ``s`` down to the depth ``limit``, then add the committed gain.

    Every leaf is thereby valued over the same number of future steps, so leaves reached at
    different depths compare fairly.
    """
    scratch[:] = s
    value = 0.0
    discount = 1.0
    prev = previous_leg
    n = mask.shape[0]
    while step < limit:
        if domain_legal(scratch, prev, min_attached, no_repeat, mask) == 0:
            return value
        best = -np.inf
        best_leg = -1
        ties = 0
        for k in range(n):
            if not mask[k]:
                continue
            trial[:] = scratch
            score = domain_step(trial, k, prm, rng) + domain_committed(trial, prm, min(2, horizon - step - 1))
            best, best_leg, ties = _offer(score, k, best, best_leg, ties, rng)
        value += discount * domain_step(scratch, best_leg, prm, rng)
        discount *= gamma
        prev = best_leg
        step += 1
    return value + discount * domain_committed(scratch, prm, horizon - step)


@njit(cache=True)
def run_simulations(node_int, node_val, states, children, n_nodes, root, n_sims, prm, horizon, depth,
                    exploration, gamma, use_max, leaf_mode, rollout_depth, min_attached, no_repeat, rng):
    """Run up to ``n_sims`` simulations from ``root``; returns the new node count.

    Stops early when the tree is full (a simulation adds at most one node). ``leaf_mode``: 0 zero,
    1 committed, 2 rollout.
    """
    n = children.shape[1]
    mask = np.zeros(n, np.bool_)
    scratch = np.empty(states.shape[1])
    trial = np.empty(states.shape[1])
    capacity = node_int.shape[0]
    limit = min(node_int[root, STEP] + depth, horizon)
    for _ in range(n_sims):
        if n_nodes >= capacity:
            break
        node = root
        while True:
            step = node_int[node, STEP]
            if step >= limit or node_int[node, N_LEGAL] == 0:
                break
            if node_int[node, N_OPEN] > 0:
                pick = randint(rng, node_int[node, N_OPEN])
                leg = -1
                for k in range(n):
                    if children[node, k] == UNEXPANDED:
                        if pick == 0:
                            leg = k
                            break
                        pick -= 1
                child = n_nodes
                n_nodes += 1
                states[child] = states[node]
                reward = domain_step(states[child], leg, prm, rng)
                _init_node(node_int, node_val, states, children, child, node, leg, step + 1, reward,
                           min_attached, no_repeat, mask)
                children[node, leg] = child
                node_int[node, N_OPEN] -= 1
                node = child
                break  # the new child is the leaf of this simulation
            node = _select(node_int, node_val, children, node, exploration, gamma, use_max, rng)
        step = node_int[node, STEP]
        value = 0.0
        if leaf_mode == 1:
            value = domain_committed(states[node], prm, horizon - step)
        elif leaf_mode == 2:
            value = _rollout_value(states[node], prm, step, horizon, rollout_depth, node_int[node, ACTION],
                                   min_attached, no_repeat, gamma, rng, scratch, mask)
        elif leaf_mode == 3:
            value = _greedy_value(states[node], prm, step, min(limit + rollout_depth, horizon), horizon, node_int[node, ACTION], min_attached,
                                  no_repeat, gamma, rng, scratch, trial, mask)
        # back up: WSUM holds returns from the node onward
        while True:
            node_int[node, VISITS] += 1
            node_val[node, WSUM] += value
            node_val[node, BEST] = max(node_val[node, BEST], value)
            if node == root:
                break
            value = node_val[node, REWARD] + gamma * value
            node = node_int[node, PARENT]
    return n_nodes


@njit(cache=True)
def choose(node_int, node_val, children, root, final_mode, gamma, rng):
    """The root's command: 0 most visits, 1 best mean value, 2 best path; ties at random. -1 if none."""
    best = -np.inf
    chosen = -1
    ties = 0
    for k in range(children.shape[1]):
        c = children[root, k]
        if c < 0 or node_int[c, VISITS] == 0:
            continue
        if final_mode == 0:
            score = float(node_int[c, VISITS])
        else:
            score = _q(node_int, node_val, c, gamma, final_mode == 2)
        best, chosen, ties = _offer(score, k, best, chosen, ties, rng)
    return chosen


@njit(cache=True)
def reroot(node_int, node_val, states, children, new_root, out_int, out_val, out_states, out_children):
    """Copy the subtree below ``new_root`` into the ``out_*`` arrays (breadth first, new root = 0).

    Statistics are copied unchanged: ``WSUM`` is measured from each node onward, so it is exactly
    what a search rooted at ``new_root`` would have accumulated from the same simulations.
    Returns the number of nodes copied.
    """
    n = children.shape[1]
    queue = np.empty(node_int.shape[0], np.int64)
    queue[0] = new_root
    head = 0
    tail = 1
    while head < tail:
        old = queue[head]
        out_int[head] = node_int[old]
        out_val[head] = node_val[old]
        out_states[head] = states[old]
        for k in range(n):
            c = children[old, k]
            if c >= 0:
                out_children[head, k] = tail
                queue[tail] = c
                tail += 1
            else:
                out_children[head, k] = c
        head += 1
    # fix parent links in the copy
    out_int[0, PARENT] = -1
    for i in range(tail):
        for k in range(n):
            c = out_children[i, k]
            if c >= 0:
                out_int[c, PARENT] = i
    return tail


# ---------------------------------------------------------------------------------------------
# Python driver

class _Tree:
    """Double-buffered array tree with a node count (the kernels do the work)."""

    def __init__(self, problem: Problem, capacity: int, s0: np.ndarray, step0: int, previous_leg: int):
        self.problem = problem
        self.rules = problem.rules
        self.n = problem.n_cirri
        self.arrays = new_tree(s0, step0, capacity, self.n, self.rules.min_attached, self.rules.no_repeat,
                               previous_leg)
        self.n_nodes = 1
        self.spare = None  # second set of arrays that reroot copies into

    @property
    def capacity(self) -> int:
        return self.arrays[0].shape[0]

    def ensure(self, free: int) -> None:
        """Grow (doubling) so that ``free`` more nodes fit."""
        need = self.n_nodes + free
        if need <= self.capacity:
            return
        cap = max(need, 2 * self.capacity)
        grown = []
        for a in self.arrays:
            b = np.empty((cap,) + a.shape[1:], a.dtype)
            b[: self.n_nodes] = a[: self.n_nodes]
            grown.append(b)
        self.arrays = tuple(grown)

    def reroot(self, child: int) -> None:
        """Make ``child`` the root, keeping its subtree (copied into the spare buffers, then swapped)."""
        if self.spare is None or self.spare[0].shape[0] != self.capacity:
            self.spare = tuple(np.empty_like(a) for a in self.arrays)
        self.n_nodes = int(reroot(*self.arrays, child, *self.spare))
        self.arrays, self.spare = self.spare, self.arrays


def _load_kernels(tree: _Tree, prm, config: MCTSConfig, rules, rng) -> None:
    """Call every kernel once on a throw-away copy so that loading compiled code (numba's disk
    cache, or a first compilation) is not counted as search time."""
    arrays = tuple(a.copy() for a in tree.arrays)
    run_simulations(*arrays, 1, 0, 0, prm, 1, 1, 1.0, 1.0, True, 0, 0, rules.min_attached, rules.no_repeat,
                    rng.copy())
    choose(arrays[0], arrays[1], arrays[3], 0, 0, 1.0, rng.copy())
    reroot(*arrays, 0, *(a.copy() for a in arrays))
    step_inplace(arrays[2][0], -1, 0.0, prm)


def mcts_plan(problem: Problem, config: MCTSConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Rolling-horizon MCTS: plan from the current state, take the first command, plan again.

    ``progress(step, steps)``, if given, is called after every real step. A ``KeyboardInterrupt``
    during the search ends it early; the plan then holds the steps taken so far and
    ``extras["interrupted"] = True``.
    """
    config = config or MCTSConfig()
    rules = problem.rules
    prm = problem.kernel_params()
    rng = make_rng(seed)
    draws = world_draws(problem, seed)
    leaf_mode = LEAF_MODES.index(config.leaf)
    final_mode = FINAL_CHOICES.index(config.final)
    chunk = config.simulations if config.time_budget is None else 32
    state = problem.initial_state()
    tree = _Tree(problem, max(256, 2 * chunk + 1), state, 0, -1)
    legs: list[int] = []
    root_visits: list[int] = []
    interrupted = False
    _load_kernels(tree, prm, config, rules, rng)
    t_start = time.perf_counter()
    try:
        for t in range(problem.steps):
            step_start = time.perf_counter()
            done = 0
            while True:
                want = chunk if config.time_budget is not None else config.simulations - done
                tree.ensure(want)
                before = tree.n_nodes
                tree.n_nodes = int(run_simulations(*tree.arrays, tree.n_nodes, 0, want, prm, problem.steps,
                                                   config.depth, config.exploration, config.gamma,
                                                   config.backup == "max", leaf_mode,
                                                   config.rollout_depth, rules.min_attached, rules.no_repeat, rng))
                done += want
                if config.time_budget is None:
                    if done >= config.simulations:
                        break
                elif time.perf_counter() - step_start >= config.time_budget or tree.n_nodes == before:
                    break
            node_int, node_val, _, children = tree.arrays
            leg = int(choose(node_int, node_val, children, 0, final_mode, config.gamma, rng))
            if leg < 0:
                break  # no legal command: execute() reports it
            root_visits.append(int(node_int[0, VISITS]))
            # the real step (its toggle may fail when p_switch < 1)
            step_inplace(state, leg, draws[t], prm)
            legs.append(leg + 1)
            child = int(children[0, leg])
            if config.reuse and np.array_equal(tree.arrays[2][child], state):
                tree.reroot(child)
            else:
                tree = _Tree(problem, tree.capacity, state, t + 1, leg)
            if progress is not None:
                progress(t + 1, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - t_start
    settings = asdict(config)
    extras = {"root_visits": root_visits, "interrupted": interrupted}
    if interrupted:
        problem = Problem(problem.geometry, problem.params, problem.rules, len(legs))
    return execute(problem, "mcts", settings, legs, seed, elapsed, extras)
