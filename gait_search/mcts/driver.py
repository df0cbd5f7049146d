"""The rolling-horizon driver: search from the current state, take the chosen command, search again.

One driver for every cap on legs per command: the tree (:mod:`.tree`) lists or samples its
children, the leaf modes, chance nodes and the incumbent (:mod:`.incumbent`) work at every
``max_legs``. A real step is a few kernels (:mod:`.walk`); searches of a fixed size run many real
steps per kernel call, time budgets one part at a time with the clock between. The real step
``t`` consumes :func:`walker.rules.toggle_draw_count` uniforms of the seed's generator, drawn as
:func:`walker.commands.toggle_draws` draws them, so the plan replays through ``walker simulate --seed``.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from walker.commands import ToggleStream
from walker.errors import WalkerInputError
from walker.layout import observation_size
from walker.rules import binomial_table, command_count
from gait_search.configs import MCTSConfig
from gait_search.domain import NO_COMMAND, NO_LEGAL_COMMAND, Problem
from gait_search.mcts.incumbent import Incumbent, incumbent_arrays
from gait_search.mcts.modes import BACKUP_CODES, BACKUP_MAX, FINAL_CODES, LEAF_CODES, general_loop
from gait_search.mcts.search import Scratch, Settings, simulate
from gait_search.mcts.tree import ENUMERATE_MAX_CHILDREN, Tree, grown, new_tree, slots_per_node
from gait_search.mcts.walk import NO_COMMAND_LEFT, NODES, STEP, SWAPPED, USED, WALKED, finish_step, walk_steps
from gait_search.plan import Plan, execute, steps_per_call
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
    """A :class:`Tree` with its node count, growing by doubling, and the spare arrays it is rerooted into."""

    def __init__(self, problem: Problem, capacity: int, s0: np.ndarray, step0: int, previous_command: int):
        self.width = slots_per_node(problem.n_cirri, problem.rules.max_legs, problem.rules.allow_empty)
        self.tree = new_tree(s0, step0, capacity, problem.n_cirri, self.width, previous_command)
        self.n_nodes = 1
        self._spare_arrays()

    def _spare_arrays(self) -> None:
        self.spare = Tree(*(np.empty_like(a) for a in self.tree))  # what a reroot copies the subtree into
        self.queue = np.empty(self.capacity, np.int64)  # the reroot's breadth-first queue

    @property
    def capacity(self) -> int:
        return self.tree.parent.shape[0]

    def ensure(self, free: int) -> None:
        """Grow (doubling) so that ``free`` more nodes fit."""
        need = self.n_nodes + free
        if need > self.capacity:
            self.tree = grown(self.tree, self.n_nodes, max(need, 2 * self.capacity))
            self._spare_arrays()

    def swap(self) -> None:
        """The tree was rerooted into the spare arrays: they are the tree now."""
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


_LOADED: set = set()  # the kinds of walk whose kernels this process has loaded (Walk.load_kernels)


class Walk:
    """One rolling-horizon walk: the real state, the tree, the incumbent and the commands executed.

    :meth:`run` drives searches of a fixed size by :func:`.walk.walk_steps` (one kernel call per
    chunk of real steps), :meth:`run_stepwise` drives time budgets step by step through the same
    kernels. ``steps_done`` (``counters[STEP]``) is kept in place as each step ends, so an
    interrupted walk knows what it executed.
    """

    def __init__(self, problem: Problem, config: MCTSConfig, seed):
        self.problem, self.config, self.seed = problem, config, seed
        self.prm = problem.kernel_params()
        self.rng = make_rng(seed)
        self.world = ToggleStream(problem.params.p_switch, np.random.default_rng(seed))  # simulate_commands' draws
        p_switch = problem.params.p_switch
        self.chance = config.chance and 0.0 < p_switch < 1.0  # otherwise every outcome is certain: the plain tree
        self.cfg = settings_for(problem, config, p_switch if self.chance else 0.0)
        self.general = general_loop(self.cfg)  # which simulation loop the kernels compile (modes.general_loop)
        self.final_mode = FINAL_CODES[config.final]
        self.reuse = config.reuse and not self.chance  # a chance tree is rebuilt every step: the outcome picks a subtree
        self.state = problem.initial_state()
        self.values = value_args(problem, config)
        self.scratch = scratch_for(problem, self.values[0])
        chunk = config.simulations if config.time_budget is None else TIME_BUDGET_CHUNK
        self.search = SearchTree(problem, max(256, 2 * chunk + 1), self.state, 0, problem.previous_command)
        self.commands = np.zeros(problem.steps, np.int64)
        self.root_visits = np.zeros(problem.steps, np.int64)
        self.counters = np.zeros(4, np.int64)  # walk.STEP, NODES, USED, SWAPPED
        self.incumbent: Incumbent | None = None
        self._placeholder = None  # (see _no_incumbent)
        # the fortified search and chance nodes plan for the likely outcome (commands succeed), like the closed-loop beam
        self.tree_prm = problem.reliable_kernel_params() if config.plan_completion == "greedy" or self.chance else self.prm

    @property
    def steps_done(self) -> int:
        return int(self.counters[STEP])

    def start_incumbent(self) -> None:
        """The incumbent's first plan (part of the search: called once the clock runs)."""
        if self.config.plan_completion == "greedy":
            problem, cfg = self.problem, self.cfg
            one_leg = None if problem.rules.one_leg else settings_for(problem, self.config, max_legs=1)
            self.incumbent = Incumbent(problem, self.config.candidates, cfg, one_leg, self.scratch, self.state,
                                       make_rng(self.seed, INCUMBENT_STREAM))

    def _walk_steps(self, t_stop: int) -> int:
        search, world, c, inc = self.search, self.world, self.counters, self.incumbent
        search.ensure(self.config.simulations)
        world.reserve(self.problem.n_cirri)
        c[STEP + 1:] = search.n_nodes, world.used, 0
        arrays, model, inc_rng = (inc.arrays, inc.model, inc.rng) if inc is not None else self._no_incumbent()
        why = walk_steps(search.tree, search.spare, search.queue, c, t_stop, self.config.simulations, self.state,
                         self.commands, self.root_visits, world.buffer, self.problem.previous_command, self.prm,
                         self.tree_prm, self.cfg, self.general, self.rng, self.scratch, *self.values, self.final_mode,
                         self.reuse, arrays, model, inc_rng, inc is not None, self.config.candidates)
        search.n_nodes, world.used = int(c[NODES]), int(c[USED])
        if c[SWAPPED]:
            search.swap()
        return int(why)

    def _no_incumbent(self) -> tuple:
        """Arrays of the incumbent's type for a walk without one (the kernel is typed alike either way)."""
        if self._placeholder is None:
            self._placeholder = incumbent_arrays(1, self.state.shape[0]), self.tree_prm, np.zeros(1, np.uint64)
        return self._placeholder

    def run(self, progress=None) -> None:
        """Walk with ``config.simulations`` per step, many steps per kernel call (:func:`gait_search.plan.steps_per_call`)."""
        steps, per_call = self.problem.steps, 1
        while self.steps_done < steps:
            began, before = time.perf_counter(), self.steps_done
            why = self._walk_steps(min(steps, before + per_call))
            if why == NO_COMMAND_LEFT:
                break  # no legal command: execute() reports it
            if progress is not None:
                progress(self.steps_done, steps)
            if why == WALKED:
                per_call = steps_per_call(self.steps_done - before, time.perf_counter() - began)

    def run_stepwise(self, budget: StepBudget | None = None, progress=None) -> None:
        """Walk one real step per round of kernel calls, with the clock between them for a ``budget``
        (without one: exactly the steps of :meth:`run`, which the tests hold it to)."""
        search, inc, steps, sims = self.search, self.incumbent, self.problem.steps, self.config.simulations
        for t in range(steps):
            if budget is not None:
                budget.begin()
            if inc is not None:
                inc.reevaluate(self.state, t, int(self.commands[t - 1]) if t else self.problem.previous_command)
            if budget is None:
                search.ensure(sims)
                search.n_nodes = int(simulate(search.tree, search.n_nodes, 0, sims, self.tree_prm, self.cfg, self.rng,
                                              self.scratch, *self.values))
            else:
                budget.search(search, lambda want: simulate(search.tree, search.n_nodes, 0, want, self.tree_prm,
                                                            self.cfg, self.rng, self.scratch, *self.values),
                              0.0 if inc is None else inc.candidate_seconds, 0 if inc is None else max(inc.candidates, 1))
            command = NO_LEGAL_COMMAND
            if inc is not None:
                command = inc.offer(search.tree, None if budget is None else budget.deadline)
            if budget is not None:
                budget.searched()
            self.world.reserve(self.problem.n_cirri)
            command, n_nodes, swapped, used = finish_step(
                search.tree, search.spare, search.queue, search.n_nodes, command, self.state, t, self.world.buffer,
                self.world.used, self.prm, self.final_mode, self.reuse, self.cfg, self.general, self.rng,
                self.commands, self.root_visits)
            if command == NO_LEGAL_COMMAND:
                break  # no legal command: execute() reports it
            search.n_nodes, self.world.used = int(n_nodes), int(used)
            if swapped:
                search.swap()
            self.counters[STEP] = t + 1
            if progress is not None:
                progress(t + 1, steps)
            if budget is not None:
                budget.end()

    def load_kernels(self) -> None:
        """Call the kernels this walk uses once, on throw-away copies, so that loading compiled code
        (numba's disk cache, or a first compilation) is not counted as search time; once per process
        and kind of walk (every walk passes the kernels arguments of the same types)."""
        kind = (self.config.time_budget is None, self.config.plan_completion, self.config.leaf == "learned")
        if kind not in _LOADED:
            self._call_kernels()
            _LOADED.add(kind)

    def _call_kernels(self) -> None:
        problem, config, cfg, scratch, state = self.problem, self.config, self.cfg, self.scratch, self.state.copy()
        search = SearchTree(problem, 8, state, 0, NO_COMMAND)
        inc = None
        if config.plan_completion == "greedy":
            inc = Incumbent(problem, config.candidates, cfg, None, scratch, state, self.rng.copy())
        arrays, model, inc_rng = (inc.arrays, inc.model, inc.rng) if inc is not None else self._no_incumbent()
        world = np.zeros(problem.n_cirri)
        rows = (np.zeros(problem.steps, np.int64), np.zeros(problem.steps, np.int64))
        if config.time_budget is None:
            walk_steps(search.tree, search.spare, search.queue, np.array([0, 1, 0, 0]), 1, 1, state, *rows, world,
                       NO_COMMAND, self.prm, self.tree_prm, cfg, self.general, self.rng.copy(), scratch, *self.values,
                       self.final_mode, self.reuse, arrays, model, inc_rng, inc is not None, config.candidates)
            return
        if inc is not None:
            inc.reevaluate(state, 0, NO_COMMAND)
        search.n_nodes = int(simulate(search.tree, 1, 0, 4, self.tree_prm, cfg, self.rng.copy(), scratch,
                                      *self.values))
        command = NO_LEGAL_COMMAND if inc is None else inc.offer(search.tree, time.perf_counter() + 60.0)
        finish_step(search.tree, search.spare, search.queue, search.n_nodes, command, state, 0, world, 0, self.prm,
                    self.final_mode, self.reuse, cfg, self.general, self.rng.copy(), *rows)


def mcts_plan(problem: Problem, config: MCTSConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Rolling-horizon MCTS: plan from the current state, take the first command, plan again.

    ``progress(step, steps)``, if given, is called as real steps are taken. A ``KeyboardInterrupt``
    during the search ends it early; the plan then holds the steps taken so far and
    ``extras["interrupted"] = True``.
    """
    config = config or MCTSConfig()
    walk = Walk(problem, config, seed)
    walk.load_kernels()
    interrupted = False
    t_start = time.perf_counter()
    try:
        walk.start_incumbent()
        if config.time_budget is None:
            walk.run(progress)
        else:
            walk.run_stepwise(StepBudget(config.time_budget), progress)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - t_start
    done = walk.steps_done
    extras = {"root_visits": walk.root_visits[:done].tolist(), "interrupted": interrupted}
    if walk.incumbent is not None:
        extras["plan_improvements"] = walk.incumbent.improvements  # searches whose candidate beat the incumbent
    return execute(problem, "mcts", asdict(config), walk.commands[:done].tolist(), seed, elapsed, extras)
