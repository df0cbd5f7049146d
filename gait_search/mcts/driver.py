"""The rolling-horizon driver: search from the current state, take the chosen command, search again.

One driver for every cap on legs per command: the tree (:mod:`.tree`) lists or samples its
children, the leaf modes, chance nodes and the incumbent (:mod:`.incumbent`) work at every
``max_legs``. The real step ``t`` consumes :func:`walker.rules.toggle_draw_count` uniforms of the
seed's generator, drawn as :func:`walker.commands.toggle_draws` draws them, so the plan replays
through ``walker simulate --seed``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np

from walker.commands import ToggleStream, toggle_draws
from walker.errors import WalkerInputError
from walker.layout import observation_size
from walker.rules import binomial_table
from gait_search.configs import MCTSConfig
from gait_search.domain import NO_COMMAND, NO_LEGAL_COMMAND, Problem, domain_execute
from gait_search.mcts.incumbent import COMPLETION_WINDOW, UNPLANNED, Incumbent, complete_plan, fortify, shift_plan
from gait_search.mcts.modes import BACKUP_CODES, BACKUP_MAX, FINAL_CODES, LEAF_CODES
from gait_search.mcts.search import Scratch, Settings, choose, choose_arrays, simulate
from gait_search.mcts.tree import (ENUMERATE_MAX_CHILDREN, UNEXPANDED, Tree, command_count, grown, new_tree,
                                   reroot_arrays, slots_per_node)
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng

INCUMBENT_STREAM = 1  # make_rng stream of the incumbent's greedy completions
TIME_BUDGET_CHUNK = 32  # simulations between two looks at the clock in time-budget mode
LEAST_SHARE = 0.25  # of its budget, a time-budget step keeps at least this much while it pays back a debt


def settings_for(problem: Problem, config: MCTSConfig, p_chance: float = 0.0, max_legs: int | None = None) -> Settings:
    """The kernels' :class:`Settings` (typed exactly, so that one compiled kernel serves every run);
    ``max_legs`` overrides the rules' cap (the incumbent's one-leg greedy seed)."""
    rules = problem.rules
    cap = rules.max_legs if max_legs is None else max_legs
    list_all = command_count(problem.n_cirri, cap, rules.allow_empty) <= ENUMERATE_MAX_CHILDREN
    return Settings(int(problem.steps), int(config.depth), float(config.exploration), float(config.gamma),
                    BACKUP_CODES[config.backup] == BACKUP_MAX, int(LEAF_CODES[config.leaf]), int(config.rollout_depth),
                    int(rules.min_attached), bool(rules.no_repeat), int(cap), bool(rules.allow_empty),
                    list_all, float(p_chance))


def scratch_for(problem: Problem, net: tuple) -> Scratch:
    """Work arrays for the kernels on ``problem`` (``net``: the value weights, for its hidden rows)."""
    n = problem.n_cirri
    size = problem.initial_state().shape[0]
    width = slots_per_node(n, problem.rules.max_legs, problem.rules.allow_empty)
    return Scratch(np.empty(size), np.empty(size), np.zeros(n), np.empty(n), np.empty(ENUMERATE_MAX_CHILDREN, np.int64),
                   np.empty(width), binomial_table(n), np.empty(observation_size(n), np.float32),
                   np.empty(observation_size(n) + 1), np.empty(net[3].shape[0]), np.empty(net[3].shape[0]))


class SearchTree:
    """A :class:`Tree` with its node count, growing by doubling, rerooted into a spare buffer."""

    def __init__(self, problem: Problem, capacity: int, s0: np.ndarray, step0: int, previous_command: int):
        self.width = slots_per_node(problem.n_cirri, problem.rules.max_legs, problem.rules.allow_empty)
        self.tree = new_tree(s0, step0, capacity, problem.n_cirri, self.width, previous_command)
        self.n_nodes = 1
        self.spare: Tree | None = None  # second set of arrays that reroot copies into

    @property
    def capacity(self) -> int:
        return self.tree.parent.shape[0]

    def ensure(self, free: int) -> None:
        """Grow (doubling) so that ``free`` more nodes fit."""
        need = self.n_nodes + free
        if need > self.capacity:
            self.tree = grown(self.tree, self.n_nodes, max(need, 2 * self.capacity))

    def child(self, command: int) -> int:
        """The root's child reached by ``command``, or ``UNEXPANDED`` (-1) when the search never tried it."""
        n = int(self.tree.n_children[0])  # (a list: a kernel call would unbox every array of the tree)
        commands = self.tree.commands[0, :n].tolist()
        return int(self.tree.children[0, commands.index(command)]) if command in commands else UNEXPANDED

    def reroot(self, child: int) -> None:
        """Make ``child`` the root, keeping its subtree (copied into the spare buffers, then swapped)."""
        if self.spare is None or self.spare.parent.shape[0] != self.capacity:
            self.spare = Tree(*(np.empty_like(a) for a in self.tree))
            self.queue = np.empty(self.capacity, np.int64)
        self.n_nodes = int(reroot_arrays(*self.tree, child, *self.spare, self.queue))  # (bare arrays: faster)
        self.tree, self.spare = self.spare, self.tree


