"""Research workflows: ``walker sweep``, ``walker compare``, ``walker analyze``.

Each produces a table on stdout and files (CSV and a figure, or ``analysis.json``); the work
lives in :mod:`gait_search.sweep`, :mod:`gait_search.compare` and :mod:`gait_search.analysis`.
"""

import sys
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from gait_search import registry
from gait_search.cli import app
from gait_search.cli.common import OutputFormat, choice_enum, choice_of, format_seconds, physics_options, \
    rules_options

SweepPlanner = choice_enum("SweepPlanner", registry.names(commands_only=True))
# where the cells of sweep and compare run (gait_search.cells): the local pool or a Dask cluster
WorkersOption = Annotated[Optional[int], typer.Option(
    help="Worker processes of the local pool (default: all cores; 1 = no pool).")]
SchedulerOption = Annotated[Optional[str], typer.Option(
    help="Run the cells on a Dask cluster instead: its scheduler's address, e.g. tcp://HOST:8786 "
         "(needs the cluster extra, dask.distributed).")]


def _parse_sets(items, what: str = "--set") -> dict:
    from gait_search.sweep import parse_assignment

    return dict(parse_assignment(item, what) for item in items or [])




@app.command()
@physics_options
@rules_options
def sweep(
    depths: Annotated[Optional[str], typer.Option(
        help="MCTS depths to sweep, e.g. 1-10 or 1,2,4,8 (shorthand for --vary depth=...); default 1-10.")] = None,
    steps: Annotated[int, typer.Option(help="Horizon of every run (commands).")] = 15,
    seeds: Annotated[str, typer.Option(help="Seeds of every value: N = seeds 0..N-1, or a list/range (1,5,9 or 3-7).")] = "10",
    simulations: Annotated[Optional[int], typer.Option(
        help="MCTS simulations per step (default 100, the study's).")] = None,
    planner: Annotated[SweepPlanner, typer.Option(help="The planner whose setting is swept.",
                                                  **choice_of(SweepPlanner, "the planner"))] = SweepPlanner.mcts,
    vary: Annotated[Optional[str], typer.Option(
        help="The swept setting and its values, NAME=v1,v2,... (any setting of the planner, steps, or a "
             "model parameter such as p_switch), e.g. exploration=0.5,1,2.")] = None,
    set_: Annotated[Optional[List[str]], typer.Option(
        "--set", help="A fixed planner setting NAME=VALUE (repeatable), e.g. --set leaf=zero.")] = None,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    out: Annotated[Optional[Path], typer.Option(
        help="Sweep folder (default: a new folder under outputs/); a sweep.csv there is resumed.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Discard the cells already in --out/sweep.csv.")] = False,
    *, geometry, params, rules, allow_unstable,
):
    """Sweep one planner setting (MCTS depth by default, as the study's Figure 2): sweep.csv and sweep.png.

    Cells run in parallel processes; the same command run again resumes (with or without --out: an
    identical sweep's folder is found), so Ctrl-C or a kill loses no finished cell.
    """
    from walker.errors import WalkerInputError
    from gait_search.results import prepare_out_dir
    from gait_search.cli.progress import progress_bar
    from gait_search.cells import check_backend
    from gait_search.sweep import parse_assignment, parse_list, parse_seeds, run_sweep, sweep_figure
    from gait_search.sweep.run import convert_value, plan_sweep, sweep_variables

    name = planner.value
    fixed = _parse_sets(set_)
    if vary is not None:
        variable, text = parse_assignment(vary, "--vary")
        values = parse_list(text, "--vary")
        if depths is not None:
            if variable == "depth":
                raise WalkerInputError("give the depths once: --depths or --vary depth=...")
            depth_values = parse_list(depths, "--depths")
            if len(depth_values) != 1:
                raise WalkerInputError(f"one variable at a time: with --vary {variable}=..., --depths is a single "
                                       "fixed depth")
            fixed["depth"] = depth_values[0]
    else:
        if name != "mcts":
            example = {"beam": "width=100,300,1000", "greedy": "ties=random,lowest", "random": "steps=10,20,40"}.get(
                name, "p_switch=0.8,1.0")
            raise WalkerInputError(f"--planner {name} has no depth: say what to sweep with --vary (e.g. --vary {example})")
        variable, values = "depth", parse_list(depths or "1-10", "--depths")
    valid = sweep_variables(name)  # the planner's settings, steps and the model parameters
    if variable not in valid:
        raise WalkerInputError(f"--vary: {name} has no setting {variable!r}; valid names: {', '.join(valid)}")
    if name != "mcts" and depths is not None:
        raise WalkerInputError(f"--depths is an MCTS setting, not one of {name}'s")
    for value in values:  # refuse bad values naming the option the user typed
        convert_value(name, variable, value, "--vary" if vary is not None else "--depths")
    if simulations is not None:
        if name != "mcts":
            raise WalkerInputError(f"--simulations is an MCTS setting, not one of {name}'s")
        if variable == "simulations":
            raise WalkerInputError("--simulations is the swept variable; give its values with --vary only")
        fixed["simulations"] = simulations
    seed_list = parse_seeds(seeds)
    if steps < 1:
        raise WalkerInputError(f"--steps must be >= 1, not {steps}")
    plan = plan_sweep(name, variable, values, seed_list, steps, fixed, geometry, params, rules, allow_unstable)
    check_backend(workers, scheduler)  # before any output: a bad scheduler leaves nothing behind
    from gait_search.naming import folder_name

    label = folder_name(f"sweep_{name}_{variable}", geometry, rules, f"steps{steps}" if variable != "steps" else "")
    folder = prepare_out_dir(out, label, overwrite=True, marker="sweep.csv") if out is not None else \
        _sweep_folder(plan, label)
    with progress_bar(f"sweep {variable}", total=len(values) * len(seed_list)) as update:
        result = run_sweep(name, variable, values, seed_list, steps, fixed, geometry, params, rules, folder,
                           workers, overwrite, progress=lambda d, t: update(d, t), scheduler=scheduler,
                           allow_unstable=allow_unstable)
    figure = None
    if result.cells():
        figure = sweep_figure(result, folder / "sweep.png")
    _print_sweep(result)
    files = f"{result.path}" + (f", {figure}" if figure else "")
    print(f"sweep: {result.computed + result.skipped} of {len(result.values) * len(result.seeds)} cells "
          f"({result.computed} computed, {result.skipped} already in sweep.csv) in {result.wall_seconds:.1f} s "
          f"-> {files}")
    if result.interrupted:
        print(f"walker: interrupted: the finished cells are in {result.path}; run the same command with "
              f"--out {folder} to resume", file=sys.stderr)
        raise typer.Exit(130)


