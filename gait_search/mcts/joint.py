"""Rolling-horizon MCTS over joint commands (``rules.max_legs > 1``): progressive widening over a
per-leg proposal (:mod:`.joint_tree`, :mod:`.joint_search`), the fortified-rollout incumbent, and
the closed loop with the world's draws.

It takes the one-leg planner's settings (:class:`gait_search.configs.MCTSConfig`) with the same
meanings: ``depth``, ``simulations`` / ``time_budget``, ``exploration``, ``gamma``, ``backup``,
``final``, ``leaf`` (``committed``; ``greedy`` plays the joint greedy on from each new leaf;
``zero`` and ``rollout`` value a leaf by its committed gain), ``rollout_depth``, ``reuse``,
``plan_completion`` and ``candidates``. The widening schedule and the proposal's shape are
constants of :mod:`.joint_tree`.

The real step ``t`` consumes ``walker.commands.draws_per_step(command)`` uniforms of the seed's
generator, exactly as :func:`walker.commands.simulate_commands` draws them, so the plan replays.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from walker.commands import draws_per_step
from walker.layout import CX
from walker.model import toggle_uniforms
from walker.physics import step_command_inplace
from gait_search.configs import MCTSConfig
from gait_search.domain import Problem
from gait_search.mcts.joint_search import choose_joint, complete_joint, fortify_joint, simulate_joint
from gait_search.mcts.joint_tree import NO_COMMAND, grown_joint, new_joint_tree, rerooted
from gait_search.mcts.modes import BACKUP_CODES, BACKUP_MAX, FINAL_CODES, LEAF_CODES
from gait_search.plan import Plan, execute_commands
from gait_search.rng import make_rng

TIME_BUDGET_CHUNK = 32  # simulations between two looks at the clock in time-budget mode
START_COMMAND = 0  # the "previous command" before the first step: none


class JointSearchTree:
    """A :class:`JointTree` and its node count; it grows by doubling."""

    def __init__(self, capacity: int, s0: np.ndarray, step0: int, previous_command: int):
        self.tree, self.n_nodes = new_joint_tree(s0, step0, capacity, previous_command), 1

    @property
    def capacity(self) -> int:
        return len(self.tree.parent)

    def ensure(self, free: int) -> None:
        """Room for ``free`` more nodes (a simulation adds at most one)."""
        if self.n_nodes + free > self.capacity:
            self.tree = grown_joint(self.tree, self.n_nodes, max(self.n_nodes + free, 2 * self.capacity))

    def child(self, command: int) -> int:
        """The root's child reached by ``command``, or -1."""
        c = int(self.tree.first_child[0])
        while c >= 0 and int(self.tree.action[c]) != command:
            c = int(self.tree.next_sibling[c])
        return c

    def reroot(self, child: int) -> None:
        """Make ``child`` the root, keeping its subtree (statistics unchanged)."""
        self.tree, self.n_nodes = rerooted(self.tree, child)


class JointSearch:
    """The settings turned into kernel arguments, and the calls that use them."""

    def __init__(self, problem: Problem, config: MCTSConfig):
        self.problem, self.config = problem, config
        rules = problem.rules
        self.prm = problem.kernel_params()
        self.model = problem.reliable_kernel_params()  # valuations assume the likely outcome: toggles succeed
        self.use_max = BACKUP_CODES[config.backup] == BACKUP_MAX
        self.final_mode = FINAL_CODES[config.final]
        self.leaf_mode = LEAF_CODES[config.leaf]
        self.rules = (rules.min_attached, rules.no_repeat, rules.max_legs)

    def simulate(self, search: JointSearchTree, n_sims: int, rng) -> None:
        c = self.config
        search.ensure(n_sims)
        search.n_nodes = int(simulate_joint(*search.tree, search.n_nodes, n_sims, self.prm, self.model,
                                            self.problem.steps, c.depth, c.exploration, c.gamma, self.use_max,
                                            self.leaf_mode, c.rollout_depth, *self.rules, rng))

    def think(self, search: JointSearchTree, rng) -> None:
        """One real step's search: ``simulations`` of them, or chunks until ``time_budget`` is spent
        (or the tree stops growing)."""
        if self.config.time_budget is None:
            self.simulate(search, self.config.simulations, rng)
            return
        deadline = time.perf_counter() + self.config.time_budget
        while True:
            before = search.n_nodes
            self.simulate(search, TIME_BUDGET_CHUNK, rng)
            if time.perf_counter() >= deadline or search.n_nodes == before:
                return

    def choose(self, search: JointSearchTree, rng) -> int:
        t = search.tree
        return int(choose_joint(t.first_child, t.next_sibling, t.action, t.visits, t.reward, t.value_sum,
                                t.best_return, self.final_mode, self.config.gamma, rng))

    def complete(self, state, t, previous, plan) -> float:
        """The incumbent's exact return from the real state (re-completed where it became illegal)."""
        return float(complete_joint(state, t, self.problem.steps, previous, plan, self.problem.steps - t,
                                    self.model, *self.rules))

    def seed_incumbent(self, state) -> np.ndarray:
        """The first incumbent: the better of the joint greedy plan and the one-leg greedy plan
        (legal under any cap), so the loop never starts below one cirrus at a time."""
        best_plan, best_value = None, -np.inf
        for greedy_cap in (self.problem.rules.max_legs, 1):
            plan = np.full(self.problem.steps, NO_COMMAND, np.int64)
            value = float(complete_joint(state, 0, self.problem.steps, START_COMMAND, plan, 0, self.model,
                                         self.rules[0], self.rules[1], greedy_cap))
            if best_plan is None or value > best_value:
                best_plan, best_value = plan, value
        return best_plan

    def fortify(self, search: JointSearchTree, plan, value) -> tuple[float, bool]:
        t = search.tree
        best, replaced = fortify_joint(t.first_child, t.next_sibling, t.action, t.step, t.visits, t.reward,
                                       t.value_sum, t.best_return, t.states, self.problem.steps, self.model,
                                       self.config.gamma, self.use_max, self.config.candidates, *self.rules, plan,
                                       value)
        return float(best), bool(replaced)


