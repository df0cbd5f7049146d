"""Train the value network offline: ``python -m gait_search.value.train --seed 0``.

Data: on larson14 (the default layout and physics, reliable commands), the states of width-32 beam
gaits for several horizons and seeds, plus short random legal detours from them (so the value has
seen states the search visits but a good gait avoids). Target of a state with ``L`` steps left:
``(G - committed) / L``, where ``G`` is the exact return of the lag-aware greedy completion from it
over the ``L`` steps (the incumbent's completion, :func:`gait_search.mcts.incumbent.complete_plan`),
an achievable return, and ``committed`` is the part no command can change. The network
(:mod:`.net`) is fitted by full-batch Adam on the mean squared error, in numpy; every random choice
(detours, initial weights) comes from ``--seed``, so a seed gives the same weights, byte for byte.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gait_search.beam import beam_search
from gait_search.configs import MCTSConfig
from gait_search.domain import NO_COMMAND, Problem, domain_committed, domain_execute, domain_legal_commands
from gait_search.mcts.driver import scratch_for, settings_for
from gait_search.mcts.incumbent import COMPLETION_WINDOW, UNPLANNED, complete_plan
from gait_search.rng import make_rng
from gait_search.value.net import DEFAULT_MODEL, ValueNet, features_into, forward, n_features, placeholder, save

HORIZONS = (20, 40, 60, 80, 100)
BEAM_WIDTH = 32
DETOURS = 3  # random detours per visited state
DETOUR_MAX = 4  # commands in a detour: 1 .. DETOUR_MAX
HIDDEN = 64
LEARNING_RATE = 3e-3
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def _sample(problem: Problem, state, prev: int, steps_left: int, inv_len, rim, obs, tie_rng, cfg, scratch):
    """(features, target) of ``state`` (after the command ``prev``) with ``steps_left`` to go."""
    prm = problem.kernel_params()
    plan = np.full(steps_left, UNPLANNED, np.int64)
    rings = np.empty((COMPLETION_WINDOW + 1, state.shape[0])), np.empty(COMPLETION_WINDOW + 1)  # (played states, gains)
    greedy = complete_plan(state, 0, prev, plan, 0, prm, cfg._replace(horizon=steps_left), tie_rng, scratch, *rings,
                           np.zeros(1, np.int64))
    x = np.empty(n_features(problem.n_cirri))
    features_into(state, prev, steps_left, inv_len, rim, prm, obs, x)
    if not np.isfinite(greedy):
        return None
    return x, (greedy - domain_committed(state, prm, steps_left)) / steps_left


def dataset(seed: int, gait_seeds: int, horizons=HORIZONS, width: int = BEAM_WIDTH, detours: int = DETOURS,
            progress=None):
    """Features (B, F) and targets (B,) from beam gaits of ``gait_seeds`` seeds per horizon."""
    rng, tie_rng = np.random.default_rng(seed), make_rng(seed, 1)
    xs, ys = [], []
    jobs = [(h, s) for h in horizons for s in range(gait_seeds)]
    for done, (horizon, gait_seed) in enumerate(jobs):
        problem = Problem.make(horizon)
        prm, rules = problem.kernel_params(), problem.rules
        inv_len, rim = 1.0 / problem.params.detachment_length, 0.5 * problem.geometry.span
        obs = np.empty(n_features(problem.n_cirri) - 1, np.float32)
        cfg, scratch = settings_for(problem, MCTSConfig()), scratch_for(problem, tuple(placeholder()))
        legal = np.empty(problem.n_cirri, np.int64)  # one leg per step: at most N legal commands
        reliable = np.zeros(problem.n_cirri)  # every toggle succeeds
        commands = beam_search(problem, width, seed=gait_seed).commands
        state, prev = problem.initial_state(), NO_COMMAND
        for t, command in enumerate(commands):
            for _ in range(detours if t else 1):  # the states beside the gait
                s, p, u = state.copy(), prev, t
                for _ in range(int(rng.integers(0, DETOUR_MAX + 1)) if t else 0):
                    count = domain_legal_commands(s, p, rules.min_attached, rules.no_repeat, rules.max_legs,
                                                  rules.allow_empty, legal) if u < horizon - 1 else 0
                    if count == 0:
                        break
                    p = int(rng.choice(legal[:count]))
                    domain_execute(s, p, reliable, prm)
                    u += 1
                pair = _sample(problem, s, p, horizon - u, inv_len, rim, obs, tie_rng, cfg, scratch)
                if pair is not None:
                    xs.append(pair[0])
                    ys.append(pair[1])
            domain_execute(state, int(command), reliable, prm)
            prev = int(command)
        if progress is not None:
            progress(done + 1, len(jobs))
    return np.array(xs), np.array(ys)


def fit(x: np.ndarray, y: np.ndarray, seed: int, epochs: int, hidden: int = HIDDEN) -> ValueNet:
    """Full-batch Adam on the mean squared error of :func:`gait_search.value.net.forward`."""
    rng = np.random.default_rng([seed, 1])
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale = np.where(scale > 1e-9, scale, 1.0)
    z = (x - mean) / scale
    f = x.shape[1]
    params = [rng.normal(0, 1 / np.sqrt(f), (f, hidden)), np.zeros(hidden),
              rng.normal(0, 1 / np.sqrt(hidden), (hidden, hidden)), np.zeros(hidden),
              rng.normal(0, 1 / np.sqrt(hidden), hidden), np.array([y.mean()])]
    moments = [(np.zeros_like(p), np.zeros_like(p)) for p in params]
    b1, b2 = ADAM_BETAS
    for epoch in range(1, epochs + 1):
        w1, c1, w2, c2, w3, c3 = params
        h1 = np.tanh(z @ w1 + c1)
        h2 = np.tanh(h1 @ w2 + c2)
        err = (h2 @ w3 + c3[0] - y) * (2.0 / len(y))
        g_h2 = np.outer(err, w3) * (1 - h2 ** 2)
        g_h1 = (g_h2 @ w2.T) * (1 - h1 ** 2)
        grads = [z.T @ g_h1, g_h1.sum(0), h1.T @ g_h2, g_h2.sum(0), h2.T @ err, np.array([err.sum()])]
        for p, g, (m, v) in zip(params, grads, moments):
            m[...] = b1 * m + (1 - b1) * g
            v[...] = b2 * v + (1 - b2) * g * g
            p -= LEARNING_RATE * (m / (1 - b1 ** epoch)) / (np.sqrt(v / (1 - b2 ** epoch)) + ADAM_EPS)
    return ValueNet(mean, scale, *params)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gait-seeds", type=int, default=4, help="beam gaits per horizon (seeds 0..N-1)")
    ap.add_argument("--horizons", default=",".join(map(str, HORIZONS)))
    ap.add_argument("--epochs", type=int, default=3000)
    ap.add_argument("--out", default=str(DEFAULT_MODEL))
    args = ap.parse_args(argv)
    horizons = tuple(int(h) for h in args.horizons.split(","))
    t0 = time.perf_counter()
    x, y = dataset(args.seed, args.gait_seeds, horizons,
                   progress=lambda d, n: print(f"\rgaits {d}/{n}", end="", flush=True))
    held = np.arange(len(y)) % 10 == 0  # every tenth sample is held out to report the fit honestly
    net = fit(x[~held], y[~held], args.seed, args.epochs)
    rmse = lambda m: float(np.sqrt(np.mean((forward(net, x[m]) - y[m]) ** 2)))  # noqa: E731
    command = (f"python -m gait_search.value.train --seed {args.seed} --gait-seeds {args.gait_seeds} "
               f"--horizons {args.horizons} --epochs {args.epochs}")
    save(net, args.out, command=command, samples=len(y), train_rmse=rmse(~held), held_out_rmse=rmse(held),
         target_sd=float(y.std()))
    print(f"\n{len(y)} samples (target sd {y.std():.4f} per step), rmse train {rmse(~held):.4f}, "
          f"held out {rmse(held):.4f}; {time.perf_counter() - t0:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
