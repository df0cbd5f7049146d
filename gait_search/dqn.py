"""A masked Double DQN that learns to walk the cirrus walker (``walker train-dqn`` / ``play-dqn``).

The study's DQN (two hidden layers of 128, ReLU; epsilon from 1.0 to 0.05; replay buffer; target
network) saw only the 14 modes and the heading and learned to toggle one cirrus forever. This one
trains on the Markov observation of :class:`walker.env.EuplotesEnv` (modes, stretches, heading,
previous command, pending motion) with the gait rules as an action mask, Double DQN targets, and
a periodic greedy evaluation from the standard start; the network of the best evaluation is the
one kept (``model.pt``).

Torch is imported by this module only (``import gait_search.dqn`` imports it; nothing else in the
package does at module level).

>>> from gait_search.domain import Problem
>>> trainer = DQNTrainer(Problem.make(100), DQNConfig(episodes=4, eval_every=2), seed=0)  # doctest: +SKIP
>>> result = trainer.train("outputs/dqn")                                                # doctest: +SKIP
>>> result.best_eval_distance                                                             # doctest: +SKIP
"""

from __future__ import annotations

import csv
import io as _io
import json
import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

import walker
from walker import io as wio
from gait_search.results import geometry_record
from walker.env import EuplotesEnv, EuplotesVectorEnv
from walker.errors import WalkerInputError
from walker.gait import GaitRules
from walker.geometry import parse_geometry
from walker.params import WalkerParams
from gait_search.domain import Problem
from gait_search.replay import ReplayBuffer

MODEL_FORMAT = "walker-dqn-model/1"
CHECKPOINT_FORMAT = "walker-dqn-checkpoint/1"
CHECKPOINT_NAME = "checkpoint.pt"
MODEL_NAME = "model.pt"
CSV_NAME = "training.csv"
PNG_NAME = "training.png"
CSV_COLUMNS = ("episode", "return", "loss", "epsilon", "eval_distance")


