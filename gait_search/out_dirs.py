"""Result folders: where a run writes, claimed for it, and what a killed run left there.

:func:`prepare_out_dir` picks (or checks) the folder before a run, claims it (a second run on it is
refused) and clears what a killed run left beside it; the writers then build the folder whole
(:mod:`walker.folders`). :mod:`gait_search.results` re-exports these names.
"""

from __future__ import annotations

from pathlib import Path

from walker.errors import WalkerInputError

DEFAULT_OUTPUT_ROOT = Path("outputs")
RESULT_FILES = ("result.json", "sequence.txt", "coordinates.csv", "analysis.json", "trajectory.png",
                "gait_diagram.png", "animation.gif")
_REPLACING: set[Path] = set()  # folders whose previous run this process replaces (--overwrite)


def prepare_out_dir(out: str | Path | None, default_name: str, overwrite: bool = False,
                    marker: str = "result.json", keep_leftover: bool = False) -> Path:
    """The folder a run will write into; never one that already holds a previous run.

    The folder is *not* created: the writers build it in a hidden sibling and rename it into place
    (:mod:`walker.folders`), so a command that fails, or is killed, before it has a whole result
    leaves no folder that looks like one. With ``out=None`` the folder is ``outputs/<default_name>``,
    suffixed ``-2``, ``-3``, ... if taken. An explicit ``out`` that already holds ``marker`` is
    refused unless ``overwrite`` (then the run's result replaces it, atomically, when written); one
    that could not be created (under a file, or a read-only folder) is refused now, not after the
    run. The folder is claimed for this process (a second run on it is refused), and a ``.partial``
    sibling left by a killed run is removed, with a warning that says so (unless ``keep_leftover``:
    a caller that resumes from it).
    """
    from walker import folders

    if out is None:
        base = DEFAULT_OUTPUT_ROOT / default_name
        path, k = base, 1
        while (path / marker).exists():
            k += 1
            path = base.with_name(f"{base.name}-{k}")
    else:
        path = Path(out)
        if folders.is_partial(path):
            raise WalkerInputError(f"--out {path}: is the unfinished folder of another run; choose another folder")
        if path.exists() and not path.is_dir():
            raise WalkerInputError(f"--out {path}: exists and is not a folder")
        if (path / marker).exists() and not overwrite:
            raise WalkerInputError(f"--out {path}: already holds a previous run ({marker}); "
                                   "choose another folder or pass --overwrite")
    check_creatable(path, "--out")
    folders.claim(path)
    if overwrite and (path / marker).exists():
        _REPLACING.add(path.absolute())
    if not keep_leftover:
        clear_leftover(path)
    return path


def clear_leftover(folder: Path) -> None:
    """Remove the ``.partial`` sibling a killed run left beside ``folder`` (claimed), saying so."""
    from walker import folders

    partial = folders.leftover(folder)
    if partial is not None:
        folders.remove(partial)
        from gait_search.cli import warn

        warn(f"removed {partial}, the unfinished folder of a run that was killed")


def replaces(folder: Path) -> bool:
    """Does this process replace a previous run in ``folder`` (``--overwrite``)?"""
    return Path(folder).absolute() in _REPLACING


def write_beside(folder: Path) -> None:
    """The result files written into ``folder`` join its other files (a resumed training folder's
    checkpoint and model) instead of replacing the folder."""
    _REPLACING.discard(Path(folder).absolute())


def check_creatable(path: Path, option: str) -> None:
    """Refuse ``path`` now if a folder could not be created there later (a file on the way, or a
    read-only parent)."""
    import os

    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise WalkerInputError(f"{option} {path}: cannot create folder ({existing} is a file)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise WalkerInputError(f"{option} {path}: cannot create folder ({existing} is not writable)")
