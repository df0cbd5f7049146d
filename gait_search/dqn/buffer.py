"""The replay buffer: a uniform experience replay on preallocated numpy arrays (no torch here).

Each transition holds the observation, the action, the raw reward, whether the next state is
terminal, the next observation and the action mask of the next state (for masked targets). The
buffer is a ring: once ``capacity`` transitions are stored the oldest are overwritten.

n-step returns are assembled when a batch is drawn: each transition also records the index of the
same walker's next transition of the same episode (``next_index``, -1 until it is stored or when
the episode ended), and :meth:`ReplayBuffer.sample_n_step` follows that chain up to ``n`` steps.
A chain always points forward in time, so a slot is overwritten only after every transition that
points to it: no chain ever reaches a transition of another episode.
"""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions with ``obs_dim`` float32 observations and ``n_actions`` actions."""

    FIELDS = ("obs", "action", "reward", "terminal", "next_obs", "next_mask", "next_index")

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
        self.next_index = np.full(capacity, -1, np.int64)
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add_batch(self, obs, action, reward, terminal, next_obs, next_mask, previous=None) -> np.ndarray:
        """Store B transitions (arrays with a leading batch axis); returns the slots written.

        ``previous`` (B ints, -1 for none): the slot of each walker's previous transition of the
        same episode, which is linked to the new one for n-step returns.
        """
        b = len(action)
        idx = (self.pos + np.arange(b)) % self.capacity
        self.next_index[idx] = -1
        if previous is not None and self.capacity >= 2 * b:  # else the previous slots may be gone already
            previous = np.asarray(previous)
            linked = previous >= 0
            self.next_index[previous[linked]] = idx[linked]
        self.obs[idx] = obs
        self.action[idx] = action
        self.reward[idx] = reward
        self.terminal[idx] = terminal
        self.next_obs[idx] = next_obs
        self.next_mask[idx] = next_mask
        self.pos = int((self.pos + b) % self.capacity)
        self.size = int(min(self.size + b, self.capacity))
        return idx

    def sample_n_step(self, rng: np.random.Generator, batch_size: int, n: int, gamma: float) -> tuple[np.ndarray, ...]:
        """``batch_size`` transitions drawn uniformly (with replacement), with n-step returns:
        ``(obs, action, return, terminal, next_obs, next_mask, discount)`` where ``return`` is the discounted sum of up to ``n`` raw rewards
        of the episode, the last three belong to the state the chain stopped at, and ``discount``
        is ``gamma ** steps`` (the chain stops early at an episode's end or the newest transition).
        """
        return self.n_step_batch(rng.integers(0, self.size, batch_size), n, gamma)

    def n_step_batch(self, idx: np.ndarray, n: int, gamma: float) -> tuple[np.ndarray, ...]:
        """The n-step transitions that start at slots ``idx`` (see :meth:`sample_n_step`)."""
        ret = self.reward[idx].astype(np.float64)
        discount = np.full(len(idx), float(gamma))
        cur = idx
        for _ in range(n - 1):
            nxt = self.next_index[cur]
            go = (nxt >= 0) & (self.terminal[cur] == 0)
            if not go.any():
                break
            cur = np.where(go, nxt, cur)
            ret += np.where(go, discount * self.reward[cur], 0.0)
            discount = np.where(go, discount * gamma, discount)
        return (self.obs[idx], self.action[idx], ret.astype(np.float32), self.terminal[cur], self.next_obs[cur],
                self.next_mask[cur], discount.astype(np.float32))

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
            if f in state:  # checkpoints from before n-step returns have no next_index: 1-step chains
                getattr(self, f)[:n] = state[f]
        self.pos, self.size = int(state["pos"]), n
