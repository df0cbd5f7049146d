"""Folders written whole, and one writer per folder.

A run never fills its result folder in place: it fills a hidden sibling, ``.NAME.partial``, and
renames that into place when it is done (:func:`building`). A kill at any instant therefore leaves
either the previous folder, untouched, or the new one, whole; the ``.partial`` sibling a killed run
leaves behind is hidden, is never read as a result (:func:`is_partial`), and is found and removed
(or resumed) by the next run into that folder (:func:`leftover`).

How the finished sibling takes the folder's place (:func:`commit`):

* no folder yet, or an empty one: one ``rename``;
* ``replace=True`` (``--overwrite`` of a previous run): the two folders swap names in one atomic
  ``renameat2(RENAME_EXCHANGE)`` (Linux), then the old one is deleted, so the folder holds this
  run's files only; elsewhere, two renames;
* otherwise (a folder holding files of no previous run, or a training folder being completed):
  the new files are moved in one by one, each atomically, the ``marker`` file last, so the folder
  shows a result only once all of it is there.

Two runs given the same folder are kept apart by a lock file beside it (``.NAME.lock``, via
``filelock``; the kernel drops it when the holder dies, even by SIGKILL): the second is refused
with one line (:func:`claim`). A claim is held until :func:`release` (which removes the lock file)
or the end of the process (a killed holder leaves the empty lock file, which the next run reuses).
"""

from __future__ import annotations

import ctypes
import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from walker.errors import WalkerFault, WalkerInputError

PARTIAL_SUFFIX = ".partial"
LOCK_SUFFIX = ".lock"
_HELD: dict[Path, object] = {}  # folder -> its FileLock, for the life of the process


def partial_of(folder: Path) -> Path:
    """The hidden sibling a run fills before it becomes ``folder``."""
    folder = Path(folder)
    return folder.with_name(f".{folder.name}{PARTIAL_SUFFIX}")


def is_partial(path: Path) -> bool:
    """Is ``path`` (or a folder above it) the unfinished sibling of a run (``.NAME.partial``)?"""
    return any(p.name.startswith(".") and p.name.endswith(PARTIAL_SUFFIX) for p in (Path(path), *Path(path).parents))


def final_path(path: Path) -> Path:
    """Where ``path``, inside a folder being built (``.NAME.partial/...``), will be once it is finished."""
    parts = [p[1:-len(PARTIAL_SUFFIX)] if p.startswith(".") and p.endswith(PARTIAL_SUFFIX) and len(p) > 9 else p
             for p in Path(path).parts]
    return Path(*parts)


def claim(folder: Path, option: str = "--out", create: bool = False) -> None:
    """Take the lock of ``folder`` for the rest of this process, or refuse in one line if another
    process holds it. Taking it again in the same process is a no-op. Where the folder's parent
    does not exist yet nothing is locked (nor created) unless ``create``: the writers claim again,
    with ``create``, before they write."""
    from filelock import FileLock, Timeout

    folder = Path(folder).absolute()
    if folder in _HELD or not (create or folder.parent.is_dir()):
        return
    lock = FileLock(folder.with_name(f".{folder.name}{LOCK_SUFFIX}"), blocking=False)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        lock.acquire()
    except Timeout:
        raise WalkerInputError(f"{option} {folder}: another walker run is writing there now; wait for it to "
                               "finish or choose another folder") from None
    except OSError as exc:
        raise WalkerInputError(f"{option} {folder}: cannot lock the folder ({exc.strerror or exc})") from None
    _HELD[folder] = lock


def release(folder: Path) -> None:
    """Give up the claim of ``folder`` (the lock file goes too); a folder not claimed is ignored."""
    lock = _HELD.pop(Path(folder).absolute(), None)
    if lock is not None:
        # unlinked while still held: a process that opened this file meanwhile finds it unlinked once
        # it gets the lock (filelock checks st_nlink) and takes a fresh one, so no two hold it
        Path(lock.lock_file).unlink(missing_ok=True)
        lock.release()


def release_all() -> None:
    """Give up every claim of this process (the CLI does at the end of each command)."""
    for folder in list(_HELD):
        release(folder)


def leftover(folder: Path) -> Path | None:
    """The ``.partial`` sibling a killed run left beside ``folder``, if any (call with the claim
    held: then no live run is filling it)."""
    partial = partial_of(folder)
    return partial if partial.is_dir() else None


def remove(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names of ``a`` and ``b`` in one step (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    errno = ctypes.get_errno()
    if errno in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: the filesystem cannot exchange
        return False
    raise OSError(errno, os.strerror(errno), str(b))


def commit(partial: Path, folder: Path, replace: bool = False, marker: str = "result.json",
           stale: tuple[str, ...] = ()) -> Path:
    """Put the finished ``partial`` in the place of ``folder`` (see the module docstring).

    When moving files into an existing folder, ``stale`` names files of an earlier result there
    that this one does not have (e.g. an animation it skipped): they are removed, so no file of
    another run sits beside this one's.
    """
    partial, folder = Path(partial), Path(folder)
    try:
        if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
            os.replace(partial, folder)  # rename(2) replaces an empty folder
        elif replace:
            if not _exchange(partial, folder):
                aside = folder.with_name(f".{folder.name}.old")
                remove(aside)
                os.rename(folder, aside)
                os.rename(partial, folder)
                partial = aside
            remove(partial)  # now the previous run's folder
        else:
            names = sorted(p.name for p in partial.iterdir())
            for name in stale:
                if name not in names:
                    (folder / name).unlink(missing_ok=True)
            for name in sorted(names, key=lambda n: n == marker):  # the marker last
                os.replace(partial / name, folder / name)
            partial.rmdir()
    except OSError as exc:
        raise WalkerFault(f"{folder}: cannot put the finished result in place ({exc.strerror or exc}); "
                          f"it is complete in {partial}") from None
    return folder


@contextmanager
def building(folder: Path, replace: bool = False, marker: str = "result.json", stale: tuple[str, ...] = (),
             keep_on_interrupt: bool = True):
    """Yield the ``.partial`` sibling of ``folder`` to write into; :func:`commit` it when the block
    ends. An error removes it (the folder stays as it was); Ctrl-C commits what was written when
    ``keep_on_interrupt`` (the writer has then marked the result as interrupted), or removes it."""
    folder = Path(folder)
    claim(folder, create=True)
    partial = partial_of(folder)
    remove(partial)
    try:
        partial.mkdir(parents=True)
    except OSError as exc:
        raise WalkerFault(f"{folder}: cannot create its folder ({exc.strerror or exc})") from None
    try:
        yield partial
    except KeyboardInterrupt:
        if keep_on_interrupt and (partial / marker).exists():
            commit(partial, folder, replace, marker, stale)
        else:
            remove(partial)
        raise
    except BaseException:
        remove(partial)
        raise
    commit(partial, folder, replace, marker, stale)