def _load_kernels(search: JointSearch, state: np.ndarray, rng) -> None:
    """Run every kernel once on throw-away copies, so loading compiled code is not search time."""
    scratch = JointSearchTree(64, state, 0, START_COMMAND)
    search.simulate(scratch, 4, rng.copy())
    search.choose(scratch, rng.copy())
    scratch.reroot(0)
    plan = np.full(search.problem.steps, NO_COMMAND, np.int64)
    value = search.complete(state, 0, START_COMMAND, plan)
    search.fortify(scratch, plan, value)


def joint_mcts_plan(problem: Problem, config: MCTSConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Rolling-horizon MCTS over joint commands: plan from the current state, execute the chosen
    command with the world's draws, plan again. ``progress(step, steps)`` after every real step;
    Ctrl-C ends the search early (``extras["interrupted"] = True``, the steps taken kept)."""
    config = config or MCTSConfig()
    search = JointSearch(problem, config)
    rng = make_rng(seed)
    world = np.random.default_rng(seed)  # the toggle draws, as walker.commands.simulate_commands makes them
    p_switch = problem.params.p_switch
    state = problem.initial_state()
    start_x = float(state[CX])
    _load_kernels(search, state, rng)
    tree = JointSearchTree(max(256, 2 * config.simulations + 1), state, 0, START_COMMAND)
    commands: list[int] = []
    root_visits: list[int] = []
    improvements = 0
    interrupted = False
    t_start = time.perf_counter()  # the incumbent's first completions are search: timed, as in the one-leg planner
    incumbent = search.seed_incumbent(state) if config.plan_completion == "greedy" else None
    try:
        for t in range(problem.steps):
            previous = commands[-1] if commands else START_COMMAND
            search.think(tree, rng)
            command = NO_COMMAND
            if incumbent is not None:
                value = search.complete(state, t, previous, incumbent)
                value, replaced = search.fortify(tree, incumbent, value)
                improvements += int(replaced)
                if np.isfinite(value):
                    command = int(incumbent[t])
            if command == NO_COMMAND:
                command = search.choose(tree, rng)
            if command == NO_COMMAND:
                break  # no legal command: execute_commands reports it
            root_visits.append(int(tree.tree.visits[0]))
            us = np.atleast_1d(toggle_uniforms(world, p_switch, draws_per_step(command)))
            step_command_inplace(state, np.int64(command), us, search.prm)
            commands.append(command)
            child = tree.child(command)
            if config.reuse and child >= 0 and np.array_equal(tree.tree.states[child], state):
                tree.reroot(child)
            else:
                tree = JointSearchTree(tree.capacity, state, t + 1, command)
            if progress is not None:
                progress(t + 1, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - t_start
    # the x-gain the walker made in the loop above: the replay of the commands must reproduce it
    extras = {"root_visits": root_visits, "interrupted": interrupted, "executed_x": float(state[CX] - start_x)}
    if incumbent is not None:
        extras["plan_improvements"] = improvements
    return execute_commands(problem, "mcts", asdict(config), commands, seed, elapsed, extras)