def _sweep_folder(plan, label: str) -> Path:
    """The default folder of a sweep: ``outputs/LABEL`` (``-2``, ``-3``, ...), the first that is new
    or holds cells of this very sweep, which is then resumed (and the one line says so)."""
    from walker.errors import WalkerInputError
    from gait_search.results import DEFAULT_OUTPUT_ROOT, prepare_out_dir

    base, k = DEFAULT_OUTPUT_ROOT / label, 1
    while True:
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        csv_path = path / "sweep.csv"
        if not csv_path.exists():
            return prepare_out_dir(path, label, marker="sweep.csv")
        try:
            found = len(plan.resumable(csv_path))
        except WalkerInputError:  # another sweep's folder: try the next name
            k += 1
            continue
        print(f"sweep: resuming {path}: {found} of {len(plan.values) * len(plan.seeds)} cells are there already",
              file=sys.stderr)
        return prepare_out_dir(path, label, overwrite=True, marker="sweep.csv")


def _print_sweep(result) -> None:
    from rich.console import Console
    from rich.table import Table

    from gait_search.sweep import format_value

    table = Table(title=f"{result.planner}: distance vs {result.variable}, {len(result.seeds)} seeds",
                  caption="distance: distance_x (layout units), mean ± sample sd over the runs; min, max: over "
                          "the runs; time: mean search_seconds (the search alone)")
    table.add_column(result.variable, no_wrap=True)
    for name in ("runs", "distance", "min", "max", "time"):
        table.add_column(name, justify="right", no_wrap=True)
    for s in result.summary():
        table.add_row(format_value(s["value"]), str(s["n"]), f"{s['distance_mean']:.4f} ± {s['distance_sd']:.4f}",
                      f"{s['distance_min']:.4f}", f"{s['distance_max']:.4f}", format_seconds(s["seconds_mean"]))
    Console().print(table)


