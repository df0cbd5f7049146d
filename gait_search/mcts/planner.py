"""The rolling-horizon driver: search from the current state, take the chosen command, search again."""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from walker.model import toggle_draws
from walker.errors import WalkerInputError
from gait_search.configs import MCTSConfig
from gait_search.domain import NO_LEG, Problem, domain_execute
from gait_search.mcts.chance import ChanceTree
from gait_search.mcts.incumbent import fortify, replan_incumbent
from gait_search.mcts.modes import BACKUP_CODES, BACKUP_MAX, FINAL_CODES, LEAF_CODES
from gait_search.mcts.search import choose, simulate_valued
from gait_search.mcts.tree import Tree, grown, new_tree, reroot
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng

INCUMBENT_STREAM = 1  # make_rng stream of the incumbent's greedy completions
TIME_BUDGET_CHUNK = 32  # simulations between two looks at the clock in time-budget mode


class SearchTree:
    """A :class:`Tree` with its node count, growing by doubling, rerooted into a spare buffer."""

    def __init__(self, problem: Problem, capacity: int, s0: np.ndarray, step0: int, previous_leg: int):
        rules = problem.rules
        self.tree = new_tree(s0, step0, capacity, problem.n_cirri, rules.min_attached, rules.no_repeat,
                             previous_leg)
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

    def reroot(self, child: int) -> None:
        """Make ``child`` the root, keeping its subtree (copied into the spare buffers, then swapped)."""
        if self.spare is None or self.spare.parent.shape[0] != self.capacity:
            self.spare = Tree(*(np.empty_like(a) for a in self.tree))
        self.n_nodes = int(reroot(*self.tree, child, *self.spare))
        self.tree, self.spare = self.spare, self.tree


def _load_kernels(tree: Tree, prm, rules, rng, value_args) -> None:
    """Call every kernel once on a throw-away copy so that loading compiled code (numba's disk
    cache, or a first compilation) is not counted as search time."""
    scratch = Tree(*(a.copy() for a in tree))
    simulate_valued(*scratch, 1, 0, 0, prm, 1, 1, 1.0, 1.0, 0, 0, 0, rules.min_attached, rules.no_repeat, rng.copy(),
                    *value_args)
    choose(scratch.visits, scratch.reward, scratch.value_sum, scratch.best_return, scratch.children, 0, 0, 1.0,
           rng.copy())
    reroot(*scratch, 0, *(a.copy() for a in scratch))
    domain_execute(scratch.states[0], NO_LEG, 0.0, prm)
    incumbent = np.full(2, NO_LEG, np.int64)
    value = replan_incumbent(scratch.states[0], 0, 2, NO_LEG, incumbent, prm, rules.min_attached, rules.no_repeat,
                             rng.copy())
    fortify(scratch.action, scratch.step, scratch.visits, scratch.reward, scratch.value_sum, scratch.best_return,
            scratch.states, scratch.children, 0, 2, prm, 1.0, True, 0, rules.min_attached, rules.no_repeat, rng.copy(),
            incumbent, value)


def _load_chance_kernels(problem: Problem, prm, state, rng) -> None:
    """The chance-node kernels, loaded once on a throw-away tree (not counted as search time)."""
    rules = problem.rules
    scratch = ChanceTree(new_tree(state, 0, 8, problem.n_cirri, rules.min_attached, rules.no_repeat, NO_LEG))
    scratch.simulate(4, prm, 0.5, 2, MCTSConfig(depth=2), LEAF_CODES["committed"], rules, rng.copy())
    scratch.choose(0.5, 1.0, rng.copy())


def _value_args(problem: Problem, config: MCTSConfig) -> tuple:
    """``(weights, inv_len, rim)`` for :func:`simulate`: the shipped value network for ``leaf="learned"``
    (:mod:`gait_search.value`), placeholder weights otherwise."""
    from gait_search.value.net import load, n_features, placeholder

    if config.leaf != "learned":
        return tuple(placeholder()), 1.0, 1.0
    if config.chance:
        raise WalkerInputError("leaf learned is not offered with chance nodes; drop --chance or pick another --leaf")
    net = load()
    if net.mean.shape[0] != n_features(problem.n_cirri):
        raise WalkerInputError(f"leaf learned: the value network was trained for another number of cirri, not "
                               f"{problem.n_cirri}")
    return tuple(net), 1.0 / problem.params.detachment_length, 0.5 * problem.geometry.span


class Incumbent:
    """The fortified rollout's incumbent plan (:mod:`.incumbent`): a complete command sequence to the
    horizon and its exact return under the model with reliable commands (the most likely outcome)."""

    def __init__(self, problem: Problem, state: np.ndarray, seed):
        # its own random stream (greedy ties): the tree's draws stay those of the search without it
        self.problem, self.rng = problem, make_rng(seed, INCUMBENT_STREAM)
        self.model = problem.reliable_kernel_params()
        self.legs = np.full(problem.steps, NO_LEG, np.int64)  # 0-based, by absolute step; NO_LEG: greedy
        self.value = -np.inf
        self.improvements = 0
        self.reevaluate(state, 0, NO_LEG)

    def reevaluate(self, state: np.ndarray, t: int, previous_leg: int) -> None:
        """Its return from the real state (a failed toggle moves it; an illegal command is re-completed)."""
        rules = self.problem.rules
        self.value = float(replan_incumbent(state, t, self.problem.steps, previous_leg, self.legs, self.model,
                                            rules.min_attached, rules.no_repeat, self.rng))

    def offer(self, tree: Tree, gamma: float, use_max: bool, n_candidates: int) -> int:
        """Let the tree's candidates challenge it; returns the command to execute now (-1: none)."""
        rules = self.problem.rules
        value, replaced = fortify(tree.action, tree.step, tree.visits, tree.reward, tree.value_sum,
                                  tree.best_return, tree.states, tree.children, 0, self.problem.steps, self.model,
                                  gamma, use_max, n_candidates, rules.min_attached, rules.no_repeat, self.rng, self.legs,
                                  self.value)
        self.value = float(value)
        self.improvements += int(replaced)
        return int(self.legs[tree.step[0]]) if np.isfinite(self.value) else -1


