"""The ``walker`` console script: :func:`gait_search.cli.main`, imported inside a guard.

Importing the command line (typer, every command's options) takes a few tenths of a second; a
Ctrl-C then would end in Python's traceback, so it is caught here and said in one line, as a
Ctrl-C is everywhere else (nothing has been written yet).
"""

import sys


def main(argv=None) -> int:
    try:
        from gait_search.cli import main as run
    except KeyboardInterrupt:
        print("walker: interrupted: nothing had been saved yet", file=sys.stderr)
        return 130
    return run(argv)
