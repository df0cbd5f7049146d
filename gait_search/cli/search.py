"""Planner commands, one per entry of the planner registry: ``walker mcts``, ``beam``, ``greedy``, ...

Each command's options are generated from its settings dataclass (:mod:`gait_search.configs`),
plus the option groups every planner shares (run, model, gait rules). Each writes a result folder
(:mod:`gait_search.results`) and prints one summary line.
"""

import typer

from gait_search import registry
from gait_search.cli import app
from gait_search.cli.common import format_seconds, planner_command, settings_options


def write_plan_folder(plan, out, animation: bool, fps: int, frames=None, pictures=None) -> None:
    """Write a plan's result folder, with a progress bar while the pictures are drawn (and one
    line first when they show a window of a long walk); ``pictures``: see :func:`run_planner`."""
    from gait_search.results import write_plan
    from gait_search.cli.progress import progress_bar, window_notice

    window_notice(frames, len(plan.legs) + 1)
    with progress_bar("drawing", total=len(plan.legs) + 1) as update:
        write_plan(plan, out, animation=animation, fps=fps, progress=lambda i, n: update(i, n), frames=frames,
                   pictures=pictures)


def summary(plan) -> str:
    """``20 steps, distance_x 2.642367 (99.9% of best known 2.6454)``."""
    from gait_search.reference import reference_record

    ref = reference_record(plan.problem, plan.distance_x)
    frac = f" ({ref['fraction_of_best']:.1%} of best known {ref['best_known']:.4f})" if ref else ""
    return f"{len(plan.legs)} steps, distance_x {plan.distance_x:.6f}{frac}"


def run_planner(planner: registry.Planner, settings, run, geometry, params, rules) -> None:
    """Plan (progress after ~1 s), write the result folder, print the summary line.

    Nothing is created before the plan exists; Ctrl-C at any moment ends with one line on stderr
    saying what was kept (exit 130). The still pictures are drawn by a second process, started
    first so that it imports matplotlib while this one loads numba and plans
    (:mod:`gait_search.picture_worker`).
    """
    from gait_search.picture_worker import PictureWorker

    pictures = PictureWorker()  # before anything here imports numba
    try:
        _plan_and_write(planner, settings, run, geometry, params, rules, pictures)
    finally:
        pictures.close()


def _plan_and_write(planner: registry.Planner, settings, run, geometry, params, rules, pictures) -> None:
    from gait_search.domain import Problem
    from gait_search.naming import folder_name
    from gait_search.results import WriteInterrupted, prepare_out_dir
    from gait_search.cli.progress import progress_bar

    name = planner.name
    problem = Problem(geometry, params, rules, run.steps)
    default = folder_name(name, geometry, rules, planner.label(settings, problem), f"steps{run.steps}",
                          f"seed{run.seed}")
    out = prepare_out_dir(run.out, default, run.overwrite)
    try:
        with progress_bar(f"{name} planning", total=run.steps) as update:
            plan = planner.plan(problem, settings, run.seed, update)
    except KeyboardInterrupt:
        raise interrupted("before the plan was made: nothing was saved") from None
    try:
        write_plan_folder(plan, out, run.animation, run.fps, run.frames, pictures)
    except WriteInterrupted as stop:
        missing = ", ".join(stop.missing)
        hint = f"; make the animation with: walker render {out}" if "animation.gif" in stop.missing and \
            "result.json" in stop.kept else ""
        raise interrupted(f"while writing: kept {', '.join(stop.kept) or 'nothing'} in {out}; not written: {missing}{hint}") \
            from None
    note = " [interrupted: partial plan saved]" if plan.extras.get("interrupted") else ""
    print(f"{name}: {summary(plan)}, search {format_seconds(plan.search_seconds)} -> {out}{note}")
    if plan.extras.get("interrupted"):
        raise typer.Exit(130)


def interrupted(what: str) -> typer.Exit:
    """Print the one line of a handled Ctrl-C and return the Exit (status 130) to raise."""
    import sys

    print(f"walker: interrupted {what}", file=sys.stderr)
    return typer.Exit(130)


def _register(planner: registry.Planner) -> None:
    def command(*, settings, run, geometry, params, rules):
        run_planner(planner, settings, run, geometry, params, rules)

    command.__name__ = planner.name
    command.__doc__ = planner.summary
    app.command(planner.name)(planner_command(settings_options(planner.config)(command)))


for _planner in registry.REGISTRY.values():
    if _planner.command:
        _register(_planner)
