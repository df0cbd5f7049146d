"""File primitives: atomic writes (text, JSON, figures), canonical JSON, size-checked reads.

Every file is written whole or not at all: into a temporary file beside the target, then renamed,
so a kill at any instant leaves the old file or the new one, never half of one. A write that fails
(a full disk, a file-size limit, no permission) removes its temporary file and raises
:class:`~walker.errors.WalkerFault` naming the file. Whole folders are made the same way by
:mod:`walker.folders`. The result *format* of the planners (``result.json``, ``sequence.txt``, ...)
belongs to the application: :mod:`gait_search.results`.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from contextlib import contextmanager
from io import BytesIO, StringIO
from pathlib import Path

import numpy as np

from walker.errors import WalkerFault, WalkerInputError

_WRITTEN: list[Path] = []  # every file this process has written whole, in order (what Ctrl-C kept)


def written_files() -> list[Path]:
    """The files this process has written (each whole), oldest first: what an interrupted run kept."""
    return list(_WRITTEN)


def cannot_write(path: Path, exc: OSError) -> WalkerFault:
    """The one-line fault of a failed write: the file, and why (``No space left on device``). A file
    of a folder being built is named by its place in the finished folder (:mod:`walker.folders`)."""
    from walker.folders import final_path

    return WalkerFault(f"{final_path(path)}: cannot write ({exc.strerror or exc}); nothing half-written was left")


def append_durably(fh, path: Path, text: str) -> None:
    """Append ``text`` (whole lines) to ``fh``, the open file ``path``, and push it to the disk now
    (flush and fsync), so a crash or kill a moment later keeps it; a failure is one line naming ``path``."""
    try:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    except OSError as exc:
        raise cannot_write(path, exc) from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def is_temporary(path: Path) -> bool:
    """Is ``path`` the temporary file of a write that never finished (:func:`atomic_path`'s naming)?"""
    name = Path(path).name
    return name.startswith(".") and ".tmp" in name


def remove_temporaries(folder: Path, keep: tuple[str, ...] = ()) -> None:
    """Remove from ``folder`` the temporary files of writes a killed run left unfinished."""
    if Path(folder).is_dir():
        for p in Path(folder).iterdir():
            if is_temporary(p) and p.name not in keep and p.is_file():
                p.unlink(missing_ok=True)


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    except OSError as exc:
        raise cannot_write(path, exc) from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes owner-only files; results are ordinary files
        os.replace(tmp, path)
    except OSError as exc:  # ENOSPC, EFBIG (RLIMIT_FSIZE), EACCES, ...: nothing half-written stays
        Path(tmp).unlink(missing_ok=True)
        raise cannot_write(path, exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _WRITTEN.append(path)


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def csv_text(rows) -> str:
    """``rows`` (each an iterable of cells) as CSV text, each line ended by ``\\n`` (the project's tables)."""
    buf = StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


def save_figure(fig, path: str | Path, dpi: float | None = None) -> Path:
    """Save a matplotlib figure atomically; PNGs carry no software stamp, so they are reproducible."""
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in FIGURE_SUFFIXES:
        raise WalkerInputError(f"{path}: a figure is a {', '.join(FIGURE_SUFFIXES)} file")
    return write_bytes(path, figure_bytes(fig, kind, dpi))


def figure_bytes(fig, kind: str = ".png", dpi: float | None = None) -> bytes:
    """The bytes :func:`save_figure` writes for ``fig`` as a ``kind`` file (``.png``, ``.svg``, ``.pdf``)."""
    buffer = BytesIO()
    fig.savefig(buffer, format=kind[1:], dpi=dpi if dpi is not None else "figure",
                metadata={"Software": None} if kind == ".png" else None)
    return buffer.getvalue()


def write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def dumps_json(obj) -> str:
    """Canonical JSON: sorted keys, fixed indentation, full float precision (reproducible bytes)."""
    return json.dumps(obj, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | Path, obj) -> Path:
    return write_text(path, dumps_json(obj))


MAX_DATA_BYTES = 1 << 30  # 1 GiB: larger than any result or sweep file (a million steps of 63 cirri)


def read_text(path: str | Path, max_bytes: int = MAX_DATA_BYTES, what: str = "file") -> str:
    """The text of ``path``, refused (before reading it) if it is larger than ``max_bytes``; a
    missing, unreadable or non-UTF-8 file raises :class:`WalkerInputError` naming it."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size > max_bytes:
                raise WalkerInputError(f"{p}: {size / 2**20:.1f} MiB is larger than any real {what} "
                                       f"(at most {max_bytes / 2**20:g} MiB); not read")
            data = fh.read(max_bytes + 1)  # a file that grows while read is cut at the limit, then refused
    except IsADirectoryError:
        raise WalkerInputError(f"{p}: is a folder, not a {what}") from None
    except OSError as exc:
        raise WalkerInputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise WalkerInputError(f"{p}: grew beyond {max_bytes / 2**20:g} MiB while being read; not read")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise WalkerInputError(f"{p}: not a text file (not UTF-8)") from None


def read_json(path: str | Path, max_bytes: int = MAX_DATA_BYTES) -> object:
    p = Path(path)
    text = read_text(p, max_bytes, "JSON file")
    try:
        return json.loads(text)
    except RecursionError:
        raise WalkerInputError(f"{p}: not valid JSON (nested too deeply)") from None
    except json.JSONDecodeError as exc:
        raise WalkerInputError(f"{p}: not valid JSON ({exc})") from None


def as_float_list(a) -> list[float]:
    return [float(v) for v in np.asarray(a, dtype=np.float64)]
