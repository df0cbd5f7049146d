"""Write a plan's result folder: ``result.json``, ``sequence.txt``, ``coordinates.csv``,
``analysis.json``, ``trajectory.png``, ``gait_diagram.png`` and ``animation.gif``.

The data files come first, so a run interrupted while its animation renders keeps them. Every
file is written atomically. For a given seed every file is byte-identical from run to run, except
the measured ``search_seconds`` in ``result.json``.
"""

from __future__ import annotations

from pathlib import Path

import walker
from walker import io
from walker.gait import encode
from gait_search.analysis import analyze_plan
from gait_search.plan import Plan
from gait_search.reference import reference_record


def plan_record(plan: Plan, beam_best: float | None = None) -> dict:
    """The ``result.json`` object of a plan."""
    traj, problem = plan.trajectory, plan.problem
    return {
        "planner": plan.planner,
        "settings": plan.settings,
        "seed": plan.seed,
        "version": walker.__version__,
        "search_seconds": plan.search_seconds,
        "steps": int(len(plan.legs)),
        "legs": [int(v) for v in plan.legs],
        "distance_x": traj.distance_x,
        "x": io.as_float_list(traj.x),
        "y": io.as_float_list(traj.y),
        "theta": io.as_float_list(traj.theta),
        "gait_states": [encode(m) for m in traj.modes],
        "rules": problem.rules.to_dict(),
        "params": problem.params.to_dict(),
        "geometry": io.geometry_record(problem.geometry),
        "reference": reference_record(problem, traj.distance_x, beam_best),
        "interrupted": bool(plan.extras.get("interrupted", False)),
        "extras": {k: v for k, v in plan.extras.items() if k != "interrupted"},
    }


def write_plan(plan: Plan, out_dir: str | Path, *, animation: bool = True, fps: int = 10,
               beam_best: float | None = None, progress=None) -> dict[str, Path]:
    """Write the whole result folder of ``plan``; returns the paths written, by kind.

    ``progress(i, total)`` is called while the animation renders.
    """
    out = Path(out_dir)
    traj = plan.trajectory
    record = plan_record(plan, beam_best)
    paths = {
        "result": io.write_json(out / "result.json", record),
        "sequence": io.write_text(out / "sequence.txt",
                                  io.format_sequence(plan.planner, plan.legs, traj.modes, traj.x, traj.y)),
        "coordinates": io.write_text(out / "coordinates.csv",
                                     io.format_coordinates_csv(plan.legs, traj.x, traj.y, traj.theta,
                                                               record["gait_states"])),
    }
    paths["analysis"] = io.write_json(out / "analysis.json", analyze_plan(plan))
    paths.update(draw_plan(plan, out, animation=animation, fps=fps, progress=progress))
    return paths


def draw_plan(plan: Plan, out: Path, *, animation: bool = True, fps: int = 10, progress=None) -> dict[str, Path]:
    """The pictures of a plan: trajectory, gait diagram and (optionally) the animation."""
    from walker import render
    from walker.model import simulate_states

    problem = plan.problem
    states = simulate_states(plan.legs, problem.geometry, problem.params, seed=plan.seed)
    title = f"{plan.planner}: {len(plan.legs)} steps, distance {plan.distance_x:.4f}"
    paths = {
        "trajectory": render.save_trajectory_png(states, problem.geometry, out / "trajectory.png",
                                                 legs=plan.legs, title=title),
        "gait_diagram": render.save_gait_diagram(plan.trajectory.modes, out / "gait_diagram.png", legs=plan.legs,
                                                 names=problem.geometry.names, title=title),
    }
    if animation:
        paths["animation"] = render.save_animation(states, problem.geometry, out / "animation.gif", legs=plan.legs,
                                                   fps=fps, title=title, progress=progress)
    return paths