@dataclass(frozen=True)
class DQNConfig:
    """Every hyperparameter of the DQN trainer (defaults: what ``walker train-dqn`` uses).

    Network and learning:
        hidden: sizes of the hidden layers (ReLU); the study's two layers of 128.
        gamma: discount. A command moves the cell two steps later, so gamma must reach a few steps
            ahead; 0.7 (weight 0.5 two steps on) learned as well as 0.9 with a steadier greedy
            evaluation, while 0.95 was unstable (measured on this machine).
        learning_rate: Adam step size.
        batch_size: transitions per gradient step.
        buffer_size: replay capacity (transitions).
        learning_starts: transitions stored before the first gradient step.
        train_every: environment steps (of all walkers together) per gradient step.
        target_update: gradient steps between copies of the online network into the target network.
        double: Double DQN targets (argmax of the masked online Q, value of the target network);
            False gives the classic max of the masked target Q.
        reward_scale: rewards (raw x-displacements, ~0.2 per step at best) are multiplied by this
            for learning; every distance logged or reported is raw.
        grad_clip: gradient norm clip (0 = none); the loss is Huber.

    Exploration and episodes:
        episodes: training episodes (the study's 500).
        max_steps: steps per training episode.
        epsilon_start, epsilon_end: epsilon-greedy, linear over episodes...
        epsilon_decay_episodes: ...from the first to this episode (None: over all ``episodes``),
            then ``epsilon_end``. Exploration draws uniformly among the legal commands.
        n_envs: walkers stepped together by the batched vector env (an episode each).
        random_start: probability that an episode starts from random modes (uniform among those
            with ``min_attached`` cirri attached) instead of the standard start.
        random_heading: random episodes also start at a heading uniform in [-a, a] (radians).
        noop: add the no-op action (``Discrete(N + 1)``).
        masked: apply the gait rules as an action mask (selection and targets). False trains the
            study's way: no mask, ``penalty`` for a rule-breaking step.
        penalty: the study's penalty (used when ``masked`` is False; the study's value is 5).

    Evaluation, logs, speed:
        eval_every: greedy evaluation every this many episodes (distance over ``eval_steps``
            steps from the standard start, gait rules on); the best evaluation's network is kept.
        eval_steps: steps of the greedy evaluation.
        checkpoint_every: checkpoint every this many episodes (and on Ctrl-C).
        threads: torch CPU threads during training (1: fastest for this small net, and reproducible).
    """

    episodes: int = 500
    max_steps: int = 200
    hidden: tuple[int, ...] = (128, 128)
    gamma: float = 0.7
    learning_rate: float = 1e-3
    batch_size: int = 64
    buffer_size: int = 50_000
    learning_starts: int = 1_000
    train_every: int = 8
    target_update: int = 250
    double: bool = True
    reward_scale: float = 10.0
    grad_clip: float = 10.0
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_episodes: int | None = None
    n_envs: int = 8
    random_start: float = 0.5
    random_heading: float = 0.0
    noop: bool = False
    masked: bool = True
    penalty: float = 5.0
    eval_every: int = 10
    eval_steps: int = 100
    checkpoint_every: int = 50
    threads: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        ints = {"episodes": 1, "max_steps": 1, "batch_size": 1, "buffer_size": 1, "learning_starts": 0,
                "train_every": 1, "target_update": 1, "n_envs": 1, "eval_every": 1, "eval_steps": 1,
                "checkpoint_every": 1, "threads": 1}
        for name, low in ints.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise WalkerInputError(f"{name} must be an integer >= {low}, not {v!r}")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise WalkerInputError(f"hidden must be one or more positive layer sizes, not {self.hidden!r}")
        if self.epsilon_decay_episodes is not None and self.epsilon_decay_episodes < 1:
            raise WalkerInputError(f"epsilon_decay_episodes must be >= 1, not {self.epsilon_decay_episodes}")
        checks = {"gamma": (0.0, 1.0), "epsilon_start": (0.0, 1.0), "epsilon_end": (0.0, 1.0),
                  "random_start": (0.0, 1.0)}
        for name, (lo, hi) in checks.items():
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and lo <= v <= hi):
                raise WalkerInputError(f"{name} must lie in [{lo}, {hi}], not {v!r}")
        for name in ("learning_rate", "reward_scale"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise WalkerInputError(f"{name} must be a positive number, not {v!r}")
        for name in ("grad_clip", "penalty", "random_heading"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise WalkerInputError(f"{name} must be a number >= 0, not {v!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @staticmethod
    def from_dict(d: dict) -> "DQNConfig":
        known = {f.name for f in fields(DQNConfig)}
        unknown = set(d) - known
        if unknown:
            raise WalkerInputError(f"unknown DQN setting(s): {', '.join(sorted(unknown))}")
        return DQNConfig(**d)

    def epsilon(self, episode: int) -> float:
        """Epsilon of 0-based ``episode``: linear from start to end over the decay episodes."""
        span = self.epsilon_decay_episodes or self.episodes
        if span <= 1:
            return self.epsilon_end
        frac = min(episode / (span - 1), 1.0)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)


# -- the network ----------------------------------------------------------------------------------

class QNetwork(nn.Module):
    """An MLP from observations to one Q-value per action (the study's: 128-128, ReLU)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden=(128, 128)):
        super().__init__()
        layers: list[nn.Module] = []
        width = obs_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, n_actions))
        self.net = nn.Sequential(*layers)
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


@contextmanager
def _threads(n: int):
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def masked_greedy(q: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per row, the first action of highest Q among the allowed ones (rows: (B, A) arrays)."""
    qm = np.where(mask.astype(bool), q, -np.inf)
    return qm.argmax(axis=1)


def td_targets(online_next: torch.Tensor, target_next: torch.Tensor, reward: torch.Tensor, terminal: torch.Tensor,
               next_mask: torch.Tensor, gamma: float, reward_scale: float = 1.0, double: bool = True) -> torch.Tensor:
    """Masked (Double) DQN targets ``scale * r + gamma * (1 - terminal) * V(s')``.

    Double DQN: ``V(s') = Q_target(s', argmax over the allowed a of Q_online(s', a))``; otherwise the
    max over the allowed actions of ``Q_target(s', .)``. Forbidden actions count as ``-inf`` in both;
    a next state with no allowed action (or a terminal one) has value 0.
    """
    any_legal = next_mask.any(dim=1)
    if double:
        a_star = online_next.masked_fill(~next_mask, -math.inf).argmax(dim=1, keepdim=True)
        v = target_next.gather(1, a_star).squeeze(1)
    else:
        v = target_next.masked_fill(~next_mask, -math.inf).max(dim=1).values
    v = torch.where(any_legal, v, torch.zeros_like(v))
    return reward * reward_scale + gamma * (1.0 - terminal) * v


# -- environments of a problem ------------------------------------------------------------------------

def problem_record(problem: Problem) -> dict:
    """What a model or checkpoint stores of its problem (the layout as text: self-contained)."""
    return {"geometry": geometry_record(problem.geometry), "params": problem.params.to_dict(),
            "rules": problem.rules.to_dict(), "steps": problem.steps}


def problem_from_record(rec: dict, source: str) -> Problem:
    try:
        g = rec["geometry"]
        geometry = parse_geometry(g["text"], f"{source}[geometry]", g.get("name"))
        return Problem(geometry, WalkerParams(**rec["params"]), GaitRules(**rec["rules"]), int(rec["steps"]))
    except (KeyError, TypeError) as exc:
        raise WalkerInputError(f"{source}: bad problem record ({exc})") from None


def _env_rules(problem: Problem, config: DQNConfig) -> tuple[GaitRules, float]:
    """Rules and penalty the training env applies."""
    return problem.rules, (0.0 if config.masked else config.penalty)


def make_eval_env(problem: Problem, noop: bool) -> EuplotesEnv:
    """The greedy-evaluation env: standard start, x reward, the problem's rules, no time limit."""
    return EuplotesEnv(problem.geometry, problem.params, problem.rules, noop=noop, max_episode_steps=None)


def greedy_rollout(net: QNetwork, problem: Problem, steps: int, noop: bool, masked: bool = True,
                   seed: int | None = 0) -> tuple[list[int], float, int]:
    """Run the greedy policy ``steps`` steps from the standard start.

    Returns ``(legs, distance, rule_breaks)``: 1-based legs (0 = no-op), x(T) - x(0), and how many
    commands broke a gait rule (always 0 when ``masked``). ``seed`` drives failed toggles when
    ``p_switch < 1`` (the same draws :func:`gait_search.plan.execute` replays with).
    """
    env = make_eval_env(problem, noop)
    obs, info = env.reset(seed=seed)
    n = problem.n_cirri
    legs, breaks = [], 0
    with torch.no_grad():
        for _ in range(steps):
            q = net(torch.from_numpy(obs[None])).numpy()
            mask = info["action_mask"][None] if masked else np.ones((1, env.action_space.n), np.int8)
            a = int(masked_greedy(q, mask)[0])
            if not mask[0, a]:  # masked and nothing legal: cannot happen with N >= 4
                break
            obs, _, terminated, _, info = env.step(a)
            breaks += int(info["rule_broken"])
            legs.append(a + 1 if a < n else 0)
            if terminated:
                break
    return legs, float(info["distance"]), breaks


# -- results -------------------------------------------------------------------------------------------

@dataclass
class TrainResult:
    """What a training run returns.

    Attributes:
        best_eval_distance, best_episode: the best greedy evaluation and the episode it followed.
        episodes_done: episodes finished (fewer than configured when interrupted).
        interrupted: stopped by Ctrl-C (a checkpoint was written).
        seconds: wall time of the training loop (this session).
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


class _Interrupt:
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


def _to_saveable(obj):
    """numpy arrays -> tensors (so torch.load(weights_only=True) reads them back)."""
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(obj))
    if isinstance(obj, dict):
        return {k: _to_saveable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_saveable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _from_saveable(obj):
    if isinstance(obj, torch.Tensor):
        return obj.numpy()
    if isinstance(obj, dict):
        return {k: _from_saveable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_from_saveable(v) for v in obj]
    return obj


def _atomic_torch_save(obj, path: Path) -> Path:
    with wio.atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


def _torch_load(path: str | Path, what: str) -> dict:
    p = Path(path)
    if p.is_dir():
        raise WalkerInputError(f"{p}: is a folder, not a {what} file")
    try:
        data = torch.load(p, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise WalkerInputError(f"{p}: no such {what} file") from None
    except OSError as exc:
        raise WalkerInputError(f"{p}: cannot read {what} file ({exc.strerror or exc})") from None
    except Exception as exc:  # pickle/zip errors of a garbage file
        raise WalkerInputError(f"{p}: not a {what} file ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise WalkerInputError(f"{p}: not a {what} file")
    return data


# -- the trainer -----------------------------------------------------------------------------------------

class DQNTrainer:
    """Masked Double DQN on the batched walker env, reproducible from one seed.

    Args:
        problem: layout, physics and gait rules (``problem.steps`` is ignored: the greedy
            evaluation runs ``config.eval_steps`` steps).
        config: hyperparameters.
        seed: seeds torch (network initialisation), the envs' random starts, exploration and
            replay sampling.
    """

    def __init__(self, problem: Problem, config: DQNConfig | None = None, seed: int = 0):
        self.config = config = config or DQNConfig()
        self.problem = problem
        self.seed = int(seed)
        rules, penalty = _env_rules(problem, config)
        self.env = EuplotesVectorEnv(config.n_envs, problem.geometry, problem.params, rules, noop=config.noop,
                                     penalty=penalty, max_episode_steps=config.max_steps)
        self.n = problem.n_cirri
        self.obs_dim = self.env.single_observation_space.shape[0]
        self.n_actions = int(self.env.single_action_space.n)
        ss = np.random.SeedSequence(self.seed)
        env_ss, explore_ss, replay_ss, start_ss = ss.spawn(4)
        self.env_seed = int(env_ss.generate_state(1)[0])
        self.explore_rng = np.random.default_rng(explore_ss)
        self.replay_rng = np.random.default_rng(replay_ss)
        self.start_rng = np.random.default_rng(start_ss)
        with _threads(config.threads), torch.random.fork_rng(devices=[]):  # leaves torch's global seed alone
            torch.manual_seed(self.seed)
            self.online = QNetwork(self.obs_dim, self.n_actions, config.hidden)
            self.target = QNetwork(self.obs_dim, self.n_actions, config.hidden)
        self.target.load_state_dict(self.online.state_dict())
        self.optimizer = _adam(self.online.parameters(), config.learning_rate)
        self.buffer = ReplayBuffer(config.buffer_size, self.obs_dim, self.n_actions)
        # schedule position and running state (all of it goes into checkpoints)
        self.episode = 0            # episodes finished
        self.total_steps = 0        # transitions stored
        self.updates = 0            # gradient steps
        self.round_step = 0         # step inside the current round of n_envs episodes
        self.round_returns = np.zeros(config.n_envs)
        self.alive = np.ones(config.n_envs, np.bool_)
        self.round_loss_sum = 0.0
        self.round_loss_n = 0
        self.round_epsilon = config.epsilon(0)
        self.obs: np.ndarray | None = None
        self.mask: np.ndarray | None = None
        self.history: list[dict] = []
        self.best_eval = -math.inf
        self.best_episode = 0
        self.best_state = {k: v.clone() for k, v in self.online.state_dict().items()}
        self.best_legs: list[int] = []
        self.last_eval: float | None = None
        self.env_started = False
        self.visit_counts = np.zeros(1 << self.n, np.int64) if self.n <= 24 else None
        self.visit_dict: dict[int, int] = {}
        self.seconds = 0.0

    # -- acting ------------------------------------------------------------------------------------------
    def _legal(self, mask: np.ndarray) -> np.ndarray:
        return mask.astype(bool) if self.config.masked else np.ones_like(mask, dtype=bool)

    def _act(self, obs: np.ndarray, mask: np.ndarray, epsilon: float) -> np.ndarray:
        legal = self._legal(mask)
        with torch.no_grad():
            q = self.online(torch.from_numpy(obs)).numpy()
        actions = masked_greedy(q, legal)
        explore = self.explore_rng.random(len(actions)) < epsilon
        for b in np.flatnonzero(explore):
            choices = np.flatnonzero(legal[b])
            if choices.size:  # none: the walker's episode has ended, its action is ignored
                actions[b] = choices[self.explore_rng.integers(len(choices))]
        return actions

    def _start_round(self) -> None:
        cfg = self.config
        B = cfg.n_envs
        random_rows = self.start_rng.random(B) < cfg.random_start
        options = {"random_modes": random_rows.tolist(),
                   "random_heading": [float(cfg.random_heading) if r else 0.0 for r in random_rows]}
        seed = self.env_seed if not self.env_started else None
        self.obs, info = self.env.reset(seed=seed, options=options)
        self.env_started = True
        self.mask = info["action_mask"]
        self._count(info["gait_state"])
        self.round_step = 0
        self.alive = info["action_mask"][:, :self.n].any(axis=1) | bool(self.config.noop) | (not self.config.masked)
        self.round_returns[:] = 0.0
        self.round_loss_sum, self.round_loss_n = 0.0, 0
        self.round_epsilon = cfg.epsilon(self.episode)

    def _count(self, gait_states: np.ndarray) -> None:
        if self.visit_counts is not None:
            np.add.at(self.visit_counts, gait_states, 1)
        else:
            for g in gait_states.tolist():
                self.visit_dict[g] = self.visit_dict.get(g, 0) + 1

    # -- learning ------------------------------------------------------------------------------------------
    def _update(self) -> float:
        cfg = self.config
        obs, act, rew, term, nxt, nmask = self.buffer.sample(self.replay_rng, cfg.batch_size)
        if not cfg.masked:
            nmask = np.ones_like(nmask)
        obs_t = torch.from_numpy(obs)
        nxt_t = torch.from_numpy(nxt)
        both = self.online(torch.cat([obs_t, nxt_t]))  # one pass: Q(s, .) and the online Q(s', .)
        q = both[:cfg.batch_size].gather(1, torch.from_numpy(act)[:, None]).squeeze(1)
        with torch.no_grad():
            target = td_targets(both[cfg.batch_size:].detach(), self.target(nxt_t), torch.from_numpy(rew),
                                torch.from_numpy(term), torch.from_numpy(nmask), cfg.gamma, cfg.reward_scale,
                                cfg.double)
        loss = nn.functional.smooth_l1_loss(q, target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.online.parameters(), cfg.grad_clip)
        self.optimizer.step()
        self.updates += 1
        if self.updates % cfg.target_update == 0:
            self.target.load_state_dict(self.online.state_dict())
        return float(loss.detach())

    def _step(self) -> None:
        """One step of every walker of the round: act, store, learn."""
        cfg = self.config
        actions = self._act(self.obs, self.mask, self.round_epsilon)
        nxt, rew, term, trunc, info = self.env.step(actions)
        alive = self.alive
        rows = np.flatnonzero(alive)
        nmask = info["action_mask"].astype(bool)
        if rows.size == cfg.n_envs:
            self.buffer.add_batch(self.obs, actions, rew, term.astype(np.float32), nxt, nmask)
            self._count(info["gait_state"])
        else:  # walkers whose episode ended earlier in this round (no legal command) are ignored
            self.buffer.add_batch(self.obs[rows], actions[rows], rew[rows], term[rows].astype(np.float32),
                                  nxt[rows], nmask[rows])
            self._count(info["gait_state"][rows])
        self.round_returns[rows] += rew[rows]
        before = self.total_steps
        self.total_steps += rows.size
        if len(self.buffer) >= max(cfg.learning_starts, cfg.batch_size):
            for _ in range(self.total_steps // cfg.train_every - before // cfg.train_every):
                self.round_loss_sum += self._update()
                self.round_loss_n += 1
        self.obs, self.mask = nxt, info["action_mask"]
        self.round_step += 1
        self.alive = alive & ~(term | trunc)
        self._round_over = not self.alive.any()

    def _finish_round(self, writer=None) -> None:
        """Log the round's episodes, evaluate and checkpoint when due."""
        cfg = self.config
        loss = self.round_loss_sum / self.round_loss_n if self.round_loss_n else float("nan")
        first = self.episode
        for b in range(cfg.n_envs):
            if self.episode >= cfg.episodes:
                break
            self.episode += 1
            row = {"episode": self.episode, "return": float(self.round_returns[b]), "loss": loss,
                   "epsilon": self.round_epsilon, "eval_distance": None}
            if self.episode % cfg.eval_every == 0 or self.episode == cfg.episodes:
                row["eval_distance"] = self.evaluate()
            self.history.append(row)
            if writer is not None:
                writer.add_scalar("train/return", row["return"], self.episode)
                if not math.isnan(loss):
                    writer.add_scalar("train/loss", loss, self.episode)
                writer.add_scalar("train/epsilon", row["epsilon"], self.episode)
                if row["eval_distance"] is not None:
                    writer.add_scalar("eval/distance", row["eval_distance"], self.episode)
        self.obs = None
        self._due_checkpoint = (self.episode // cfg.checkpoint_every) > (first // cfg.checkpoint_every)

    def evaluate(self) -> float:
        """Greedy distance over ``eval_steps`` from the standard start; keeps the best network."""
        legs, distance, _ = greedy_rollout(self.online, self.problem, self.config.eval_steps, self.config.noop,
                                           masked=self.config.masked, seed=self.seed)
        self.last_eval = distance
        if distance > self.best_eval:
            self.best_eval = distance
            self.best_episode = self.episode
            self.best_state = {k: v.clone() for k, v in self.online.state_dict().items()}
            self.best_legs = legs
        return distance

    def train(self, out_dir: str | Path | None = None, progress: Callable | None = None,
              on_step: Callable | None = None) -> TrainResult:
        """Train to ``config.episodes`` episodes (continuing from where a checkpoint left off).

        With ``out_dir`` the checkpoint (every ``checkpoint_every`` episodes and on Ctrl-C),
        ``model.pt``, ``training.csv``, ``training.png`` and TensorBoard scalars (when tensorboard
        is installed, under ``tensorboard/``) are written there. ``progress(episode, total, info)``
        is called after every round; ``on_step(trainer)`` after every step (tests use it to
        interrupt). Ctrl-C stops at the next step boundary: the result says ``interrupted``.
        """
        cfg = self.config
        out = Path(out_dir) if out_dir is not None else None
        writer = _tensorboard(out) if out is not None else None
        interrupted = hard = False
        t0 = time.perf_counter()
        self._due_checkpoint = False
        try:
            with _threads(cfg.threads), _Interrupt() as stop:
                while self.episode < cfg.episodes:
                    if self.obs is None:
                        self._start_round()
                    self._round_over = False
                    while not self._round_over:
                        self._step()
                        if on_step is not None:
                            on_step(self)
                        if stop.flag:
                            break
                    if stop.flag and not self._round_over:
                        interrupted = True
                        break
                    self._finish_round(writer)
                    if progress is not None:
                        last = f"eval {self.last_eval:.3f}" if self.last_eval is not None else "eval -"
                        progress(self.episode, cfg.episodes, f"{last}, best {self.best_eval:.3f}")
                    if out is not None and self._due_checkpoint:
                        self.save_checkpoint(out / CHECKPOINT_NAME)
                    if stop.flag:
                        interrupted = True
                        break
        except KeyboardInterrupt:  # a second Ctrl-C (or one outside the main thread): the state may be
            interrupted = hard = True  # mid-update, so the last periodic checkpoint is kept as it is
        finally:
            self.seconds += time.perf_counter() - t0
            if writer is not None:
                writer.close()
        if out is not None:
            self.write_outputs(out, checkpoint=(interrupted and not hard) or self.episode >= cfg.episodes)
        return self.result(interrupted)

    def result(self, interrupted: bool = False) -> TrainResult:
        return TrainResult(self.best_eval, self.best_episode, self.episode, interrupted, self.seconds,
                           list(self.history), self.visits())

    def visits(self) -> dict[int, int]:
        if self.visit_counts is not None:
            nz = np.flatnonzero(self.visit_counts)
            return dict(zip(nz.tolist(), self.visit_counts[nz].tolist()))
        return dict(self.visit_dict)

    # -- files -------------------------------------------------------------------------------------------
    def write_outputs(self, out: Path, checkpoint: bool = True) -> None:
        """``model.pt`` (best evaluation), ``training.csv``, ``training.png`` and (optionally) the checkpoint."""
        if checkpoint:
            self.save_checkpoint(out / CHECKPOINT_NAME)
        self.save_model(out / MODEL_NAME)
        write_training_csv(self.history, out / CSV_NAME)
        plot_training(self.history, out / PNG_NAME, best_known=_best_known(self.problem, self.config.eval_steps))

    def model_record(self) -> dict:
        cfg = self.config
        state = self.best_state if self.best_eval > -math.inf else self.online.state_dict()
        meta = {"format": MODEL_FORMAT, "version": walker.__version__, "obs_dim": self.obs_dim,
                "n_actions": self.n_actions, "hidden": list(cfg.hidden), "noop": cfg.noop, "masked": cfg.masked,
                "problem": problem_record(self.problem), "config": cfg.to_dict(), "seed": self.seed,
                "best_eval_distance": self.best_eval if self.best_eval > -math.inf else None,
                "best_episode": self.best_episode, "eval_steps": cfg.eval_steps, "episodes_done": self.episode}
        return {"meta": json.dumps(meta, sort_keys=True), "state_dict": {k: v.clone() for k, v in state.items()}}

    def save_model(self, path: str | Path) -> Path:
        return _atomic_torch_save(self.model_record(), Path(path))

    def checkpoint_record(self) -> dict:
        env_state = self.env.get_state()
        meta = {"format": CHECKPOINT_FORMAT, "version": walker.__version__, "config": self.config.to_dict(),
                "problem": problem_record(self.problem), "seed": self.seed}
        return {
            "meta": json.dumps(meta, sort_keys=True),
            "online": self.online.state_dict(), "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(), "best_state": self.best_state,
            "schedule": {"episode": self.episode, "total_steps": self.total_steps, "updates": self.updates,
                         "round_step": self.round_step, "round_epsilon": self.round_epsilon,
                         "round_loss_sum": self.round_loss_sum, "round_loss_n": self.round_loss_n,
                         "best_eval": self.best_eval, "best_episode": self.best_episode,
                         "last_eval": self.last_eval, "env_started": self.env_started, "seconds": self.seconds,
                         "env_seed": self.env_seed},
            "running": _to_saveable({"round_returns": self.round_returns, "alive": self.alive,
                                     "obs": self.obs if self.obs is not None else np.zeros(0, np.float32),
                                     "mask": self.mask if self.mask is not None else np.zeros(0, np.int8),
                                     "has_obs": self.obs is not None, "best_legs": list(self.best_legs)}),
            "rng": {"explore": self.explore_rng.bit_generator.state, "replay": self.replay_rng.bit_generator.state,
                    "start": self.start_rng.bit_generator.state},
            "env": _to_saveable(env_state),
            "buffer": _to_saveable(self.buffer.state()),
            "history": json.dumps(self.history),
            "visits": _to_saveable(self.visit_counts if self.visit_counts is not None
                                   else np.array(sorted(self.visit_dict.items()), np.int64).reshape(-1, 2)),
        }

    def save_checkpoint(self, path: str | Path) -> Path:
        """Everything needed to continue exactly: networks, optimizer, schedule, buffer, generators."""
        return _atomic_torch_save(self.checkpoint_record(), Path(path))

    @classmethod
    def load_checkpoint(cls, path: str | Path, episodes: int | None = None) -> "DQNTrainer":
        """A trainer that continues the checkpointed run (to ``episodes`` in all, if given)."""
        data = _torch_load(path, "DQN checkpoint")
        try:
            meta = json.loads(data["meta"])
            if meta.get("format") != CHECKPOINT_FORMAT:
                raise WalkerInputError(f"{path}: not a DQN checkpoint (format {meta.get('format')!r})")
            config = DQNConfig.from_dict({**meta["config"], "hidden": tuple(meta["config"]["hidden"])})
            if episodes is not None:
                done = int(data["schedule"]["episode"])
                if episodes < done:
                    raise WalkerInputError(f"{path}: {done} episodes are done already; --episodes {episodes} "
                                           "cannot continue it")
                config = replace(config, episodes=int(episodes))
            problem = problem_from_record(meta["problem"], str(path))
            self = cls(problem, config, int(meta["seed"]))
            self.online.load_state_dict(data["online"])
            self.target.load_state_dict(data["target"])
            self.optimizer.load_state_dict(data["optimizer"])
            self.best_state = {k: v.clone() for k, v in data["best_state"].items()}
            sch = data["schedule"]
            self.episode, self.total_steps, self.updates = int(sch["episode"]), int(sch["total_steps"]), \
                int(sch["updates"])
            self.round_step, self.round_epsilon = int(sch["round_step"]), float(sch["round_epsilon"])
            self.round_loss_sum, self.round_loss_n = float(sch["round_loss_sum"]), int(sch["round_loss_n"])
            self.best_eval, self.best_episode = float(sch["best_eval"]), int(sch["best_episode"])
            self.last_eval = sch["last_eval"]
            self.env_started, self.seconds = bool(sch["env_started"]), float(sch["seconds"])
            self.env_seed = int(sch["env_seed"])
            run = _from_saveable(data["running"])
            self.round_returns[:] = run["round_returns"]
            self.alive[:] = run["alive"]
            if run["has_obs"]:
                self.obs, self.mask = run["obs"].copy(), run["mask"].copy()
            self.best_legs = [int(v) for v in run["best_legs"]]
            self.explore_rng.bit_generator.state = data["rng"]["explore"]
            self.replay_rng.bit_generator.state = data["rng"]["replay"]
            self.start_rng.bit_generator.state = data["rng"]["start"]
            env_state = _from_saveable(data["env"])
            env_state["has_reset"] = bool(env_state["has_reset"])
            self.env.set_state(env_state)
            self.buffer.load_state(_from_saveable(data["buffer"]))
            self.history = json.loads(data["history"])
            visits = _from_saveable(data["visits"])
            if self.visit_counts is not None:
                self.visit_counts[:] = visits
            else:
                self.visit_dict = {int(g): int(c) for g, c in visits}
        except WalkerInputError:
            raise
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise WalkerInputError(f"{path}: damaged DQN checkpoint ({type(exc).__name__}: {exc})") from None
        return self


def _adam(params, lr: float) -> torch.optim.Optimizer:
    """Adam, fused where this torch supports it on the CPU (a quarter faster here, and as reproducible)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):  # older torch: no fused CPU Adam
        return torch.optim.Adam(params, lr=lr)


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard not installed: CSV and PNG only
        return None
    return SummaryWriter(str(out / "tensorboard"))


def _best_known(problem: Problem, steps: int) -> float | None:
    from gait_search.reference import best_known

    known = best_known(Problem(problem.geometry, problem.params, problem.rules, steps))
    return known[0] if known else None


# -- saved models ------------------------------------------------------------------------------------------

@dataclass
class DQNModel:
    """A trained Q-network with the problem it was trained on (what ``model.pt`` holds)."""

    net: QNetwork
    problem: Problem
    meta: dict

    @property
    def noop(self) -> bool:
        return bool(self.meta["noop"])

    @property
    def masked(self) -> bool:
        return bool(self.meta.get("masked", True))

    def rollout(self, steps: int, seed: int | None = 0) -> tuple[list[int], float, int]:
        """The greedy rollout from the standard start (see :func:`greedy_rollout`)."""
        with _threads(1):
            return greedy_rollout(self.net, self.problem, steps, self.noop, masked=self.masked, seed=seed)


def load_model(path: str | Path) -> DQNModel:
    """Read a ``model.pt``; a missing, foreign or damaged file raises :class:`WalkerInputError`."""
    data = _torch_load(path, "DQN model")
    try:
        meta = json.loads(data["meta"])
        if meta.get("format") != MODEL_FORMAT:
            raise WalkerInputError(f"{path}: not a DQN model file (format {meta.get('format')!r})")
        problem = problem_from_record(meta["problem"], str(path))
        net = QNetwork(int(meta["obs_dim"]), int(meta["n_actions"]), tuple(meta["hidden"]))
        net.load_state_dict(data["state_dict"])
        expected = 4 * problem.n_cirri + 5
        if net.obs_dim != expected:
            raise WalkerInputError(f"{path}: network input {net.obs_dim} does not fit a {problem.n_cirri}-cirrus "
                                   f"walker ({expected})")
    except WalkerInputError:
        raise
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise WalkerInputError(f"{path}: damaged DQN model file ({type(exc).__name__}: {exc})") from None
    net.eval()
    return DQNModel(net, problem, meta)


def dqn_plan(model: DQNModel, steps: int, seed: int = 0):
    """The greedy rollout of a model as a :class:`gait_search.plan.Plan` (planner ``dqn``)."""
    from gait_search.plan import execute

    t0 = time.perf_counter()
    legs, _, breaks = model.rollout(steps, seed=seed)
    seconds = time.perf_counter() - t0
    problem = Problem(model.problem.geometry, model.problem.params, model.problem.rules, steps)
    settings = {"model_seed": model.meta.get("seed"), "best_episode": model.meta.get("best_episode"),
                "episodes": model.meta.get("episodes_done"), "noop": model.noop, "masked": model.masked,
                "hidden": list(model.net.hidden), "config": model.meta.get("config")}
    return execute(problem, "dqn", settings, legs, seed, seconds, extras={"rule_breaks": breaks})


# -- logs ---------------------------------------------------------------------------------------------------

def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(float(v)) if isinstance(v, float) else str(v)


def write_training_csv(history: list[dict], path: str | Path) -> Path:
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for row in history:
        w.writerow([_fmt(row[c]) for c in CSV_COLUMNS])
    return wio.write_text(path, buf.getvalue())


def plot_training(history: list[dict], path: str | Path, best_known: float | None = None) -> Path:
    """``training.png``: episode return, loss and greedy evaluation distance against episodes."""
    from matplotlib.figure import Figure

    ep = np.array([r["episode"] for r in history], dtype=float)
    ret = np.array([r["return"] for r in history], dtype=float)
    loss = np.array([np.nan if r["loss"] is None else r["loss"] for r in history], dtype=float)
    ev = [(r["episode"], r["eval_distance"]) for r in history if r["eval_distance"] is not None]
    fig = Figure(figsize=(7.5, 7.5), dpi=100)
    axes = fig.subplots(3, 1, sharex=True)
    ax = axes[0]
    ax.plot(ep, ret, lw=0.6, color="#9ab", label="episode")
    if len(ret) >= 5:
        k = max(5, len(ret) // 25)
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax.plot(ep[k - 1:], smooth, color="#1f5fa8", lw=1.4, label=f"mean of {k}")
    ax.set_ylabel("episode return (raw distance)")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, lw=0.4, color="#ddd")
    ax = axes[1]
    ax.plot(ep, loss, color="#c0142b", lw=0.8)
    if np.isfinite(loss).any() and np.nanmin(loss) > 0:
        ax.set_yscale("log")
    ax.set_ylabel("loss (Huber)")
    ax.grid(True, lw=0.4, color="#ddd")
    ax = axes[2]
    if ev:
        e, d = zip(*ev)
        ax.plot(e, d, marker="o", ms=3, color="#2a7a3a", label="greedy eval")
    if best_known is not None:
        ax.axhline(best_known, color="#555", ls="--", lw=1, label=f"best known {best_known:.3f}")
    ax.set_ylabel("eval distance")
    ax.set_xlabel("episode")
    ax.grid(True, lw=0.4, color="#ddd")
    ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("DQN training")
    fig.tight_layout()
    return wio.save_figure(fig, path)


def plot_visits(visits: dict[int, int], n_cirri: int, path: str | Path, min_attached: int = 0,
                title: str | None = None) -> Path:
    """``visited_states.png``: how often the training walkers were in each gait state.

    Left (for N <= 16): the 2^N gait states as a grid (rows: legs 1..ceil(N/2) as the high bits;
    columns: the other legs), coloured by log visit count, never-visited states white. Right: for
    each number of moving cirri, how many of the gait states with that count were reached, against
    how many exist (states left of the dashed line break the min-attached rule).
    """
    from math import comb

    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    n = int(n_cirri)
    total = 1 << n
    reached = len(visits)
    grid = n <= 16
    fig = Figure(figsize=(11 if grid else 6.5, 5), dpi=100)
    axes = fig.subplots(1, 2 if grid else 1, squeeze=False)[0]
    if grid:
        hi_bits = (n + 1) // 2
        lo_bits = n - hi_bits
        img = np.zeros((1 << hi_bits, 1 << lo_bits))
        for g, c in visits.items():
            img[g >> lo_bits, g & ((1 << lo_bits) - 1)] = c
        ax = axes[0]
        masked = np.ma.masked_equal(img, 0)
        vmax = max(float(img.max()), 1.0)
        cmap = _visit_cmap()
        im = ax.imshow(masked, cmap=cmap, norm=LogNorm(vmin=1, vmax=max(vmax, 1.0 + 1e-9)), interpolation="nearest",
                       aspect="auto")
        ax.set_facecolor("white")
        ax.set_xlabel(f"legs {hi_bits + 1}..{n} (gait state mod 2^{lo_bits})")
        ax.set_ylabel(f"legs 1..{hi_bits} (gait state >> {lo_bits})")
        fig.colorbar(im, ax=ax, label="steps spent (log)")
        ax.set_title("visits per gait state (white: never)", fontsize=10)
    ax = axes[-1]
    ks = np.arange(n + 1)
    possible = np.array([comb(n, int(k)) for k in ks], dtype=float)
    got = np.zeros(n + 1)
    for g in visits:
        got[int(g).bit_count()] += 1
    ax.bar(ks, possible, color="#dddddd", label="gait states")
    ax.bar(ks, got, color="#1f5fa8", width=0.6, label="reached")
    ax.set_yscale("log")
    ax.set_xlabel("moving cirri")
    ax.set_ylabel("number of gait states")
    if min_attached > 0 and n - min_attached < n:
        ax.axvline(n - min_attached + 0.5, color="#c0142b", ls="--", lw=1, label=f"{min_attached} attached")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", lw=0.4, color="#ddd")
    allowed = sum(comb(n, k) for k in range(0, n - min_attached + 1)) if min_attached <= n else 0
    fig.suptitle(title or (f"gait states visited in training: {reached} of 2^{n} = {total} ({reached / total:.1%}); "
                           f"{allowed} keep >= {min_attached} attached"), fontsize=10)
    fig.tight_layout()
    return wio.save_figure(fig, path)


def _visit_cmap():
    from matplotlib import colormaps

    return colormaps["viridis"].with_extremes(bad="white")


def play(model_path: str | Path, problem: Problem, seed: int = 0):
    """Greedy rollout of a saved model on ``problem`` (its horizon; its layout, physics and rules must
    be the model's): the entry point of ``walker compare --dqn MODEL``."""
    model = load_model(model_path)
    if (model.problem.geometry.digest != problem.geometry.digest or model.problem.params != problem.params
            or model.problem.rules != problem.rules):
        raise WalkerInputError(f"{model_path}: the model was trained for another layout, physics or gait rules")
    return dqn_plan(model, problem.steps, seed)

