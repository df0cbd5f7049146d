"""A uniform experience-replay buffer on preallocated numpy arrays (no torch here).

Each transition holds the observation, the action, the raw reward, whether the next state is
terminal, the next observation and the action mask of the next state (for masked targets). The
buffer is a ring: once ``capacity`` transitions are stored the oldest are overwritten.
"""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions with ``obs_dim`` float32 observations and ``n_actions`` actions."""

    FIELDS = ("obs", "action", "reward", "terminal", "next_obs", "next_mask")

    def __init__(self, capacity: int, obs_dim: int, n_actions: int):
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.terminal = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_mask = np.zeros((capacity, n_actions), np.bool_)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add_batch(self, obs, action, reward, terminal, next_obs, next_mask) -> None:
        """Store B transitions (arrays with a leading batch axis)."""
        b = len(action)
        idx = (self.pos + np.arange(b)) % self.capacity
        self.obs[idx] = obs
        self.action[idx] = action
        self.reward[idx] = reward
        self.terminal[idx] = terminal
        self.next_obs[idx] = next_obs
        self.next_mask[idx] = next_mask
        self.pos = int((self.pos + b) % self.capacity)
        self.size = int(min(self.size + b, self.capacity))

    def sample(self, rng: np.random.Generator, batch_size: int) -> tuple[np.ndarray, ...]:
        """``batch_size`` transitions drawn uniformly (with replacement) from what is stored."""
        idx = rng.integers(0, self.size, batch_size)
        return (self.obs[idx], self.action[idx], self.reward[idx], self.terminal[idx], self.next_obs[idx],
                self.next_mask[idx])

    # -- checkpoints ---------------------------------------------------------------------------------
    def state(self) -> dict:
        """The stored part of the buffer, in order of the ring (copies)."""
        n = self.size
        return {"pos": self.pos, "size": n, "capacity": self.capacity,
                **{f: getattr(self, f)[:n].copy() for f in self.FIELDS}}

    def load_state(self, state: dict) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"buffer capacity {state['capacity']} does not match {self.capacity}")
        n = int(state["size"])
        for f in self.FIELDS:
            getattr(self, f)[:n] = state[f]
        self.pos, self.size = int(state["pos"]), n
