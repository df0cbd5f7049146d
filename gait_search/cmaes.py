"""CMA-ES over whole gaits (pycma ``cma``): the black-box baseline the MCTS thesis compares against.

A candidate is a T x N matrix of real *preferences*, one row per step and one column per cirrus,
evolved by pycma as one vector of T*N numbers (whole-sequence, not rolling-horizon: the horizon is
short and the lag couples every command to the steps after it). It is decoded into a gait by the
**legal argmax**: at step t, the command with the highest preference among those the gait rules
allow in the state reached so far, stepping the physics as it goes. Decoding only compares
preferences, so it is invariant to their scale: with the search started at the zero matrix,
pycma's initial step size changes nothing (it is fixed at :data:`SIGMA0`). The fitness is the
gait's distance ``x(T) - x(0)``; a whole generation is decoded in one numba call
(:func:`decode_batch`).

Every random choice comes from the seed: pycma's sampling (its ``seed`` option, which must be
nonzero, is ``seed + 1``; it seeds numpy's global generator, which is restored afterwards), the
toggle draws of the search when ``p_switch < 1`` and ties (never met with real preferences). The
best gait of all evaluations is kept, so more evaluations never end worse. The executed plan
decodes the best preference matrix once more, closed loop, in the walker's world (its own toggle
draws, :func:`walker.model.toggle_draws`): with ``p_switch = 1`` that is exactly the best gait
evaluated. Ctrl-C keeps the best gait found so far (marked ``interrupted``).

Settings: :class:`gait_search.configs.CMAESConfig`.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import cma  # imported with the module (~1 s, it loads scipy), not inside the timed search
import numpy as np
from numba import njit

from walker.model import toggle_draws
from gait_search.configs import CMAESConfig
from gait_search.domain import NO_LEG, Problem, domain_execute, domain_legal, domain_n_actions, domain_step
from gait_search.plan import Plan, execute
from gait_search.rng import make_rng, offer_max

SIGMA0 = 1.0  # pycma's initial step size; irrelevant to the scale-free decoding (see the module doc)
DEAD_END_PENALTY = 1e3  # fitness lost per step a decoded gait could not take (no legal command left)
_CMA_SEED_RANGE = 2**32 - 1  # numpy's global seed is < 2**32, and cma needs it nonzero


@njit(cache=True)
def decode_batch(prefs, s0, prm, min_attached, no_repeat, rng, world, draws, legs, gains):
    """Decode each (T, N) preference matrix of ``prefs`` (P, T, N) into ``legs`` (P, T) and its
    distance into ``gains`` (P,), by the legal argmax from state ``s0``.

    ``world=False``: failed toggles (``p_switch < 1``) are drawn from the search's ``rng``;
    ``world=True``: the toggles are the world's ``draws`` (T,). A gait that meets a dead end has
    ``NO_LEG`` from there on and loses :data:`DEAD_END_PENALTY` per missing step.
    """
    pop, steps, _ = prefs.shape
    s = np.empty_like(s0)
    mask = np.zeros(domain_n_actions(s0), np.bool_)
    for p in range(pop):
        s[:] = s0
        prev = NO_LEG
        gain = 0.0
        for t in range(steps):
            if domain_legal(s, prev, min_attached, no_repeat, mask) == 0:
                legs[p, t:] = NO_LEG
                gain -= DEAD_END_PENALTY * (steps - t)
                break
            best, chosen, ties = -np.inf, NO_LEG, 0
            for k in range(mask.shape[0]):
                if mask[k]:
                    best, chosen, ties = offer_max(prefs[p, t, k], k, best, chosen, ties, rng)
            legs[p, t] = chosen
            gain += domain_execute(s, chosen, draws[t], prm) if world else domain_step(s, chosen, prm, rng)
            prev = chosen
        gains[p] = gain
    return gains


def cma_seed(seed: int | None):
    """pycma's ``seed`` option for our ``seed``: nonzero (pycma reads 0 as "from the clock")."""
    return "time" if seed is None else int(seed) % _CMA_SEED_RANGE + 1


def _strategy(dimension: int, config: CMAESConfig, seed):
    options = {"seed": cma_seed(seed), "popsize": config.population, "maxfevals": config.evaluations,
               "CMA_diagonal": config.covariance == "diagonal", "verbose": -9, "verb_log": 0, "verb_disp": 0,
               # spend the whole budget: many preference matrices decode to one gait, so flat
               # generations and stalls are normal here, not signs of convergence
               "tolflatfitness": np.inf, "tolfun": 0.0, "tolfunhist": 0.0, "tolstagnation": np.inf, "tolx": 0.0}
    return cma.CMAEvolutionStrategy(np.zeros(dimension), SIGMA0, options)


def _evolve(problem: Problem, config: CMAESConfig, seed, progress):
    """Run pycma; returns (best preference matrix, best distance, best-so-far per generation, evaluations,
    interrupted)."""
    steps, n = problem.steps, problem.n_cirri
    s0, prm, rules = problem.initial_state(), problem.kernel_params(), problem.rules
    rng, no_draws = make_rng(seed), np.zeros(steps)
    legs = np.empty((config.population, steps), np.int64)
    gains = np.empty(config.population)
    best_prefs, best_gain, history, evaluations, interrupted = None, -np.inf, [], 0, False
    saved = np.random.get_state()  # pycma seeds and draws from numpy's global generator
    try:
        es = _strategy(steps * n, config, seed)
        while evaluations + config.population <= config.evaluations and not es.stop():  # whole generations
            candidates = es.ask()
            prefs = np.asarray(candidates).reshape(len(candidates), steps, n)
            decode_batch(prefs, s0, prm, rules.min_attached, rules.no_repeat, rng, False, no_draws, legs, gains)
            es.tell(candidates, (-gains).tolist())  # pycma minimises
            evaluations += len(candidates)
            i = int(np.argmax(gains))
            if gains[i] > best_gain:
                best_gain, best_prefs = float(gains[i]), prefs[i].copy()
            history.append(best_gain)
            if progress is not None:
                progress(evaluations, config.evaluations)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        np.random.set_state(saved)
    return best_prefs, best_gain, history, evaluations, interrupted


def cmaes_plan(problem: Problem, config: CMAESConfig | None = None, seed: int | None = 0, progress=None) -> Plan:
    """The best gait CMA-ES finds in ``config.evaluations`` evaluations, executed in the world."""
    config = config or CMAESConfig()
    t0 = time.perf_counter()
    prefs, best_gain, history, evaluations, interrupted = _evolve(problem, config, seed, progress)
    if prefs is None:  # stopped before the first generation was scored
        raise KeyboardInterrupt
    legs = np.empty((1, problem.steps), np.int64)
    rules = problem.rules
    decode_batch(prefs[None], problem.initial_state(), problem.kernel_params(), rules.min_attached,
                 rules.no_repeat, make_rng(seed), True, toggle_draws(problem.params, problem.steps, seed), legs,
                 np.empty(1))
    elapsed = time.perf_counter() - t0
    executed = legs[0][legs[0] != NO_LEG]
    extras = {"evaluations": evaluations, "generations": len(history), "best_evaluated": best_gain,
              "best_by_generation": history, "interrupted": interrupted}
    return execute(problem, "cmaes", asdict(config), executed + 1, seed, elapsed, extras)
