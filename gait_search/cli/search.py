"""Planner commands: ``walker mcts``, ``beam``, ``greedy``, ``random``.

Each writes a result folder (see ``gait_search.results``) and prints one summary line.
"""

import sys
from typing import Annotated, Optional

import typer

from gait_search.cli import app
from gait_search import options
from gait_search.cli.common import choice_enum, planner_command


def write_plan_folder(plan, out, animation: bool, fps: int) -> None:
    """Write a plan's result folder, with a progress bar while the pictures are drawn."""
    from gait_search.results import write_plan
    from gait_search.cli.progress import progress_bar

    with progress_bar("drawing", total=len(plan.legs) + 1) as update:
        write_plan(plan, out, animation=animation, fps=fps, progress=lambda i, n: update(i, n))


def summary(plan) -> str:
    """``20 steps, distance_x 2.642367 (99.9% of best known 2.6454)``."""
    from gait_search.reference import reference_record

    ref = reference_record(plan.problem, plan.distance_x)
    frac = f" ({ref['fraction_of_best']:.1%} of best known {ref['best_known']:.4f})" if ref else ""
    return f"{len(plan.legs)} steps, distance_x {plan.distance_x:.6f}{frac}"


def run_planner(name: str, plan_fn, run, geometry, params, rules, label: str) -> None:
    """Plan (progress after ~1 s), write the result folder, print the summary line."""
    from gait_search.domain import Problem
    from gait_search.results import prepare_out_dir
    from gait_search.cli.progress import progress_bar

    problem = Problem(geometry, params, rules, run.steps)
    out = prepare_out_dir(run.out, f"{name}_{label}_steps{run.steps}_seed{run.seed}", run.overwrite)
    with progress_bar(f"{name} planning", total=run.steps) as update:
        plan = plan_fn(problem, run.seed, update)
    write_plan_folder(plan, out, run.animation, run.fps)
    note = " [interrupted: partial plan saved]" if plan.extras.get("interrupted") else ""
    print(f"{name}: {summary(plan)}, search {plan.search_seconds:.3f} s -> {out}{note}")
    if plan.extras.get("interrupted"):
        raise typer.Exit(130)


Leaf = choice_enum("Leaf", options.LEAF_MODES)
Final = choice_enum("Final", options.FINAL_CHOICES)
Backup = choice_enum("Backup", options.BACKUPS)
Score = choice_enum("Score", options.GREEDY_SCORES)
Ties = choice_enum("Ties", options.TIE_RULES)


@app.command()
@planner_command
def mcts(
    depth: Annotated[int, typer.Option(help="Search depth (commands looked ahead).")] = 4,
    simulations: Annotated[int, typer.Option(help="Simulations per step.")] = 100,
    time_budget: Annotated[Optional[float], typer.Option(help="Seconds of search per step (instead of --simulations).")] = None,
    exploration: Annotated[float, typer.Option(help="UCB1 constant on normalised values.")] = 4.0,
    gamma: Annotated[float, typer.Option(help="Discount inside the tree.")] = 1.0,
    leaf: Annotated[Leaf, typer.Option(help="Leaf evaluation.")] = Leaf("committed"),
    rollout_depth: Annotated[int, typer.Option(help="Rollout length (leaf rollout/greedy).")] = 4,
    final: Annotated[Final, typer.Option(help="Root choice: most visits, best mean, best return.")] = Final("best"),
    backup: Annotated[Backup, typer.Option(help="Node value: mean or max of the returns through it.")] = Backup("max"),
    reuse: Annotated[bool, typer.Option("--reuse/--no-reuse", help="Keep the subtree below the command taken.")] = True,
    *, run, geometry, params, rules,
):
    """Rolling-horizon, depth-limited MCTS: the gait that carries the cell farthest in x."""
    from gait_search.mcts import MCTSConfig, mcts_plan

    config = MCTSConfig(depth=depth, simulations=simulations, time_budget=time_budget, exploration=exploration,
                        gamma=gamma, leaf=leaf.value, rollout_depth=rollout_depth, final=final.value,
                        backup=backup.value, reuse=reuse)
    run_planner("mcts", lambda p, seed, cb: mcts_plan(p, config, seed, cb), run, geometry, params, rules,
                f"depth{depth}")


@app.command()
@planner_command
def beam(
    width: Annotated[int, typer.Option(help="Sequences kept per step.")] = 1000,
    *, run, geometry, params, rules,
):
    """Beam search (batched physics): the optimality yardstick."""
    from gait_search.beam import beam_search

    run_planner("beam", lambda p, seed, cb: beam_search(p, width, seed, cb), run, geometry, params, rules,
                f"width{width}")


@app.command()
@planner_command
def greedy(
    score: Annotated[Score, typer.Option(help="lagged: the displacement the command causes; immediate: the study's.")] = Score("lagged"),
    ties: Annotated[Ties, typer.Option(help="Tie-breaking: random (from the seed) or lowest leg.")] = Ties("random"),
    *, run, geometry, params, rules,
):
    """One-step greedy planner."""
    from gait_search.beam import greedy_plan

    run_planner("greedy", lambda p, seed, cb: greedy_plan(p, score.value, ties.value, seed, cb), run, geometry,
                params, rules, score.value)


@app.command("random")
@planner_command
def random_(*, run, geometry, params, rules):
    """A uniformly random legal gait."""
    from gait_search.baselines import random_plan

    run_planner("random", lambda p, seed, cb: random_plan(p, seed, cb), run, geometry, params, rules, "legal")
