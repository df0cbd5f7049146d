"""The physical-state vector layout, without numba (renderers and readers import this, not physics).

The whole physical state of an N-cirrus walker is one float64 vector of length ``3 + 7 N``:
``[cx, cy, theta, bx(N), by(N), px(N), py(N), fx(N), fy(N), mode(N)]`` (centre, heading, bases,
attachment points, forces left by the previous step, modes 0 attached / 1 moving). The numba
kernels in :mod:`walker.physics` index it with the same offsets, written out inline.
"""

from __future__ import annotations

import numpy as np

CX, CY, THETA, HEADER = 0, 1, 2, 3
BLOCKS = ("BX", "BY", "PX", "PY", "FX", "FY", "MODE")


def state_size(n: int) -> int:
    return HEADER + 7 * n


def n_cirri_of(size: int) -> int:
    return (size - HEADER) // 7


def offsets(n: int) -> dict[str, int]:
    """Start of each per-cirrus block: ``BX, BY, PX, PY, FX, FY, MODE``."""
    return {name: HEADER + k * n for k, name in enumerate(BLOCKS)}


def block(states: np.ndarray, name: str, n: int) -> np.ndarray:
    """View of one per-cirrus block of a state vector, or of every row of a (T, S) array."""
    o = offsets(n)[name]
    return states[..., o:o + n]


def initial_state(bases: np.ndarray) -> np.ndarray:
    """SPEC initial state: ``p_i = b_i``, all attached, no forces, ``c`` = centroid, ``theta = 0``."""
    bases = np.asarray(bases, dtype=np.float64)
    n = bases.shape[0]
    s = np.zeros(state_size(n))
    s[CX], s[CY] = bases.mean(axis=0)
    for name, column in (("BX", 0), ("BY", 1), ("PX", 0), ("PY", 1)):
        block(s, name, n)[:] = bases[:, column]
    return s
