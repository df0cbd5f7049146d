"""The ``walker`` command line: one typer app, commands registered by the modules below.

Every command module imports only typer at the top; numba, matplotlib, gymnasium and torch load
inside the commands, so ``walker --help`` stays fast.

Errors: bad options and bad input files exit with status 2 and one line on stderr
(``walker: error: ...``), never a traceback. Ctrl-C exits 130 after the command has saved what it
had.
"""

import sys

import typer

# typer >= 0.24 vendors click as typer._click; take the exception classes from wherever typer's are.
_clickexc = sys.modules[typer.BadParameter.__module__]

app = typer.Typer(
    name="walker",
    help="Larson's cirrus walker (Euplotes eurystomus): simulate it, search for its best gaits, analyse them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

from gait_search.cli import sim as _sim  # noqa: E402,F401  (registers commands)
from gait_search.cli import search as _search  # noqa: E402,F401

for _optional in ("gait_search.cli.render", "gait_search.cli.learn", "gait_search.cli.research"):
    try:
        __import__(_optional)
    except ModuleNotFoundError as _exc:  # a module of this package not written yet
        if _exc.name != _optional:
            raise


def fail(message: str, code: int = 2) -> "typer.Exit":
    """Print one error line and return the Exit to raise."""
    print(f"walker: error: {message}", file=sys.stderr)
    return typer.Exit(code)


def main(argv=None) -> int:
    """Console entry point: run the app with one-line errors and exit status 2 for bad input."""
    from walker.errors import WalkerInputError

    command = typer.main.get_command(app)
    try:
        rv = command.main(args=argv, prog_name="walker", standalone_mode=False)
    except _clickexc.NoArgsIsHelpError:  # "walker" alone: typer has printed the help
        return 2
    except _clickexc.UsageError as exc:
        hint = f" (see: walker {exc.ctx.command.name} --help)" if exc.ctx and exc.ctx.command.name != "walker" else ""
        print(f"walker: error: {exc.format_message()}{hint}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("walker: interrupted", file=sys.stderr)
        return 130
    except WalkerInputError as exc:
        print(f"walker: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("walker: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
