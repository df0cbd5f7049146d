"""Named layouts: the physical-state vector, and the command lag (numba-free: renderers import it).

The whole physical state of an N-cirrus walker is one float64 vector of length ``3 + 7 N``:

==================  ===================================================================
index               content
==================  ===================================================================
``CX``, ``CY``      cell centre ``c``
``THETA``           heading
``start(BASE_X, n) + i`` ...  one block of N values per quantity, cirrus i at offset i:
                    ``BASE_X, BASE_Y`` (base ``b_i``), ``TIP_X, TIP_Y`` (attachment point
                    ``p_i``), ``FORCE_X, FORCE_Y`` (force left by the previous step), ``MODE``
                    (0.0 attached, 1.0 moving)
==================  ===================================================================

Numba kernels write the same offsets as ``HEADER + MODE * n + i``: the block constants are
plain integers, so the arithmetic compiles to what a hand-written offset would.
"""

from __future__ import annotations

import numpy as np

CX, CY, THETA = 0, 1, 2
HEADER = 3  # centre and heading come before the per-cirrus blocks
BASE_X, BASE_Y, TIP_X, TIP_Y, FORCE_X, FORCE_Y, MODE = range(7)
BLOCKS = ("BASE_X", "BASE_Y", "TIP_X", "TIP_Y", "FORCE_X", "FORCE_Y", "MODE")
N_BLOCKS = len(BLOCKS)

MIN_CIRRI, MAX_CIRRI = 3, 63  # a gait state of 63 cirri still fits an int64 bitmask

# A command toggles a cirrus after the step's new forces are set (SPEC step 5), so its force
# changes at the next step and the cell first moves because of it two steps later.
LAG = 2


def state_size(n: int) -> int:
    return HEADER + N_BLOCKS * n


def n_cirri_of(size: int) -> int:
    return (size - HEADER) // N_BLOCKS


def start(block: int, n: int) -> int:
    """Index of cirrus 0 of ``block`` (``BASE_X`` ... ``MODE``) in an N-cirrus state vector."""
    return HEADER + block * n


def offsets(n: int) -> dict[str, int]:
    """Start of each per-cirrus block, by name."""
    return {name: start(k, n) for k, name in enumerate(BLOCKS)}


def block(states: np.ndarray, which: int, n: int) -> np.ndarray:
    """View of one per-cirrus block of a state vector, or of every row of a (T, S) array."""
    o = start(which, n)
    return states[..., o:o + n]


def initial_state(bases: np.ndarray) -> np.ndarray:
    """SPEC initial state: ``p_i = b_i``, all attached, no forces, ``c`` = centroid, ``theta = 0``."""
    bases = np.asarray(bases, dtype=np.float64)
    n = bases.shape[0]
    s = np.zeros(state_size(n))
    s[CX], s[CY] = bases.mean(axis=0)
    for which, column in ((BASE_X, 0), (BASE_Y, 1), (TIP_X, 0), (TIP_Y, 1)):
        block(s, which, n)[:] = bases[:, column]
    return s
