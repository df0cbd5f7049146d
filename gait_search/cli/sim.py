"""``walker simulate`` and ``walker noisy``: the simulator itself, no planning."""

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from gait_search.cli import app
from gait_search.cli.common import OutputFormat, choice_of, physics_options


@app.command()
@physics_options
def simulate(
    legs: Annotated[Optional[str], typer.Option(
        help="Commands, one per step: 1-based legs, e.g. 12,3,2,14; '+' joins the legs of one step "
             "(5+6+7,4,0,1+2); 0 or - is a step without a command.")] = None,
    legs_file: Annotated[Optional[Path], typer.Option(help="Read the commands from a file (the --legs form; "
                                                           "commas or whitespace between steps).")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Seed for failed toggles when --p-switch < 1.")] = None,
    format: Annotated[OutputFormat, typer.Option("--format", help="text table or one JSON object.",
                                                 **choice_of(OutputFormat, "the output format"))] = OutputFormat.text,
    *, geometry, params,
):
    """Simulate a command sequence from the initial state (no gait rules: every command is executed).

    JSON keys: ``commands`` (a list per step of 1-based legs, [] for none), ``legs`` (only when no
    step commands several legs: the leg of each step, 0 for none), ``x, y, theta, modes, distance_x``.
    """
    from walker.commands import commands_as_lists, one_leg_view, parse_commands
    from walker.errors import WalkerInputError
    from gait_search.cli.common import check_seed

    check_seed(seed)
    if (legs is None) == (legs_file is None):
        raise WalkerInputError("give the legs with exactly one of --legs or --legs-file")
    if legs_file is not None:
        try:
            text = legs_file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise WalkerInputError(f"--legs-file {legs_file}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
        commands = parse_commands(text, geometry.n_cirri, str(legs_file))
    else:
        commands = parse_commands(legs, geometry.n_cirri, "--legs")
    one_leg = one_leg_view(commands, geometry.n_cirri, allow_empty=True)  # the format rule: legs when all are
    traj = _simulate(commands, geometry, params, seed)
    if format is OutputFormat.json:
        out = {"commands": commands_as_lists(commands, geometry.n_cirri)}
        if one_leg is not None:
            out["legs"] = one_leg
        out.update(x=traj.x.tolist(), y=traj.y.tolist(), theta=traj.theta.tolist(), modes=traj.modes.tolist(),
                   distance_x=traj.distance_x)
        sys.stdout.write(json.dumps(out) + "\n")
        return
    from rich.console import Console
    from rich.table import Table

    from walker.commands import command_legs
    from walker.gait import encode

    table = Table(title=f"{geometry.name}: {len(commands)} steps",
                  caption="x, y: centre (layout units); theta: heading (rad); state: the modes as one integer "
                          "(leg 1 the most significant bit); modes: legs 1..N, 0 = attached, 1 = moving")
    for name in ("step", "leg" if one_leg is not None else "command", "x", "y", "theta", "state"):
        table.add_column(name, justify="right", no_wrap=True)
    table.add_column("modes", no_wrap=True, min_width=geometry.n_cirri)  # never cut: one digit per leg
    for t in range(len(traj.x)):
        if not t:
            what = ""
        elif one_leg is not None:
            what = str(one_leg[t - 1])
        else:
            what = "+".join(map(str, command_legs(commands[t - 1], geometry.n_cirri))) or "0"
        table.add_row(str(t), what, f"{traj.x[t]:.6f}", f"{traj.y[t]:.6f}", f"{traj.theta[t]:.3e}",
                      str(encode(traj.modes[t])), "".join(map(str, traj.modes[t])))
    console = Console()
    console.print(table)
    console.print(f"distance_x = {traj.distance_x:.6f}")


def _simulate(commands, geometry, params, seed):
    """The trajectory of ``commands`` (:func:`walker.commands.simulate_commands`, the one path)."""
    from walker.commands import simulate_commands, step_legs
    from walker.model import Trajectory

    states = simulate_commands(commands, geometry, params, seed=seed)
    return Trajectory.from_states(states, step_legs(commands, geometry.n_cirri))


# short table headers (the full names are runs.csv's columns), and what each means
_NOISY_HEADERS = {"dx": "dx", "dy": "dy", "releases_spontaneous": "rel. spont.", "releases_pulled": "rel. pulled",
                  "mean_moving": "moving", "summed_displacement": "path"}
_NOISY_LEGEND = ("dx, dy: displacement of the centre (layout units); rel. spont.: cirri that let go by chance; "
                 "rel. pulled: cirri pulled loose by the stretch; moving: mean moving cirri per step; "
                 "path: path length of the centre (layout units)")


@app.command()
@physics_options(without=("detachment",))
def noisy(
    p10: Annotated[float, typer.Option("--p10", help="Probability per step that a moving cirrus attaches.")] = 0.3,
    p01: Annotated[float, typer.Option("--p01", help="Probability per step that an attached cirrus lets go.")] = 0.15,
    steps: Annotated[int, typer.Option(min=0, help="Steps per run.")] = 500,
    runs: Annotated[int, typer.Option(min=1, help="Independent runs.")] = 40,
    seed: Annotated[int, typer.Option(help="Seed of the spontaneous switching (same seed, same runs).")] = 0,
    format: Annotated[OutputFormat, typer.Option("--format", help="text table or one JSON object.",
                                                 **choice_of(OutputFormat, "the output format"))] = OutputFormat.text,
    out: Annotated[Optional[Path], typer.Option(
        help="Also write runs.csv (one row per run) and noisy.png (paths, dx distribution) into this folder.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Allow --out to hold a previous runs.csv.")] = False,
    *, geometry, params,
):
    """Larson's noisy walker: no commands, every cirrus switches spontaneously (release rule 'all', always)."""
    import dataclasses

    from walker.model import noisy_walk
    from gait_search.cli.common import check_seed

    check_seed(seed)
    folder = None
    if out is not None:
        from gait_search.noisy_runs import NOISY_CSV
        from gait_search.results import prepare_out_dir

        folder = prepare_out_dir(out, "", overwrite, marker=NOISY_CSV)
    params = dataclasses.replace(params, p10=p10, p01=p01, detachment="all")
    results = noisy_walk(steps, runs, geometry, params, seed=seed)
    title = f"noisy walker: P10={p10:g}, P01={p01:g}, {steps} steps, {runs} runs, seed {seed}"
    written = {}
    if folder is not None:
        from gait_search.noisy_runs import write_noisy

        written = write_noisy(results, folder, title)
    if format is OutputFormat.json:
        sys.stdout.write(json.dumps({"runs": [r.summary() for r in results]}) + "\n")
        return
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from gait_search.noisy_runs import RUN_COLUMNS

    table = Table("run", *(_NOISY_HEADERS[k] for k in RUN_COLUMNS), title=title, caption=_NOISY_LEGEND)
    for i, r in enumerate(results):
        s = r.summary()
        table.add_row(str(i), *(f"{s[k]:.4f}" if isinstance(s[k], float) else str(s[k]) for k in RUN_COLUMNS))
    table.add_section()
    means = {k: np.mean([r.summary()[k] for r in results]) for k in RUN_COLUMNS}
    table.add_row("mean", *(f"{means[k]:.4f}" for k in RUN_COLUMNS))
    Console().print(table)
    if written:
        print(f"noisy: {runs} runs -> {', '.join(str(p) for p in written.values())}")
