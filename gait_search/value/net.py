"""The value network's weights, its features and its forward pass (numpy for training, numba for search).

The weights are a :class:`ValueNet` of arrays; the numba kernels take them as a tuple of arrays
and write into preallocated scratch rows, so nothing is allocated per leaf.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from walker.observation import observe_into
from walker.io import atomic_path
from walker.layout import observation_size
from gait_search.domain import domain_committed, domain_n_legs

DEFAULT_MODEL = Path(__file__).with_name("larson14_value.npz")
STEPS_SCALE = 100.0  # steps left enter the features divided by this (the longest horizon trained on)
REWARD_DIRECTION = 0.0  # the objective is the x-gain: the observation's heading is measured from +x


class ValueNet(NamedTuple):
    """Input standardisation and the three layers: ``x -> tanh(. @ w1 + b1) -> tanh(. @ w2 + b2) -> . @ w3 + b3``."""

    mean: np.ndarray  # (F,)
    scale: np.ndarray  # (F,) standard deviations (1 where a feature is constant)
    w1: np.ndarray  # (F, H)
    b1: np.ndarray  # (H,)
    w2: np.ndarray  # (H, H)
    b2: np.ndarray  # (H,)
    w3: np.ndarray  # (H,)
    b3: np.ndarray  # (1,)


def n_features(n_cirri: int) -> int:
    return observation_size(n_cirri) + 1


def placeholder() -> ValueNet:
    """Weights of the right kinds for a search that does not use the value (one compiled kernel for all)."""
    one = np.ones(1)
    return ValueNet(one, one, np.zeros((1, 1)), np.zeros(1), np.zeros((1, 1)), np.zeros(1), np.zeros(1), np.zeros(1))


def load(path: Path | str = DEFAULT_MODEL) -> ValueNet:
    with np.load(path) as data:
        return ValueNet(*(np.ascontiguousarray(data[name], np.float64) for name in ValueNet._fields))


def save(net: ValueNet, path: Path | str, **provenance) -> None:
    """Write the weights (and text ``provenance``: command, seed, data) as one .npz, whole or not at all."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **net._asdict(), **{k: np.array(str(v)) for k, v in provenance.items()})


def forward(net: ValueNet, x: np.ndarray) -> np.ndarray:
    """The numpy forward pass of a batch of features ``x`` (B, F): V per row (B,)."""
    h1 = np.tanh(((x - net.mean) / net.scale) @ net.w1 + net.b1)
    h2 = np.tanh(h1 @ net.w2 + net.b2)
    return h2 @ net.w3 + net.b3[0]


@njit(cache=True)
def features_into(s, previous_command, steps_left, inv_len, rim, prm, obs, out):
    """The features of state ``s`` (after ``previous_command``, a bitmask, 0: none) with
    ``steps_left`` to go into ``out`` (F,); ``obs`` is float32 scratch of the observation's size."""
    n = obs.shape[0]
    observe_into(s, domain_n_legs(s), previous_command, REWARD_DIRECTION, inv_len, rim, prm, obs)
    for i in range(n):
        out[i] = obs[i]
    out[n] = steps_left / STEPS_SCALE


@njit(cache=True)
def mlp_value(x, net, h1, h2):
    """V of the features ``x`` (F,) for the weights ``net`` (a :class:`ValueNet` as a tuple); ``h1``,
    ``h2`` (H,) are scratch."""
    mean, scale, w1, b1, w2, b2, w3, b3 = net
    hidden = b1.shape[0]
    for j in range(hidden):
        h1[j] = b1[j]
    for i in range(x.shape[0]):
        z = (x[i] - mean[i]) / scale[i]
        for j in range(hidden):
            h1[j] += z * w1[i, j]
    for j in range(hidden):
        h1[j] = np.tanh(h1[j])
    v = b3[0]
    for k in range(hidden):
        acc = b2[k]
        for j in range(hidden):
            acc += h1[j] * w2[j, k]
        h2[k] = np.tanh(acc)
        v += h2[k] * w3[k]
    return v


@njit(cache=True)
def learned_leaf(s, previous_command, steps_left, prm, inv_len, rim, net, obs, x, h1, h2):
    """The leaf value ``committed gain + steps_left * V(s, steps_left)`` (0 steps left: nothing)."""
    if steps_left <= 0:
        return 0.0
    features_into(s, previous_command, steps_left, inv_len, rim, prm, obs, x)
    return domain_committed(s, prm, steps_left) + steps_left * mlp_value(x, net, h1, h2)
