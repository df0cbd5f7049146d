"""The ``walker`` console script: :func:`gait_search.cli.main`, imported inside a guard, and ended
without the interpreter's teardown.

Importing the command line (typer, every command's options) takes a few tenths of a second; a
Ctrl-C then would end in Python's traceback, so it is caught here and said in one line, as a
Ctrl-C is everywhere else (nothing has been written yet).

Once a command has returned, Python would spend about a third of a second tearing down the modules
and objects numba and LLVM made (measured: ``benchmarks/bench_horizon.py --only warm``), with
nothing left to do: every result file was written whole (temp + rename) and closed before the
command returned. So the last exit handler flushes the two streams and leaves with ``os._exit``.
It runs after every other ``atexit`` handler (they run last-registered first, and it is registered
before anything else is imported), so logging, multiprocessing, Dask and TensorBoard still close
as they do on a normal exit. An exception that escapes (a bug) skips it: Python prints the
traceback and exits as it always does. This is the console script's entry only: a program that runs
a command in its own process calls :func:`gait_search.cli.main`, which returns.
"""

import atexit
import os
import sys


def main(argv=None) -> int:
    status: list[int] = []  # filled when the command returns; empty if an exception escapes
    atexit.register(_exit_now, status)
    try:
        from gait_search.cli import main as run
    except KeyboardInterrupt:
        print("walker: interrupted: nothing had been saved yet", file=sys.stderr)
        status.append(130)
        return 130
    status.append(run(argv))
    return status[0]


def _exit_now(status: list[int]) -> None:
    """The last exit handler: flush stdout and stderr and end the process with the command's status."""
    if not status:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (walker ... | head) or a closed stream: nothing to keep
            pass
    os._exit(status[0])
