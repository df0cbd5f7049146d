"""``walker view`` and ``walker playground``: the walker in the browser (:mod:`gait_search.web`)."""

import sys
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from gait_search.cli import app
from gait_search.cli.common import physics_options, rules_options


@app.command()
def view(
    results: Annotated[List[Path], typer.Argument(
        metavar="RESULT", help="Result folders (or their result.json), from a planner command such as `walker mcts`, or a "
             "playground export; several are shown side by side on one step slider.", show_default=False)],
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="The page to write \\[default: viewer.html in the first result's folder].")] = None,
    open_page: Annotated[bool, typer.Option("--open", help="Open the page in the default browser.")] = False,
):
    """Write one self-contained interactive page of results: the cell in its real layout, its trail, the
    gait diagram; play, scrub, step with the arrow keys, hover a cirrus. No server, no network."""
    import time

    from walker.errors import WalkerInputError
    from gait_search.web.view import write_view

    if out is not None and out.suffix.lower() not in (".html", ".htm"):
        raise WalkerInputError(f"--out {out}: the page must be an .html file")
    t0 = time.perf_counter()
    path, size, payloads = write_view(results, out)
    steps = ", ".join(str(p["steps"]) for p in payloads)
    sys.stdout.write(f"{path}: {len(payloads)} result{'s' if len(payloads) > 1 else ''} ({steps} steps), "
                     f"{size / 2**20:.2f} MB, written in {time.perf_counter() - t0:.1f} s\n")
    if open_page:
        import webbrowser

        webbrowser.open(path.resolve().as_uri())


@app.command()
@physics_options
@rules_options
def playground(
    port: Annotated[int, typer.Option(help="Port on 127.0.0.1 (0: a free one, printed).")] = 0,
    seed: Annotated[int, typer.Option(help="Seed of the failed toggles when --p-switch < 1 (shown on the page).")] = 0,
    planner: Annotated[str, typer.Option(help="The planner Suggest and Auto ask: any registered one.")] = "mcts",
    set_: Annotated[Optional[List[str]], typer.Option(
        "--set", help="A planner setting, NAME=VALUE (repeatable), e.g. --set simulations=200.")] = None,
    horizon: Annotated[int, typer.Option(help="Steps the planner plans ahead for Suggest.")] = 20,
    export_dir: Annotated[Path, typer.Option(help="Where 'Save result folder' writes.")] = Path("outputs"),
    open_page: Annotated[bool, typer.Option("--open", help="Open the page in the default browser.")] = False,
    *, geometry, params, rules,
):
    """Step the cell yourself in the browser: click cirri to command them, undo, ask a planner (Suggest,
    Auto), export the run. A local server on 127.0.0.1; Ctrl-C stops it."""
    from walker.errors import WalkerInputError
    from gait_search.registry import get

    try:
        from gait_search.web.app import bind, create_app, server
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as exc:
        raise WalkerInputError(f"the playground needs the 'playground' extra ({exc.name} is missing): "
                               "pip install 'euplotes-walker[playground]'") from None
    from gait_search.web.session import Session

    if not 0 <= port <= 65535:
        raise WalkerInputError(f"--port must be 0..65535, not {port}")
    if horizon < 1:
        raise WalkerInputError(f"--horizon must be >= 1, not {horizon}")
    from gait_search.cli.common import check_seed

    check_seed(seed)
    entry = get(planner)
    settings = {}
    for item in set_ or []:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise WalkerInputError(f"--set {item!r}: expected NAME=VALUE")
        settings[name.strip()] = value
    entry.make(**settings)  # refuse bad settings now, not at the first Suggest
    geometry_file = _geometry_option()
    session = Session(geometry, params, rules, seed=seed, planner=entry.name, planner_settings=settings,
                      geometry_file=geometry_file, export_root=str(export_dir), horizon=horizon)
    sock = bind(port)
    host, actual = sock.getsockname()[:2]
    url = f"http://{host}:{actual}/"
    sys.stdout.write(f"walker playground: {url}  ({geometry.name}, {geometry.n_cirri} cirri, max {rules.max_legs} "
                     f"leg{'s' if rules.max_legs > 1 else ''} per step; Suggest asks {entry.name}); Ctrl-C stops it\n")
    sys.stdout.flush()
    if open_page:
        import webbrowser

        webbrowser.open(url)
    try:
        server(create_app(session)).run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    sys.stdout.write("walker playground: stopped\n")


def _geometry_option():
    """The ``--geometry`` file as given on the command line (for the export line), or None."""
    import importlib

    core = typer.Context.__mro__[1].__module__  # click.core, or typer._click.core where typer vendors click
    context = importlib.import_module(core.rsplit(".", 1)[0] + ".globals").get_current_context(silent=True)
    value = context.params.get("geometry_file") if context is not None else None
    return str(value) if value is not None else None


__all__ = ["view", "playground"]