def mcts_plan(problem: Problem, config: MCTSConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """Rolling-horizon MCTS: plan from the current state, take the first command, plan again.

    ``progress(step, steps)``, if given, is called after every real step. A ``KeyboardInterrupt``
    during the search ends it early; the plan then holds the steps taken so far and
    ``extras["interrupted"] = True``. With joint commands (``problem.rules.max_legs > 1``) the
    search is :func:`gait_search.mcts.joint.joint_mcts_plan` (progressive widening).
    """
    if problem.rules.joint:
        from gait_search.mcts.joint import joint_mcts_plan

        if config is not None and config.leaf == "learned":
            raise WalkerInputError("leaf learned is for one-leg commands; drop --max-legs or pick another --leaf")

        return joint_mcts_plan(problem, config, seed, progress)
    config = config or MCTSConfig()
    rules = problem.rules
    prm = problem.kernel_params()
    rng = make_rng(seed)
    draws = toggle_draws(problem.params, problem.steps, seed)
    leaf_mode, final_mode = LEAF_CODES[config.leaf], FINAL_CODES[config.final]
    backup_mode = BACKUP_CODES[config.backup]
    chunk = config.simulations if config.time_budget is None else TIME_BUDGET_CHUNK
    state = problem.initial_state()
    search = SearchTree(problem, max(256, 2 * chunk + 1), state, 0, NO_LEG)
    legs: list[int] = []
    root_visits: list[int] = []
    interrupted = False
    value_args = _value_args(problem, config)
    _load_kernels(search.tree, prm, rules, rng, value_args)
    p_switch = problem.params.p_switch
    chance = config.chance and 0.0 < p_switch < 1.0  # otherwise every outcome is certain: the plain tree
    if chance:
        reliable = problem.reliable_kernel_params()  # outcomes are expanded explicitly (chance.py)
        _load_chance_kernels(problem, reliable, state, rng)
    t_start = time.perf_counter()
    incumbent = Incumbent(problem, state, seed) if config.plan_completion == "greedy" else None
    # the fortified search plans for the likely outcome (commands succeed), like the closed-loop beam
    tree_prm = prm if incumbent is None else incumbent.model
    if chance:
        tree_prm = reliable
    try:
        for t in range(problem.steps):
            step_start = time.perf_counter()
            done = 0
            if chance:  # a fresh tree every step: the real outcome picks one of a command's two subtrees
                search = ChanceTree(new_tree(state, t, search.capacity, problem.n_cirri, rules.min_attached,
                                             rules.no_repeat, legs[-1] - 1 if legs else NO_LEG))
            while True:
                want = chunk if config.time_budget is not None else config.simulations - done
                search.ensure(want)
                before = search.n_nodes
                if chance:
                    search.simulate(want, tree_prm, p_switch, problem.steps, config, leaf_mode, rules, rng)
                else:
                    search.n_nodes = int(simulate_valued(*search.tree, search.n_nodes, 0, want, tree_prm, problem.steps,
                                                  config.depth, config.exploration, config.gamma, backup_mode,
                                                  leaf_mode, config.rollout_depth, rules.min_attached,
                                                  rules.no_repeat, rng, *value_args))
                done += want
                if config.time_budget is None:
                    if done >= config.simulations:
                        break
                elif time.perf_counter() - step_start >= config.time_budget or search.n_nodes == before:
                    break
            tree = search.tree
            leg = -1
            if incumbent is not None:
                incumbent.reevaluate(state, t, legs[-1] - 1 if legs else NO_LEG)
                leg = incumbent.offer(tree, config.gamma, backup_mode == BACKUP_MAX, config.candidates)
            if leg < 0 and chance:
                leg = search.choose(p_switch, config.gamma, rng)
            elif leg < 0:
                leg = int(choose(tree.visits, tree.reward, tree.value_sum, tree.best_return, tree.children, 0,
                                 final_mode, config.gamma, rng))
            if leg < 0:
                break  # no legal command: execute() reports it
            root_visits.append(int(tree.visits[0]))
            # the real step (its toggle may fail when p_switch < 1)
            domain_execute(state, leg, draws[t], prm)
            legs.append(leg + 1)
            child = int(tree.children[0, leg])
            if not chance:  # (a chance tree is rebuilt at the top of the next step)
                if config.reuse and np.array_equal(tree.states[child], state):
                    search.reroot(child)
                else:
                    search = SearchTree(problem, search.capacity, state, t + 1, leg)
            if progress is not None:
                progress(t + 1, problem.steps)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - t_start
    extras = {"root_visits": root_visits, "interrupted": interrupted}
    if incumbent is not None:
        extras["plan_improvements"] = incumbent.improvements  # searches whose candidate beat the incumbent
    return execute(problem, "mcts", asdict(config), legs, seed, elapsed, extras)
