"""CMA-ES over whole gaits (pycma ``cma``): the black-box baseline the MCTS thesis compares against.

A candidate is a T x N matrix of real *preferences*, one row per step and one column per cirrus,
evolved by pycma as one vector of T*N numbers (whole-sequence, not rolling-horizon: the horizon is
short and the lag couples every command to the steps after it). It is decoded into a gait by the
**legal argmax**: at step t, the legal command (:mod:`walker.rules`) with the largest *sum* of its
legs' preferences in the state reached so far (:func:`walker.rules.best_subset`, exact at any cap on
legs per command), stepping the physics as it goes: a leg joins the command when its preference
helps, and with one leg per step it is the leg of highest preference among the legal ones.
Decoding only compares preferences, so it is invariant to their scale: with the search started at
the zero matrix, pycma's initial step size changes nothing (it is fixed at :data:`SIGMA0`). The
fitness is the gait's distance ``x(T) - x(0)``; a whole generation is decoded in one numba call
(:func:`decode_batch`).

Every random choice comes from the seed: pycma's sampling (its ``seed`` option, which must be
nonzero, is ``seed + 1``; it seeds numpy's global generator, which is restored afterwards). The
best gait of all evaluations is kept, so more evaluations never end worse. With ``p_switch = 1``
the walker is deterministic: the plan is executed as found.

When commands may fail (``p_switch < 1``) it runs closed loop, like the beam
(:func:`gait_search.closed_loop.closed_loop`): the evolution assumes every command succeeds, the plan is
executed with the world's toggle draws (:func:`walker.commands.toggle_draws`, so ``walker simulate
--p-switch P --seed S`` replays it), and whenever the real state differs
from the planned one the evolution runs again for the next ``R`` steps from the real state (the rest of
the horizon, or :data:`gait_search.closed_loop.REPLAN_WINDOW` steps when more are left, so a step's
cost does not grow with the horizon): with ``evaluations * R / steps`` evaluations, started from the
old plan's remaining preference rows (zero rows past its end), which also remain a candidate (a
re-plan is never worse over its window than going on with the old plan). pycma's seed of the re-plan after ``t`` commands comes from
``(seed, t)``. Ctrl-C keeps the best gait found so far (marked ``interrupted``).

Settings: :class:`gait_search.configs.CMAESConfig`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import cma  # imported with the module (~1 s, it loads scipy), not inside the timed search
import numpy as np
from numba import njit

from walker.physics import gait_state_of
from walker.rules import best_subset
from gait_search.closed_loop import closed_loop, executors, replan_problem
from gait_search.configs import CMAESConfig
from gait_search.domain import NO_LEGAL_COMMAND, Problem, domain_step
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng

SIGMA0 = 1.0  # pycma's initial step size; irrelevant to the scale-free decoding (see the module doc)
DEAD_END_PENALTY = 1e3  # fitness lost per step a decoded gait could not take (no legal command left)
_CMA_SEED_RANGE = 2**32 - 1  # numpy's global seed is < 2**32, and cma needs it nonzero


@njit(cache=True)
def decode_batch(prefs, s0, previous_command, prm, min_attached, no_repeat, max_legs, allow_empty, rng, commands,
                 gains):
    """Decode each (T, N) preference matrix of ``prefs`` (P, T, N) into ``commands`` (P, T)
    (bitmasks) and its distance into ``gains`` (P,): at each step the legal command with the
    largest summed preference (:func:`walker.rules.best_subset`) from state ``s0``, reached by
    ``previous_command`` (0 at the start). Failed toggles (only when ``prm`` has ``p_switch < 1``)
    are drawn from the search's ``rng``. A gait that meets a dead end (no legal command) is
    ``NO_LEGAL_COMMAND`` from there on and loses :data:`DEAD_END_PENALTY` per missing step.

    Ties (equal sums; probability zero for pycma's Gaussian samples) go to ``best_subset``'s order:
    fewer releases first, then the earlier leg. With one leg per step this is the legal argmax, with
    an attach preferred to an equal release; the one-leg decoder before it broke such ties from the
    rng, which no run ever met, so every result stayed the same.
    """
    pop, steps, n = prefs.shape
    s = np.empty_like(s0)
    draws, ranked = np.empty(n), np.empty((5, n + 1))  # (best_subset's scratch: none allocated per step)
    for p in range(pop):
        s[:] = s0
        prev = previous_command
        gain = 0.0
        for t in range(steps):
            command = best_subset(gait_state_of(s), prefs[p, t], prev, min_attached, no_repeat, max_legs, allow_empty,
                                  ranked)
            if command == NO_LEGAL_COMMAND:
                commands[p, t:] = NO_LEGAL_COMMAND
                gain -= DEAD_END_PENALTY * (steps - t)
                break
            commands[p, t] = command
            gain += domain_step(s, command, prm, rng, draws)
            prev = command
        gains[p] = gain
    return gains


def cma_seed(seed: int | None):
    """pycma's ``seed`` option for our ``seed``: nonzero (pycma reads 0 as "from the clock")."""
    return "time" if seed is None else int(seed) % _CMA_SEED_RANGE + 1


def _replan_cma_seed(seed, done: int):
    """pycma's seed option for the re-plan after ``done`` commands: from ``(seed, done)``, nonzero."""
    return cma_seed(None if seed is None else np.random.SeedSequence((int(seed), done)).generate_state(1)[0])


def _strategy(x0: np.ndarray, config: CMAESConfig, cma_seed_option, evaluations: int):
    options = {"seed": cma_seed_option, "popsize": config.population, "maxfevals": evaluations,
               "CMA_diagonal": config.covariance == "diagonal", "verbose": -9, "verb_log": 0, "verb_disp": 0,
               # spend the whole budget: many preference matrices decode to one gait, so flat
               # generations and stalls are normal here, not signs of convergence
               "tolflatfitness": np.inf, "tolfun": 0.0, "tolfunhist": 0.0, "tolstagnation": np.inf, "tolx": 0.0}
    return cma.CMAEvolutionStrategy(x0, SIGMA0, options)


@dataclass(frozen=True)
class Start:
    """Where an evolution starts: the state after ``done`` commands, the last of them ``previous``
    (a bitmask, ``NO_COMMAND`` = 0 at the start), the kernel parameters it plans with, and the old
    plan's remaining preference rows (``warm``: the initial mean and the first candidate) or
    ``None`` (the zero matrix)."""

    state: np.ndarray
    previous: int
    done: int
    prm: np.ndarray
    warm: np.ndarray | None = None


def _first_start(problem: Problem) -> Start:
    """The episode's start: the initial state, nothing commanded yet, the problem's own parameters."""
    return Start(problem.initial_state(), problem.previous_command, 0, problem.kernel_params())


def _decoder(problem: Problem, start: Start, rng):
    """``decode(prefs, chosen, gains)`` from ``start``: :func:`decode_batch` into bitmasks ``chosen``."""
    return lambda prefs, chosen, gains: decode_batch(prefs, start.state, start.previous, start.prm,
                                                     *problem.rules.kernel_args, rng, chosen, gains)


def _evolve(problem: Problem, config: CMAESConfig, seed, progress, rng, start: Start | None = None,
            end: int | None = None):
    """Run pycma for the steps from ``start`` to ``end`` (default: the whole horizon from the start; the
    first plan has ``config.evaluations`` and pycma's seed :func:`cma_seed`, a re-plan of R steps
    ``evaluations * R / steps``); returns (best preference matrix, best distance over those steps,
    best-so-far per generation, evaluations, interrupted)."""
    start = start or _first_start(problem)
    steps, n = (problem.steps if end is None else end) - start.done, problem.n_cirri
    if start.done == 0:
        budget, seed_option = config.evaluations, cma_seed(seed)
    else:
        budget = max(config.population, config.evaluations * steps // problem.steps)
        seed_option = _replan_cma_seed(seed, start.done)
    decode = _decoder(problem, start, rng)
    chosen = np.empty((config.population, steps), np.int64)
    gains = np.empty(config.population)
    best_prefs, best_gain, history, evaluations, interrupted = None, -np.inf, [], 0, False
    if start.warm is not None:  # the old plan goes on competing: a re-plan never ends worse than it
        best_prefs = start.warm.copy()
        best_gain = float(decode(best_prefs[None], chosen[:1], gains[:1])[0])
    saved = np.random.get_state()  # pycma seeds and draws from numpy's global generator
    try:
        x0 = np.zeros(steps * n) if start.warm is None else start.warm.ravel()
        es = _strategy(x0, config, seed_option, budget)
        while evaluations + config.population <= budget and not es.stop():  # whole generations
            candidates = es.ask()
            prefs = np.asarray(candidates).reshape(len(candidates), steps, n)
            decode(prefs, chosen, gains)
            es.tell(candidates, (-gains).tolist())  # pycma minimises
            evaluations += len(candidates)
            i = int(np.argmax(gains))
            if gains[i] > best_gain:
                best_gain, best_prefs = float(gains[i]), prefs[i].copy()
            history.append(best_gain)
            if progress is not None:
                progress(evaluations, budget)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        np.random.set_state(saved)
    return best_prefs, best_gain, history, evaluations, interrupted


def _decoded(problem: Problem, prefs: np.ndarray, start: Start, rng) -> np.ndarray:
    """The commands ``prefs`` decode to from ``start`` under its parameters (to a dead end)."""
    chosen = np.empty((1, prefs.shape[0]), np.int64)
    _decoder(problem, start, rng)(prefs[None], chosen, np.empty(1))
    return chosen[0][chosen[0] != NO_LEGAL_COMMAND]


def _closed_loop_plan(problem: Problem, config: CMAESConfig, seed, rng, progress):
    """:func:`gait_search.closed_loop.closed_loop` with an evolution as the search; returns (commands,
    interrupted, extras of the first evolution, evaluations in all, re-plans)."""
    model, execute_planned, execute_real = executors(problem, seed)  # plan for every command succeeding
    first, spent, current = {}, [0], {"prefs": None, "done": 0}  # the first evolution; evaluations; the plan

    def search(state, prev, done):
        end = replan_problem(problem, done).steps  # the re-plan window: the rest of the horizon while it fits
        warm = None if current["prefs"] is None else current["prefs"][done - current["done"]:end - current["done"]]
        if warm is not None and 0 < len(warm) < end - done:  # the old plan ends inside the new window
            warm = np.vstack([warm, np.zeros((end - done - len(warm), problem.n_cirri))])
        start = Start(state.copy(), prev, done, model, warm if warm is not None and len(warm) else None)
        prefs, best_gain, history, evaluations, stopped = _evolve(problem, config, seed, None, rng, start, end)
        spent[0] += evaluations
        if not first:
            first.update(generations=len(history), best_evaluated=best_gain, best_by_generation=history)
        if prefs is None:
            return np.empty(0, np.int64), True
        current.update(prefs=prefs, done=done)
        return _decoded(problem, prefs, start, rng), stopped

    taken, interrupted, replans = closed_loop(problem, search, execute_planned, execute_real, progress)
    return taken, interrupted, first, spent[0], replans


def cmaes_plan(problem: Problem, config: CMAESConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """The best gait CMA-ES finds in ``config.evaluations`` evaluations; closed loop when ``p_switch < 1``."""
    config = config or CMAESConfig()
    # load the decoding kernel (numba's cache) outside the clock, on a throw-away one-step matrix and rng
    _decoded(problem, np.zeros((1, problem.n_cirri)), _first_start(problem), make_rng(0))
    t0 = time.perf_counter()
    rng = make_rng(seed)
    if problem.params.p_switch >= 1.0:  # a deterministic walker: the plan is what happens
        prefs, best_gain, history, evaluations, interrupted = _evolve(problem, config, seed, progress, rng)
        if prefs is None:  # stopped before the first generation was scored
            raise KeyboardInterrupt
        executed = _decoded(problem, prefs, _first_start(problem), rng)
        extras = {"generations": len(history), "best_evaluated": best_gain, "best_by_generation": history}
    else:
        executed, interrupted, extras, evaluations, replans = _closed_loop_plan(problem, config, seed, rng, progress)
        extras["replans"] = replans
        if len(executed) == 0 and interrupted:
            raise KeyboardInterrupt
    elapsed = time.perf_counter() - t0
    extras = {"evaluations": evaluations, **extras, "interrupted": interrupted}
    return execute(problem, "cmaes", asdict(config), executed, seed, elapsed, extras)
