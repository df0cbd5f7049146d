"""A result's still pictures drawn in a second process, while this one loads its kernels and plans.

A planner command spends its first second importing numba and loading the compiled kernels, and its
last one importing matplotlib and drawing the trajectory and the gait diagram. With a second core the
two can overlap: :class:`PictureWorker` forks at the start of the command, before numba loads (a
fork after it would copy LLVM's state), and the child imports matplotlib and waits. :meth:`send`
hands it the figures to draw (a figure function of :mod:`walker.render.figures` and its arguments,
by picture name); :meth:`receive` returns their PNG bytes, which this process writes. So every file
of a result folder is still written by one process, atomically: a Ctrl-C or a kill leaves nothing
the child half-made, and the files are the bytes the same functions draw in this process.

The two figures are drawn side by side: the child forks once more (matplotlib already loaded) and
each process draws one. The children ignore Ctrl-C (the terminal sends it to the whole process
group: this process decides what is kept, then ends them), die with their parent
(``PR_SET_PDEATHSIG``), and never write a file or to the screen. Where the worker cannot help (one
core, not Linux, a process that already runs threads, a long walk (:data:`MAX_JOB_BYTES`), a child
that died or failed), :meth:`receive` returns None and the caller draws the pictures itself, so any
error is reported as it always was.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

STILL_FIGURES = ("trajectory_figure", "gait_diagram_figure")  # what the child may be asked to draw
# The most array data a job may carry to the child (about 20,000 steps at 14 cirri). Overlapping saves
# the same second at any horizon, while copying the arrays costs time and memory in proportion: a longer
# walk takes tens of seconds and draws its pictures itself, with no copy.
MAX_JOB_BYTES = 16 * 2**20
# How long the command waits for the pictures before drawing them itself (they take about a second; a
# child that takes minutes is stuck, and the command must not be)
RECEIVE_TIMEOUT_S = 120.0
PR_SET_PDEATHSIG = 1  # linux/prctl.h: the signal a process gets when its parent dies


class PictureWorker:
    """The second process of a planner command (see the module docstring); a no-op where it cannot help."""

    def __init__(self):
        self._conn = self._process = None
        if not _worth_forking():
            return
        import multiprocessing

        context = multiprocessing.get_context("fork")
        parent_end, child_end = context.Pipe()
        process = context.Process(target=_serve, args=(child_end, os.getpid()), name="walker-pictures")
        try:
            process.start()
        except OSError:  # no memory or process slots left: draw here
            parent_end.close()
            return
        finally:
            child_end.close()
        self._conn, self._process = parent_end, process

    def send(self, figures: dict[str, tuple[str, tuple, dict]]) -> bool:
        """Ask the child to draw ``figures`` (picture name -> figure function, args, kwargs); False
        if it cannot, or if they carry more than :data:`MAX_JOB_BYTES` of arrays (then
        :meth:`receive` returns None)."""
        if self._conn is None:
            return False
        if _array_bytes(figures) > MAX_JOB_BYTES:
            self.close()
            return False
        try:
            self._conn.send(figures)
            return True
        except Exception:  # noqa: BLE001 - the child died, or the arguments do not pickle: draw here
            self.close()
            return False

    def receive(self) -> dict[str, bytes] | None:
        """The PNG bytes of each figure sent, by name, or None where the child did not draw them all
        (within :data:`RECEIVE_TIMEOUT_S`)."""
        if self._conn is None:
            return None
        try:
            if self._conn.poll(RECEIVE_TIMEOUT_S):
                return self._conn.recv()
        except (EOFError, OSError):  # the child died
            pass
        self.close()
        return None

    def close(self) -> None:
        """End the child (at once: it holds nothing that must be finished) and wait for it."""
        if self._process is not None:
            self._conn.close()
            if self._process.is_alive():
                self._process.kill()
            self._process.join()
            self._process.close()
        self._conn = self._process = None


def _array_bytes(figures: dict) -> int:
    import numpy as np

    values = [v for _, args, options in figures.values() for v in (*args, *options.values())]
    return sum(v.nbytes for v in values if isinstance(v, np.ndarray))


def _worth_forking() -> bool:
    """A second process pays only with a second core, and forks safely only from a single-threaded
    process (a lock another thread held would stay held in the child)."""
    # Linux only: elsewhere a forked child of a process using the system's libraries may crash
    # (macOS), or there is no fork at all (Windows)
    return sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) >= 2 and threading.active_count() == 1


def _serve(conn, parent: int) -> None:
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _end_with_parent(parent)
        _answer(conn)
    finally:
        os._exit(0)  # no exit handlers and no flush of the stdio buffers a fork copied: they are the parent's


def _answer(conn) -> None:
    # the imports this process exists to make ahead of time
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401

    import walker.render.figures  # noqa: F401

    try:
        job = conn.recv()
    except (EOFError, OSError):  # the command ended without pictures
        return
    try:
        answer = _draw_side_by_side(list(job.items()))
    except Exception:  # noqa: BLE001 - the parent draws them itself and reports the error as usual
        answer = None
    try:
        conn.send(answer)
    except OSError:
        pass


def _draw_side_by_side(figures: list) -> dict[str, bytes] | None:
    """Draw the first figure in a fork of this process (matplotlib is loaded: a fork costs
    milliseconds), the others here, at the same time; the bytes by name, or None if any failed."""
    if len(figures) < 2:
        return dict(_draw(*item) for item in figures)
    import multiprocessing

    context = multiprocessing.get_context("fork")
    here, there = context.Pipe()
    helper = context.Process(target=_draw_into, args=(there, figures[0], os.getpid()), daemon=True)
    helper.start()
    there.close()
    try:
        drawn = dict(_draw(*item) for item in figures[1:])
        first = here.recv()
    finally:
        helper.kill()
        helper.join()
    return None if first is None else {first[0]: first[1], **drawn}


def _draw_into(conn, figure, parent: int) -> None:
    try:
        _end_with_parent(parent)
        try:
            answer = _draw(*figure)
        except Exception:  # noqa: BLE001 - see _answer
            answer = None
        conn.send(answer)
    finally:
        os._exit(0)  # see _serve


def _draw(name: str, figure: tuple[str, tuple, dict]) -> tuple[str, bytes]:
    return name, still_png(figure)


def still_png(figure: tuple[str, tuple, dict]) -> bytes:
    """The PNG of ``figure`` (one of :data:`STILL_FIGURES`, its args and kwargs): what the children
    draw, and what the command draws itself when they cannot."""
    from walker.render import canvas, figures

    function, args, options = figure
    if function not in STILL_FIGURES:
        raise ValueError(f"the picture worker draws only {', '.join(STILL_FIGURES)}, not {function}")
    return canvas.png_bytes(getattr(figures, function)(*args, **options))


def _end_with_parent(parent: int) -> None:
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(0)