class StepBudget:
    """``--time-budget``: everything a step does (the incumbent's shift, the simulations, the
    candidates, the real step and the tree's reroot) fits its ``seconds``.

    The step's deadline leaves room for what comes after the candidates (as long as it took at
    the step before); the simulations stop where the candidates, at their last measured cost,
    still fit (but get at least half of the step, and all of it when not one candidate fits in the
    other half), and run in chunks sized to end in time (at most
    :data:`TIME_BUDGET_CHUNK`, at least one simulation a step); the candidates are offered one at
    a time while the next one is expected to end in time. So a walk of T steps searches for at
    most about ``T x seconds`` plus the first plan (one completion window) and, per step, whatever
    one simulation costs beyond the budget (budgets below one simulation, tens of microseconds,
    cannot be kept). A step that overran (the machine was busy elsewhere, a clock check came late)
    leaves a debt that the next steps pay back out of their own budgets (each keeps at least
    :data:`LEAST_SHARE` of it), so the bound holds for the walk, not only on a quiet machine.
    """

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.per_simulation = 0.0  # seconds per simulation, as last measured
        self.tail = 0.0  # seconds from the candidates' end to the step's, at the step before
        self.debt = 0.0  # seconds the steps so far took beyond their budgets (never below 0)

    def begin(self) -> None:
        self.started = time.perf_counter()
        allowance = max(LEAST_SHARE * self.seconds, self.seconds - self.debt)
        self.deadline = self.started + allowance - self.tail

    def search(self, search: SearchTree, simulate_more, candidate_seconds: float, candidates: int) -> None:
        """Grow ``search`` by ``simulate_more(count)`` (returning the new node count) until its share
        ends: all of the step when not even one candidate (``candidate_seconds`` each, as last
        measured) would fit in half of it, else what leaves room for the ``candidates``."""
        half = self.started + 0.5 * (self.deadline - self.started)
        if candidates == 0 or self.deadline - candidate_seconds < half:
            until = self.deadline
        else:
            until = max(half, self.deadline - candidate_seconds * candidates)
        done = 0
        while True:
            now = time.perf_counter()
            room = until - now
            if done and room < self.per_simulation:
                break
            want = 1 if self.per_simulation <= 0 else int(min(TIME_BUDGET_CHUNK, max(1.0, room / self.per_simulation)))
            search.ensure(want)
            before = search.n_nodes
            search.n_nodes = int(simulate_more(want))
            self.per_simulation = (time.perf_counter() - now) / want
            done += want
            if search.n_nodes == before:
                break  # nothing left to expand

    def searched(self) -> None:
        self.candidates_end = time.perf_counter()

    def end(self) -> None:
        now = time.perf_counter()
        self.tail = now - self.candidates_end
        self.debt = max(0.0, self.debt + (now - self.started) - self.seconds)


def value_args(problem: Problem, config: MCTSConfig) -> tuple:
    """``(weights, inv_len, rim)`` for :func:`simulate`: the shipped value network for ``leaf="learned"``
    (:mod:`gait_search.value`), placeholder weights otherwise."""
    from gait_search.value.net import load, n_features, placeholder

    if config.leaf != "learned":
        return tuple(placeholder()), 1.0, 1.0
    net = load()
    if net.mean.shape[0] != n_features(problem.n_cirri):
        raise WalkerInputError(f"leaf learned: the value network was trained for another number of cirri, not "
                               f"{problem.n_cirri}")
    return tuple(net), 1.0 / problem.params.detachment_length, 0.5 * problem.geometry.span


def _load_kernels(problem: Problem, config: MCTSConfig, cfg: Settings, scratch: Scratch, prm, state, rng,
                  values) -> None:
    """Call every kernel once on throw-away copies so that loading compiled code (numba's disk
    cache, or a first compilation) is not counted as search time."""
    search = SearchTree(problem, 8, state, 0, NO_COMMAND)
    search.n_nodes = int(simulate(search.tree, 1, 0, 4, prm, cfg, rng.copy(), scratch, *values))
    choose(search.tree, 0, 0, cfg, rng.copy())
    tree = search.tree
    choose_arrays(tree.children, tree.n_children, tree.commands, tree.visits, tree.reward, tree.value_sum,
                  tree.best_return, 0, 0, cfg.gamma, rng.copy())
    search.child(NO_COMMAND)
    search.reroot(0)
    domain_execute(state.copy(), NO_COMMAND, toggle_draws(problem.params.p_switch, [NO_COMMAND], np.random.default_rng(0))[0],
                   prm)
    plan = np.full(problem.steps, UNPLANNED, np.int64)
    rings = [np.empty((COMPLETION_WINDOW + 1, state.shape[0])), np.empty(COMPLETION_WINDOW + 1)]
    played = np.zeros(1, np.int64)
    value = complete_plan(state, 0, NO_COMMAND, plan, 0, prm, cfg, rng.copy(), scratch, *rings, played)
    if problem.steps > 1:
        shift_plan(1, 1, plan, prm, cfg, rng.copy(), scratch, *rings, played)
    fortify(search.tree, 0, prm, 0, 1, cfg, rng.copy(), scratch, plan, value, plan.copy(), plan.copy(), *rings,
            *(r.copy() for r in rings), played)