@app.command()
@physics_options
@rules_options
def compare(
    steps: Annotated[int, typer.Option(help="Horizon of every run (commands).")] = 20,
    seeds: Annotated[str, typer.Option(help="Seeds of every planner: N = seeds 0..N-1, or a list/range.")] = "10",
    planners: Annotated[str, typer.Option(help="Planners to compare, in table order.")] = "random,greedy,beam,mcts",
    dqn: Annotated[Optional[Path], typer.Option(help="A trained DQN model (walker train-dqn) to compare too.")] = None,
    width: Annotated[Optional[int], typer.Option(help="Beam width (default 1000).")] = None,
    depth: Annotated[Optional[int], typer.Option(help="MCTS depth (default 4).")] = None,
    simulations: Annotated[Optional[int], typer.Option(help="MCTS simulations per step (default 100).")] = None,
    set_: Annotated[Optional[List[str]], typer.Option(
        "--set", help="Another planner setting PLANNER.NAME=VALUE (repeatable), e.g. --set mcts.leaf=zero.")] = None,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    out: Annotated[Optional[Path], typer.Option(help="Result folder (default: a new folder under outputs/).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Allow --out to hold a previous comparison.")] = False,
    *, geometry, params, rules,
):
    """Random, greedy, beam and MCTS (and a trained DQN) on one horizon: table, compare.csv, compare.png."""
    from walker.errors import WalkerInputError
    from gait_search.results import prepare_out_dir
    from gait_search.cli.progress import progress_bar
    from gait_search.cells import check_backend
    from gait_search.compare import parse_planners, run_compare, write_compare
    from gait_search.sweep import parse_seeds

    names = parse_planners(planners)
    overrides: dict[str, dict] = {}
    for item in set_ or []:
        key, sep, rest = item.partition(".")
        if not sep or "=" not in rest:
            raise WalkerInputError(f"--set: expected PLANNER.NAME=VALUE, not {item!r}")
        overrides.setdefault(key.strip().lower(), {}).update(_parse_sets([rest]))
    for option, planner, setting, value in (("--width", "beam", "width", width), ("--depth", "mcts", "depth", depth),
                                            ("--simulations", "mcts", "simulations", simulations)):
        if value is None:
            continue
        if planner not in names:
            raise WalkerInputError(f"{option} is a {planner} setting, and {planner} is not compared")
        overrides.setdefault(planner, {})[setting] = value
    seed_list = parse_seeds(seeds)
    if steps < 1:
        raise WalkerInputError(f"--steps must be >= 1, not {steps}")
    check_backend(workers, scheduler)  # before any output: a bad scheduler leaves nothing behind
    from gait_search.naming import folder_name

    from walker import folders
    from walker.io import remove_temporaries
    from gait_search.compare import JOURNAL_NAME
    from gait_search.results import replaces

    folder = prepare_out_dir(out, folder_name("compare", geometry, rules, f"steps{steps}"), overwrite,
                             marker="compare.csv", keep_leftover=True)
    # every finished run goes to a journal in the hidden sibling at once; a stopped or killed run
    # leaves it there, and the same command resumes from it (walker.folders)
    partial = folders.partial_of(folder)
    journal = partial / JOURNAL_NAME
    total = (len(names) + (dqn is not None)) * len(seed_list)
    with progress_bar("compare", total=total) as update:
        result = run_compare(steps, seed_list, names, overrides, dqn, geometry, params, rules, workers,
                             progress=lambda d, t: update(d, t), scheduler=scheduler, journal=journal)
    if result.resumed:
        print(f"compare: resumed {result.resumed} finished runs from {partial}, left by a run that was stopped",
              file=sys.stderr)
    _print_compare(result)
    if result.interrupted:
        print(f"walker: interrupted: the {len(result.rows)} finished runs are kept in {journal}; run the same "
              "command again to finish the comparison", file=sys.stderr)
        raise typer.Exit(130)
    remove_temporaries(partial)  # a killed run may have been writing these files already
    names_written = {kind: path.name for kind, path in write_compare(result, partial).items()}
    journal.unlink()
    folders.commit(partial, folder, replaces(folder), marker="compare.csv")
    paths = {kind: folder / name for kind, name in names_written.items()}
    print(f"compare: {len(result.rows)} runs in {result.wall_seconds:.1f} s -> {paths['csv']}"
          + (f", {paths['figure']}" if "figure" in paths else ""))


def _print_compare(result) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"planners on {result.steps} steps, {len(result.seeds)} seeds",
                  caption="distance: distance_x (layout units), mean ± sample sd over the runs; min, max: over "
                          "the runs; of best: mean distance / best known; time: mean search_seconds (the "
                          "search alone)")
    table.add_column("planner", no_wrap=True)
    for name in ("runs", "distance", "min", "max", "of best", "time"):
        table.add_column(name, justify="right", no_wrap=True)
    for s in result.summary:
        frac = "" if s["fraction_mean"] is None else f"{s['fraction_mean']:.1%}"
        table.add_row(s["planner"], str(s["n"]), f"{s['distance_mean']:.4f} ± {s['distance_sd']:.4f}",
                      f"{s['distance_min']:.4f}", f"{s['distance_max']:.4f}", frac, format_seconds(s["seconds_mean"]))
    console = Console()
    console.print(table)
    if result.best is not None:
        console.print(f"best = {result.best:.6f} ({result.best_source})")


