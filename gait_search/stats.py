"""The one statistics convention of every table and figure: mean and *sample* standard deviation."""

from __future__ import annotations

import numpy as np


def sample_sd(values) -> float:
    """Sample standard deviation (``ddof=1``); 0 for fewer than two values."""
    v = np.asarray(values, dtype=np.float64)
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0