def mcts_plan(problem: Problem, config: MCTSConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Rolling-horizon MCTS: plan from the current state, take the first command, plan again.

    ``progress(step, steps)``, if given, is called after every real step. A ``KeyboardInterrupt``
    during the search ends it early; the plan then holds the steps taken so far and
    ``extras["interrupted"] = True``.
    """
    config = config or MCTSConfig()
    prm = problem.kernel_params()
    rng = make_rng(seed)
    world = ToggleStream(problem.params.p_switch, np.random.default_rng(seed))  # simulate_commands' draws
    p_switch = problem.params.p_switch
    chance = config.chance and 0.0 < p_switch < 1.0  # otherwise every outcome is certain: the plain tree
    cfg = settings_for(problem, config, p_switch if chance else 0.0)
    final_mode = FINAL_CODES[config.final]
    chunk = config.simulations if config.time_budget is None else TIME_BUDGET_CHUNK
    budget = None if config.time_budget is None else StepBudget(config.time_budget)
    state = problem.initial_state()
    values = value_args(problem, config)
    scratch = scratch_for(problem, values[0])
    search = SearchTree(problem, max(256, 2 * chunk + 1), state, 0, problem.previous_command)
    commands: list[int] = []
    root_visits: list[int] = []
    interrupted = False
    _load_kernels(problem, config, cfg, scratch, prm, state, rng, values)
    reuse = config.reuse and not chance  # a chance tree is rebuilt every step: the real outcome picks a subtree
    t_start = time.perf_counter()
    incumbent = None
    if config.plan_completion == "greedy":
        one_leg = None if problem.rules.max_legs == 1 else settings_for(problem, config, max_legs=1)
        incumbent = Incumbent(problem, config.candidates, cfg, one_leg, scratch, state,
                              make_rng(seed, INCUMBENT_STREAM))
    # the fortified search and chance nodes plan for the likely outcome (commands succeed), like the closed-loop beam
    tree_prm = problem.reliable_kernel_params() if incumbent is not None or chance else prm
    try:
        for t in range(problem.steps):
            if budget is not None:
                budget.begin()
            previous = commands[-1] if commands else problem.previous_command
            if incumbent is not None:
                incumbent.reevaluate(state, t, previous)
            if budget is None:
                search.ensure(config.simulations)
                search.n_nodes = int(simulate(search.tree, search.n_nodes, 0, config.simulations, tree_prm, cfg, rng,
                                              scratch, *values))
            else:
                budget.search(search, lambda want: simulate(search.tree, search.n_nodes, 0, want, tree_prm, cfg, rng,
                                                            scratch, *values),
                              0.0 if incumbent is None else incumbent.candidate_seconds,
                              0 if incumbent is None else max(config.candidates, 1))
            tree = search.tree
            command = NO_LEGAL_COMMAND
            if incumbent is not None:
                command = incumbent.offer(tree, None if budget is None else budget.deadline)
            if budget is not None:
                budget.searched()
            if command == NO_LEGAL_COMMAND:
                if chance:
                    command = int(choose(tree, 0, final_mode, cfg, rng))
                else:  # (the same choice, on bare arrays: a Tree argument costs microseconds a call)
                    command = int(choose_arrays(tree.children, tree.n_children, tree.commands, tree.visits, tree.reward,
                                                tree.value_sum, tree.best_return, 0, final_mode, cfg.gamma, rng))
            if command == NO_LEGAL_COMMAND:
                break  # no legal command: execute() reports it
            root_visits.append(int(tree.visits[0]))
            # the real step (its toggles may fail when p_switch < 1)
            domain_execute(state, command, world.take(command), prm)
            commands.append(command)
            child = search.child(command)
            if reuse and child >= 0 and np.array_equal(tree.states[child], state):
                search.reroot(child)
            else:
                search = SearchTree(problem, search.capacity, state, t + 1, command)
            if progress is not None:
                progress(t + 1, problem.steps)
            if budget is not None:
                budget.end()
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - t_start
    extras = {"root_visits": root_visits, "interrupted": interrupted}
    if incumbent is not None:
        extras["plan_improvements"] = incumbent.improvements  # searches whose candidate beat the incumbent
    return execute(problem, "mcts", asdict(config), commands, seed, elapsed, extras)
