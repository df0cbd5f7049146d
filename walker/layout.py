"""Named layouts: the physical-state vector, the environment's observation and the command lag.

Numba-free (renderers import it); numba kernels use the same names.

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

# The gait state is an int64 bitmask, one bit per cirrus (walker.gait): 63 cirri (2^63 - 1 at most)
# are the most that fit. walker.geometry enforces both limits when a layout is read.
MIN_CIRRI, MAX_CIRRI = 3, 63

# A command toggles a cirrus after the step's new forces are set (docs/pages/model.md, "One step",
# part 5), so its force changes at the next step and the cell first moves because of it two steps
# later.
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
    """The model's initial state: ``p_i = b_i``, all attached, no forces, ``c`` = centroid, ``theta = 0``."""
    bases = np.asarray(bases, dtype=np.float64)
    n = bases.shape[0]
    s = np.zeros(state_size(n))
    s[CX], s[CY] = bases.mean(axis=0)
    for which, column in ((BASE_X, 0), (BASE_Y, 1), (TIP_X, 0), (TIP_Y, 1)):
        block(s, which, n)[:] = bases[:, column]
    return s


# -- observation of walker/Euplotes-v0 --------------------------------------------------------------
#
# The env's float32 observation is a sequence of fields (meanings in walker.env.EuplotesEnv's
# manual). Each field holds ``n`` values (one per cirrus, cirrus i at offset i) or a fixed number.
OBS_MODES, OBS_ALONG, OBS_ACROSS, OBS_HEADING, OBS_PREVIOUS, OBS_PENDING, OBS_ROTATION = range(7)
OBS_FIELDS = ("MODES", "ALONG", "ACROSS", "HEADING", "PREVIOUS", "PENDING", "ROTATION")
# size of field k = _PER_CIRRUS[k] * n + _FIXED[k]: modes, stretch along / across the heading,
# (cos, sin) of the heading, previous command one-hot, pending (dx, dy), pending rotation
_PER_CIRRUS = (1, 1, 1, 0, 1, 0, 0)
_FIXED = (0, 0, 0, 2, 0, 2, 1)
# start of field k = _START_N[k] * n + _START_1[k] (running sums, so the kernels can index them)
_START_N = tuple(sum(_PER_CIRRUS[:k]) for k in range(len(OBS_FIELDS) + 1))
_START_1 = tuple(sum(_FIXED[:k]) for k in range(len(OBS_FIELDS) + 1))
_OBS_END = len(OBS_FIELDS)


def obs_start(field: int, n: int) -> int:
    """Index of the first value of observation ``field`` (``OBS_MODES`` ... ``OBS_ROTATION``).

    Plain integer arithmetic on constant tuples: :mod:`walker.env.kernels` compiles this very
    function with numba.
    """
    return _START_N[field] * n + _START_1[field]


def observation_size(n: int) -> int:
    """Length of the observation of an N-cirrus walker."""
    return obs_start(_OBS_END, n)


def obs_slice(field: int, n: int) -> slice:
    """The indices of one observation field, e.g. ``obs[..., obs_slice(OBS_MODES, n)]``."""
    return slice(obs_start(field, n), obs_start(field + 1, n))


def observation_layout(n: int) -> dict[str, slice]:
    """Every observation field by name (``"MODES"`` ... ``"ROTATION"``) -> its slice."""
    return {name: obs_slice(k, n) for k, name in enumerate(OBS_FIELDS)}
