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


def _print_version(value: bool) -> None:
    if value:
        from walker import __version__  # walker's top level imports no numba

        typer.echo(f"walker {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Larson's cirrus walker (Euplotes eurystomus): simulate it, search for its best gaits, analyse them."""

# Importing a command module registers its commands; a missing one is an error, not a smaller CLI.
from gait_search.cli import sim, search, render, learn, research, web  # noqa: E402,F401


_WARNINGS: list[str] = []


def warn(message: str) -> None:
    """A one-line warning, printed when the command ends (an input error prints its one line alone)."""
    _WARNINGS.append(message)


def _flush_warnings(rc: int) -> int:
    if rc != 2:
        for message in _WARNINGS:
            print(f"walker: warning: {message}", file=sys.stderr)
    _WARNINGS.clear()
    return rc


class _Interrupted(Exception):
    """Ctrl-C that a command did not handle itself (typer would turn it into a silent exit 130)."""


def _report_interrupts(command) -> None:
    """Make an unhandled Ctrl-C reach :func:`main` as ``_Interrupted``, from every command's
    callback and from the parsing of its options (where typer would return a silent 130)."""
    for sub in (command, *getattr(command, "commands", {}).values()):
        if sub.callback is not None:
            sub.callback = _reporting(sub.callback)
        sub.make_context = _reporting(sub.make_context)


def _reporting(function):
    import functools

    if getattr(function, "_reports_interrupts", False):
        return function

    @functools.wraps(function)
    def reporting(*args, **kwargs):
        try:
            return function(*args, **kwargs)
        except KeyboardInterrupt:
            raise _Interrupted() from None

    reporting._reports_interrupts = True
    return reporting


def _hide_flag_metavars() -> None:
    """typer's rich help prints a value type (``<bool>``) beside flags, which take no value (its
    plain help does not: ``TyperOption.get_help_record`` skips flags); show none there too."""
    from typer.core import TyperOption

    if getattr(TyperOption.display_type_rich, "_hides_flags", False):
        return
    shown = TyperOption.display_type_rich

    def display_type_rich(self, ctx):
        return None if self.is_flag else shown(self, ctx)

    display_type_rich._hides_flags = True
    TyperOption.display_type_rich = display_type_rich


def main(argv=None) -> int:
    """Console entry point: run the app with one-line errors and exit status 2 for bad input."""
    from walker.folders import release_all

    _WARNINGS.clear()
    try:
        return _flush_warnings(_run(argv))
    finally:
        release_all()  # the folders this command claimed (walker.folders): their lock files go


def _run(argv) -> int:
    from walker import kernel_cache
    from walker.errors import WalkerFault, WalkerInputError

    from gait_search.cli.progress import announce_compiles

    args = sys.argv[1:] if argv is None else list(argv)
    announce_compiles(next((a for a in args if not a.startswith("-")), ""))  # one line before a first compile
    kernel_cache.skip_scipy_blas()  # this process runs walker's kernels only, and none calls BLAS
    _hide_flag_metavars()
    try:
        command = typer.main.get_command(app)
        _report_interrupts(command)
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
    except WalkerFault as exc:  # a full disk, a lost cluster: the message says what was kept
        print(f"walker: error: {exc}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, _Interrupted):
        print(f"walker: interrupted: {_kept()}", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a write outside walker.io (a library's own file): still one line
        print(f"walker: error: {exc.filename or 'a file'}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return rv if isinstance(rv, int) else 0


def _kept() -> str:
    """What an interrupted command kept, truly: every file is written whole or not at all
    (:mod:`walker.io`), so the files it wrote are complete, and there are no others."""
    from walker.io import written_files

    files = [f for f in written_files() if f.exists()]  # a discarded .partial folder's are gone
    if not files:
        return "nothing had been saved yet"
    shown = ", ".join(str(f) for f in files[-3:])
    more = f" and {len(files) - 3} more" if len(files) > 3 else ""
    return f"kept {len(files)} complete file{'s' if len(files) > 1 else ''} ({shown}{more}); none is half-written"


if __name__ == "__main__":
    sys.exit(main())
