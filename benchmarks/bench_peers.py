"""Our DQN against the RL libraries people use, at equal env steps (issue 11's table).

    python benchmarks/bench_peers.py [--steps 100000] [--seed 0] [--skip ours,dqn,ppo]

Three learners, each with its library's defaults on ``walker/Euplotes-v0`` (200-step episodes,
standard start, x reward; one torch thread each):

* ours: ``walker train-dqn`` at its defaults through the Python API (``start_training`` +
  ``train_dqn``; ``--steps`` sets its episodes to ``ceil(steps / max_steps)``); the greedy
  100-step distance is that of the kept network (the best evaluation), masked as it trains;
* SB3 ``DQN("MlpPolicy", env, policy_kwargs={"net_arch": [128, 128]})``, unmasked (it cannot
  take masks): its forbidden commands are refused and charged (the env's default ``illegal``).
  Greedy 100-step distance masked at test time (argmax of its Q-values over the legal
  commands), and unmasked with how many of its 100 commands broke a rule (and were refused);
* sb3-contrib ``MaskablePPO("MlpPolicy", env)``, reading the env's ``action_masks()`` directly.

"wall" is the training call's wall time (SB3 ``learn``, our ``start_training`` + ``train_dqn``,
evaluations included), on whatever else the machine is running: compare rows of one run. SB3
rounds its steps up to whole rollouts (MaskablePPO: 2,048), ours to whole episodes.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
import torch

from gait_search.domain import Problem
from gait_search.reference import best_known
from walker.env import ENV_ID, EuplotesEnv

EPISODE_STEPS = 200
TEST_STEPS = 100


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def greedy(choose, steps: int = TEST_STEPS) -> tuple[float, int]:
    """Roll ``choose(obs, mask) -> action`` for ``steps`` from the standard start: (distance, rule breaks)."""
    env = EuplotesEnv(max_episode_steps=None)
    obs, info = env.reset(seed=0)
    breaks = 0
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(int(choose(obs, env.action_masks())))
        breaks += info["rule_broken"]
        if terminated:
            break
    return info["distance"], breaks


def run_ours(steps: int, seed: int) -> dict:
    from gait_search.dqn import DQNConfig, start_training, train_dqn

    default = DQNConfig()
    episodes = math.ceil(steps / default.max_steps)
    config = default if episodes == default.episodes else DQNConfig(episodes=episodes)
    t0 = time.perf_counter()
    result = train_dqn(start_training(Problem.make(TEST_STEPS), config, seed=seed))
    wall = time.perf_counter() - t0
    return {"name": "`walker train-dqn` (default)", "steps": result.episodes_done * config.max_steps, "wall": wall,
            "masked": result.best_eval_distance, "unmasked": None, "breaks": 0}


def _env():
    import gymnasium

    return gymnasium.make(ENV_ID, max_episode_steps=EPISODE_STEPS)


def run_sb3_dqn(steps: int, seed: int) -> dict:
    from stable_baselines3 import DQN

    model = DQN("MlpPolicy", _env(), policy_kwargs={"net_arch": [128, 128]}, seed=seed)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0

    def q_values(obs):
        with torch.no_grad():
            return model.q_net(torch.as_tensor(obs[None], device=model.device)).cpu().numpy()[0]

    masked, _ = greedy(lambda obs, mask: np.argmax(np.where(mask, q_values(obs), -np.inf)))
    unmasked, breaks = greedy(lambda obs, mask: model.predict(obs, deterministic=True)[0])
    return {"name": 'SB3 `DQN("MlpPolicy", net_arch=[128,128])`', "steps": model.num_timesteps, "wall": wall,
            "masked": masked, "unmasked": unmasked, "breaks": breaks}


def run_maskable_ppo(steps: int, seed: int) -> dict:
    from sb3_contrib import MaskablePPO

    model = MaskablePPO("MlpPolicy", _env(), seed=seed)
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    masked, breaks = greedy(lambda obs, mask: model.predict(obs, action_masks=mask, deterministic=True)[0])
    assert breaks == 0, "MaskablePPO broke a rule with masks"
    return {"name": "sb3-contrib `MaskablePPO` (reads `action_masks()`)", "steps": model.num_timesteps,
            "wall": wall, "masked": masked, "unmasked": None, "breaks": 0}


RUNS = {"ours": run_ours, "dqn": run_sb3_dqn, "ppo": run_maskable_ppo}


def main() -> None:
    from gait_search.dqn import DQNConfig

    default = DQNConfig()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=default.episodes * default.max_steps,
                    help="env steps per learner (default: our DQN's default budget)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip", default="", help="comma-separated learners to leave out: ours, dqn, ppo")
    args = ap.parse_args()
    if args.steps < 1:
        raise SystemExit("bench_peers: error: --steps must be >= 1")
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    if skip - set(RUNS):
        raise SystemExit(f"bench_peers: error: unknown learner(s) in --skip: {', '.join(sorted(skip - set(RUNS)))}")
    torch.set_num_threads(1)
    best = best_known(Problem.make(TEST_STEPS))[0]
    rows = []
    for key, run in RUNS.items():
        if key in skip:
            continue
        _say(f"bench_peers: training {key} for {args.steps:,} env steps ...")
        rows.append(run(args.steps, args.seed))
        _say(f"bench_peers: {key} done in {rows[-1]['wall']:.1f} s")

    print(f"## Peers at about {args.steps:,} env steps each (seed {args.seed}, {os.cpu_count()} CPUs, "
          f"1 torch thread)\n")
    print(f"| | steps | wall | greedy {TEST_STEPS}-step distance (masked) | unmasked: distance, rule breaks |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        unmasked = "" if r["unmasked"] is None else \
            f"{r['unmasked']:.2f}, {r['breaks']} of {TEST_STEPS} refused"
        print(f"| {r['name']} | {r['steps']:,} | {r['wall']:.0f} s | {r['masked']:.2f} "
              f"({r['masked'] / best:.1%}) | {unmasked} |")
    print(f"\nbest known {TEST_STEPS}-step distance: {best:.4f}. Unmasked, a forbidden command is refused "
          f"(a command-free step) and charged {EuplotesEnv().core.refusal_penalty:g}.")


if __name__ == "__main__":
    main()
