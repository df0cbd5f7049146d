"""File primitives: atomic writes (text, JSON, figures) and canonical JSON.

Every file is written whole or not at all: into a temporary file beside the target, then renamed.
The result *format* of the planners (``result.json``, ``sequence.txt``, ...) belongs to the
application: :mod:`gait_search.results`.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from walker.errors import WalkerInputError



def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes owner-only files; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def save_figure(fig, path: str | Path, dpi: float | None = None) -> Path:
    """Save a matplotlib figure atomically; PNGs carry no software stamp, so they are reproducible."""
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in FIGURE_SUFFIXES:
        raise WalkerInputError(f"{path}: a figure is a {', '.join(FIGURE_SUFFIXES)} file")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=kind[1:], dpi=dpi if dpi is not None else "figure",
                    metadata={"Software": None} if kind == ".png" else None)
    return path


def dumps_json(obj) -> str:
    """Canonical JSON: sorted keys, fixed indentation, full float precision (reproducible bytes)."""
    return json.dumps(obj, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | Path, obj) -> Path:
    return write_text(path, dumps_json(obj))


def read_json(path: str | Path) -> object:
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise WalkerInputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WalkerInputError(f"{p}: not valid JSON ({exc})") from None



def as_float_list(a) -> list[float]:
    return [float(v) for v in np.asarray(a, dtype=np.float64)]
