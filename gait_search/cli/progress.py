"""Progress on stderr: bars that appear only for work that lasts (rich), and the first-compile notice.

``with progress_bar("mcts", total=100) as update: ... update(done)`` shows nothing for work that
ends within ``delay`` seconds and a rich bar (with elapsed and remaining time) after, so quick
commands print clean output and slow ones show they are alive. Nothing is drawn when stderr is not
a terminal (logs, pipes, tests). :func:`compile_notice` says, before a long first compile, why the
command is silent for a while.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager


@contextmanager
def progress_bar(description: str, total: int | None = None, delay: float = 1.0, enabled: bool = True):
    """Yield ``update(completed, total=None, **fields)``; the bar starts after ``delay`` seconds."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
        TimeRemainingColumn

    console = Console(stderr=True)
    enabled = enabled and console.is_terminal  # no live bars into logs and pipes
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
                        console=console, transient=False)
    task = progress.add_task(description, total=total, info="")
    started_at = time.perf_counter()
    shown = False

    def update(completed: int, new_total: int | None = None, info: str | None = None) -> None:
        nonlocal shown
        fields = {"info": info} if info is not None else {}
        progress.update(task, completed=completed, total=new_total if new_total is not None else None, **fields)
        if enabled and not shown and time.perf_counter() - started_at >= delay:
            progress.start()
            shown = True

    try:
        yield update
    finally:
        if shown:
            progress.refresh()
            progress.stop()


def compile_notice(what: str = "the simulation kernels", seconds: str = "10-15 s") -> bool:
    """Print a one-line notice on stderr when numba is about to compile ``what`` (about ``seconds``): when no
    run of these exact kernel sources has filled the kernel cache yet (:func:`walker.kernel_cache.is_warm`,
    so after an install or an edit of the kernels). Returns whether it printed."""
    from walker import kernel_cache

    if kernel_cache.is_warm():
        return False
    kernel_cache.mark_announced()
    print(f"walker: compiling {what} (once for this version of the code, about {seconds})...", file=sys.stderr,
          flush=True)
    return True


def announce_compiles(command: str = "") -> None:
    """From now on, the first kernel compile of this process (a cold cache: after an install or an edit of
    the kernels) is preceded by one line on stderr (:func:`walker.kernel_cache.announce_compiles`), its
    estimate the last compile of the same ``command``."""
    from walker import kernel_cache

    kernel_cache.announce_compiles(
        lambda seconds: print(f"walker: compiling the kernels, once for this version of the code, about {seconds} s...",
                              file=sys.stderr, flush=True),
        wait=lambda: print("walker: waiting for another walker process to finish compiling into the kernel cache...",
                           file=sys.stderr, flush=True),
        key=command)


def window_notice(frames, n_frames: int) -> bool:
    """Say on stderr, in one line, when the pictures of a walk of ``n_frames`` states show a window
    of it (``frames``, or the default window of a long walk); returns whether it printed."""
    from walker.render.canvas import LONG_WALK_WINDOW, frame_window, window_phrase

    start, stop = frame_window(frames, n_frames)
    phrase = window_phrase(start, stop, n_frames)
    if not phrase:
        return False
    why = "as --frames asked" if frames is not None else \
        f"a long walk: the last {LONG_WALK_WINDOW} steps by default; --frames A:B shows others"
    print(f"walker: the pictures show {phrase} ({why})", file=sys.stderr, flush=True)
    return True
