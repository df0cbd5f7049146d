"""A tiny counter-free PRNG for numba planners (splitmix64), with its state in a uint64 array.

Every planner draws its randomness from one of these, seeded from ``--seed``; it has no global
state, so two planners in one process never disturb each other and a seed always gives the same
plan. The two random choices every planner makes are here too: a uniform pick among flagged
entries (:func:`random_true`) and the tie-breaking running argmax (:func:`offer_max`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from walker import kernel_cache

kernel_cache.watch_numba()  # this module defines kernels: numba's compiles are watched (the cache lock)

_GOLDEN = uint64(0x9E3779B97F4A7C15)
_M1 = uint64(0xBF58476D1CE4E5B9)
_M2 = uint64(0x94D049BB133111EB)


def make_rng(seed: int | None, stream: int = 0) -> np.ndarray:
    """State array for ``seed`` (``None`` = fresh entropy); distinct ``stream`` values never collide."""
    ss = np.random.SeedSequence(seed, spawn_key=(stream,)) if seed is not None else np.random.SeedSequence()
    return ss.generate_state(1, dtype=np.uint64)


@njit(cache=True, inline="always")
def next_u64(rng):
    z = rng[0] + _GOLDEN
    rng[0] = z
    z = (z ^ (z >> uint64(30))) * _M1
    z = (z ^ (z >> uint64(27))) * _M2
    return z ^ (z >> uint64(31))


@njit(cache=True, inline="always")
def uniform(rng):
    """A float in [0, 1) with 53 random bits."""
    return (next_u64(rng) >> uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def randint(rng, n):
    """An int in [0, n) (n > 0)."""
    return int(uniform(rng) * n)


@njit(cache=True, inline="always")
def random_true(mask, count, rng):
    """A uniformly random index among the True entries of ``mask`` (``count`` of them, > 0).

    The one random pick of the planners: a random legal command, an untried child to expand.
    """
    pick = randint(rng, count)
    for k in range(mask.shape[0]):
        if mask[k]:
            if pick == 0:
                return k
            pick -= 1
    return -1


@njit(cache=True, inline="always")
def offer_max(score, item, best, chosen, ties, rng):
    """One step of a running argmax that breaks ties uniformly at random (reservoir sampling).

    Returns the new ``(best, chosen, ties)``; start from ``(-inf, -1, 0)``.
    """
    if score > best:
        return score, item, 1
    if score == best:
        ties += 1
        if randint(rng, ties) == 0:
            return best, item, ties
    return best, chosen, ties