@app.command()
def analyze(
    result: Annotated[Path, typer.Argument(help="A result.json (or the folder holding it).")],
    format: Annotated[OutputFormat, typer.Option("--format", help="text tables or the JSON object.",
                                                 **choice_of(OutputFormat, "the output format"))] = OutputFormat.text,
    out: Annotated[Optional[Path], typer.Option(help="Also write the analysis to this JSON file.")] = None,
):
    """Gait analysis of a saved result: period, duty factors, steady speed, front-to-back index."""
    from walker.io import dumps_json, write_json
    from gait_search.analysis import analyze as run_analysis

    from gait_search.results import replay_result, replayed_trajectory, result_commands

    record, geometry, _params, states = replay_result(result)
    traj = replayed_trajectory(record, states)
    joint = None if "legs" in record else result_commands(record, geometry.n_cirri)
    analysis = run_analysis(traj.legs, traj, geometry, joint)
    analysis["planner"] = record.get("planner")
    if out is not None:
        write_json(out, analysis)
    if format is OutputFormat.json:
        sys.stdout.write(dumps_json(analysis))
        return
    _print_analysis(analysis, str(result))


RELEASE_GROUPS_SHOWN = 8  # the most frequent groups in the text table; JSON has all


def _print_analysis(a: dict, source: str) -> None:
    from rich.console import Console
    from rich.table import Table

    def num(v, spec=".6f"):
        return "none" if v is None else format(v, spec)

    t = Table("quantity", "value", title=f"gait analysis: {source}", show_header=False)
    t.add_row("planner", str(a.get("planner")))
    t.add_row("steps", str(a["steps"]))
    t.add_row("distance_x", num(a["distance_x"]))
    t.add_row("mean speed (distance / step)", num(a["mean_speed"]))
    if a["period"] is None:
        t.add_row("command period", "none (no periodic tail)")
    else:  # both in steps (one command per step), whatever the leg cap: see gait_search.analysis
        p, cycle = a["period"], a["cycle"]
        t.add_row("command period (steps)", f"{p}: the commands repeat every {p} step{'s' if p > 1 else ''}")
        t.add_row("gait cycle (steps)", "none: the stance pattern does not repeat" if cycle is None else
                  f"{cycle}: commands and stance repeat" + (f" ({cycle // p} command periods)" if cycle != p else ""))
        t.add_row("periodic window", f"commands {a['periodic_start']}..{a['periodic_end'] - 1} "
                                     f"(transient {a['transient_steps']}, {a['periodic_fraction']:.0%} of the gait)")
        cycle_commands = a.get("cycle_commands") or [[leg] if leg else [] for leg in a["cycle_legs"] or []]
        if cycle_commands:
            t.add_row(f"one gait cycle ({len(cycle_commands)} commands)",
                      " ".join("+".join(map(str, c)) or "0" for c in cycle_commands))
        if a["steady_speed"] is not None:
            w = a["steady_window"]
            t.add_row("steady speed", f"{a['steady_speed']:.6f} per step (x[{w[1]}] - x[{w[0]}] over {w[1] - w[0]} steps)")
    f = a["front_to_back"]
    if f["index"] is None:
        t.add_row("front-to-back index", "none" + (" (no gait cycle)" if a["period"] is None else ""))
    else:
        order = " ".join(f"{n}+{o}" for n, o in zip(f["release_order"], f["release_offsets"]))
        t.add_row("front-to-back index", f"{f['index']:+.3f} ({f['direction']}, {f['n_releases']} releases: {order})")
    lpc = a["legs_per_command"]
    if lpc["mean"] is not None:
        hist = ", ".join(f"{k}: {v}" for k, v in enumerate(lpc["histogram"]) if v)
        t.add_row("legs per command", f"mean {lpc['mean']:.2f} (commands by legs {hist})")
    groups = a["release_groups"]
    if groups:
        shown = ", ".join(f"{'+'.join(g['cirri'])} x{g['count']}" for g in groups[:RELEASE_GROUPS_SHOWN])
        more = f" (+{len(groups) - RELEASE_GROUPS_SHOWN} more in --format json)" if len(groups) > RELEASE_GROUPS_SHOWN else ""
        t.add_row("release groups", shown + more)
    console = Console()
    console.print(t)
    c = Table("leg", "cirrus", "x", "commands", "per cycle", "releases / cycle", "duty factor", "steady duty",
              title="cirri (front = larger x)")
    for r in a["cirri"]:
        c.add_row(str(r["leg"]), r["name"], f"{r['x']:g}", str(r["commands"]),
                  "" if r["commands_per_cycle"] is None else str(r["commands_per_cycle"]),
                  "" if r["releases_per_cycle"] is None else str(r["releases_per_cycle"]),
                  num(r["duty_factor"], ".2f"), num(r["steady_duty_factor"], ".2f") if a["cycle"] else "")
    console.print(c)
