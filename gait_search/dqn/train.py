"""The training loop of the masked Double DQN, in one function: :func:`train_dqn`, for either head.

CleanRL's ``dqn.py`` shape: one straight loop over environment steps, every hyperparameter in
:class:`~gait_search.dqn.config.DQNConfig`, CleanRL's TensorBoard tags. What depends on one leg
or several legs per command is the head's (:mod:`gait_search.dqn.heads`): how Q-values become
actions, how it explores, and its TD loss; everything else here is the same for both.

The walkers of the batched env run in rounds: each round starts ``n_envs`` episodes together
(a share of them from random modes) and steps them until every one has ended. Each step picks
epsilon-greedy legal actions (the head's), stores the transitions (linked per walker, for
n-step returns) and takes a gradient step every ``train_every`` stored transitions (the learning
rate decays linearly over the episodes; the target network is copied or Polyak-averaged); each
finished round logs its episodes, runs the greedy evaluation every ``eval_every`` episodes
(keeping the best network) and checkpoints every ``checkpoint_every`` episodes. Ctrl-C stops at
the next step, even inside a round: the checkpoint then holds the round in progress, and
:func:`gait_search.dqn.load_checkpoint` continues it to the same weights as an uninterrupted run.

>>> from gait_search.domain import Problem
>>> from gait_search.dqn import DQNConfig, start_training, train_dqn
>>> state = start_training(Problem.make(100), DQNConfig(episodes=4, eval_every=2), seed=0)  # doctest: +SKIP
>>> train_dqn(state, "outputs/dqn").best_eval_distance                                       # doctest: +SKIP
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from gait_search.domain import Problem
from gait_search.dqn.checkpoint import CHECKPOINT_NAME, save_checkpoint
from gait_search.dqn.logs import CSV_NAME, TensorBoardLog, write_training_csv
from gait_search.dqn.model_io import MODEL_NAME, greedy_rollout, save_model
from gait_search.dqn.network import torch_threads
from gait_search.dqn.plots import TRAINING_PNG, plot_training
from gait_search.dqn.state import TrainingState


@dataclass
class TrainResult:
    """What a training run returns.

    Attributes:
        best_eval_distance, best_episode: the best greedy evaluation and the episode it followed.
        episodes_done: episodes finished (fewer than configured when interrupted).
        interrupted: stopped by Ctrl-C.
        seconds: wall time of the training loop (all sessions of the run together).
        history: one dict per finished episode (the rows of ``training.csv``).
        visits: gait state -> how many steps the training walkers spent in it.
    """

    best_eval_distance: float
    best_episode: int
    episodes_done: int
    interrupted: bool
    seconds: float
    history: list[dict]
    visits: dict[int, int] = field(default_factory=dict)
    checkpoint_current: bool = True  # False: a second Ctrl-C; checkpoint.pt is the last periodic one (if any)


def train_dqn(state: TrainingState, out_dir: str | Path | None = None, progress: Callable | None = None,
              on_step: Callable | None = None, tensorboard: str | Path | None = None) -> TrainResult:
    """Train ``state`` to ``config.episodes`` episodes (continuing from where a checkpoint left off).

    With ``out_dir`` the checkpoint (every ``checkpoint_every`` episodes and on Ctrl-C),
    ``model.pt``, ``training.csv`` and ``training.png`` are written there; with ``tensorboard``
    CleanRL's scalars go to that folder (:class:`~gait_search.dqn.logs.TensorBoardLog`).
    ``progress(episode, total, info)`` is called after every round (``info``: epsilon and the last
    and best evaluations); ``on_step(state)`` after every step (tests use it to interrupt).
    Ctrl-C stops at the next step boundary: the result says ``interrupted``.
    """
    cfg, at = state.config, state.schedule
    out = Path(out_dir) if out_dir is not None else None
    board = TensorBoardLog(tensorboard, cfg.to_dict(), at.total_steps) if tensorboard is not None else None
    interrupted = hard = False
    t0 = time.perf_counter()
    try:
        with torch_threads(cfg.threads), _CtrlC() as stop:
            while at.episode < cfg.episodes:
                if state.obs is None:  # a new round: n_envs episodes, some from random modes
                    random_rows = state.start_rng.random(cfg.n_envs) < cfg.random_start
                    options = {"random_modes": random_rows.tolist(),
                               "random_heading": [float(cfg.random_heading) if r else 0.0 for r in random_rows]}
                    state.obs, info = state.env.reset(seed=None if at.env_started else at.env_seed, options=options)
                    at.env_started = True
                    state.mask = info["action_mask"]
                    state.visits.add(info["gait_state"])
                    at.round_step = 0
                    state.last_slot[:] = -1
                    # a walker with no legal command at the start sits the round out
                    state.alive = ~state.env.dead_ends() | (not cfg.masked)
                    state.round_returns[:] = 0.0
                    at.round_loss_sum, at.round_q_sum, at.round_loss_n = 0.0, 0.0, 0
                    at.round_epsilon = cfg.epsilon(at.episode)
                    for group in state.optimizer.param_groups:
                        group["lr"] = cfg.learning_rate_at(at.episode)
                round_over = False
                while not round_over:  # one step of every walker of the round: act, store, learn
                    legal = state.mask.astype(bool) if cfg.masked else np.ones_like(state.mask, dtype=bool)
                    actions = state.head.act(state.online, state.obs, legal, at.round_epsilon, state.explore_rng)
                    nxt, rew, term, trunc, info = state.env.step(state.head.env_actions(actions))
                    rows = np.flatnonzero(state.alive)
                    nmask = info["action_mask"].astype(bool)
                    if rows.size == cfg.n_envs:
                        state.last_slot[:] = state.buffer.add_batch(state.obs, actions, rew, term.astype(np.float32),
                                                                    nxt, nmask, state.last_slot)
                        state.visits.add(info["gait_state"])
                    else:  # walkers whose episode ended earlier in this round are ignored
                        state.last_slot[rows] = state.buffer.add_batch(
                            state.obs[rows], actions[rows], rew[rows], term[rows].astype(np.float32), nxt[rows],
                            nmask[rows], state.last_slot[rows])
                        state.visits.add(info["gait_state"][rows])
                    state.round_returns[rows] += rew[rows]
                    before = at.total_steps
                    at.total_steps += rows.size
                    if len(state.buffer) >= max(cfg.learning_starts, cfg.batch_size):
                        for _ in range(at.total_steps // cfg.train_every - before // cfg.train_every):
                            loss, q_mean = _gradient_step(state)
                            at.round_loss_sum += loss
                            at.round_q_sum += q_mean
                            at.round_loss_n += 1
                    state.obs, state.mask = nxt, info["action_mask"]
                    at.round_step += 1
                    if board is not None:
                        for b in np.flatnonzero(state.alive & (term | trunc)):
                            board.episode(float(state.round_returns[b]), at.total_steps)
                    state.alive = state.alive & ~(term | trunc)
                    round_over = not state.alive.any()
                    if on_step is not None:
                        on_step(state)
                    if stop.flag:
                        break
                if stop.flag and not round_over:  # the checkpoint keeps the round in progress
                    interrupted = True
                    break
                # the round is over: log its episodes, evaluate and checkpoint when due
                loss = at.round_loss_sum / at.round_loss_n if at.round_loss_n else float("nan")
                if board is not None:
                    board.round(loss, at.round_q_sum / max(at.round_loss_n, 1), at.total_steps,
                                time.perf_counter() - t0)
                first = at.episode
                for b in range(cfg.n_envs):
                    if at.episode >= cfg.episodes:
                        break
                    at.episode += 1
                    row = {"episode": at.episode, "return": float(state.round_returns[b]), "loss": loss,
                           "epsilon": at.round_epsilon, "eval_distance": None}
                    if at.episode % cfg.eval_every == 0 or at.episode == cfg.episodes:
                        row["eval_distance"] = _evaluate(state)
                    state.history.append(row)
                    if board is not None and row["eval_distance"] is not None:
                        board.evaluation(row["eval_distance"], at.total_steps)
                state.obs = None
                if progress is not None:
                    last = f"eval {at.last_eval:.3f}, best {at.best_eval:.3f}" if at.last_eval is not None \
                        else "eval -"
                    progress(at.episode, cfg.episodes, f"ε {cfg.epsilon(at.episode):.3f}, {last}")
                if out is not None and at.episode // cfg.checkpoint_every > first // cfg.checkpoint_every:
                    save_checkpoint(state, out / CHECKPOINT_NAME)
                if stop.flag:
                    interrupted = True
                    break
    except KeyboardInterrupt:  # a second Ctrl-C (or one outside the main thread): the state may be
        interrupted = hard = True  # mid-update, so the last periodic checkpoint is kept as it is
    finally:
        at.seconds += time.perf_counter() - t0
        if board is not None:
            board.close()
    if out is not None:
        if (interrupted and not hard) or at.episode >= cfg.episodes:
            save_checkpoint(state, out / CHECKPOINT_NAME)
        save_model(state, out / MODEL_NAME)
        write_training_csv(state.history, out / CSV_NAME)
        plot_training(state.history, out / TRAINING_PNG, best_known=_best_known(state.problem, cfg.eval_steps))
    return TrainResult(at.best_eval, at.best_episode, at.episode, interrupted, at.seconds, list(state.history),
                       state.visits.as_dict(), checkpoint_current=not hard)


def _gradient_step(state: TrainingState) -> tuple[float, float]:
    """One Adam step on a replayed batch (Huber loss on the head's n-step TD targets); returns the
    loss and the mean Q of the batch's actions."""
    cfg = state.config
    obs, act, rew, term, nxt, nmask, discount = state.buffer.sample_n_step(state.replay_rng, cfg.batch_size,
                                                                           cfg.n_step, cfg.gamma)
    if not cfg.masked:
        nmask = np.ones_like(nmask)
    q, target = state.head.q_and_target(state.online, state.target, obs, act, rew, term, nxt, nmask, discount, cfg)
    loss = nn.functional.smooth_l1_loss(q, target)
    state.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.grad_clip > 0:
        nn.utils.clip_grad_norm_(state.online.parameters(), cfg.grad_clip)
    state.optimizer.step()
    state.schedule.updates += 1
    if state.schedule.updates % cfg.target_update == 0:
        if cfg.tau >= 1.0:
            state.target.load_state_dict(state.online.state_dict())
        else:
            with torch.no_grad():
                for t, o in zip(state.target.parameters(), state.online.parameters()):
                    t.lerp_(o, cfg.tau)
    return float(loss.detach()), float(q.detach().mean())


def _evaluate(state: TrainingState) -> float:
    """Greedy distance over ``eval_steps`` from the standard start; keeps the best network."""
    cfg, at = state.config, state.schedule
    _, distance, _ = greedy_rollout(state.online, state.head, state.problem, cfg.eval_steps, cfg.noop,
                                    seed=state.seed)
    at.last_eval = distance
    if distance > at.best_eval:
        at.best_eval, at.best_episode = distance, at.episode
        state.best_state = {k: v.clone() for k, v in state.online.state_dict().items()}
    return distance


def _best_known(problem: Problem, steps: int) -> float | None:
    from gait_search.reference import best_known

    known = best_known(Problem(problem.geometry, problem.params, problem.rules, steps))
    return known[0] if known else None


class _CtrlC:
    """SIGINT -> a flag the training loop polls (a second Ctrl-C interrupts at once)."""

    def __init__(self):
        self.flag = False
        self._old = None

    def _handler(self, signum, frame):
        if self.flag:
            raise KeyboardInterrupt
        self.flag = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False
