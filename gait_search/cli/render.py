"""``walker render``: re-render the animation of any saved ``result.json`` (or its folder)."""

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from gait_search.cli import app


@app.command()
def render(
    result: Annotated[Path, typer.Argument(help="A saved result.json, or the result folder holding it (from a "
                                                "planner command such as `walker mcts`, or `walker play-dqn`).",
                                           show_default=False)],
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="Animation file, .gif or .mp4 (MP4 needs imageio-ffmpeg) "
                            "\\[default: animation.gif beside RESULT]")] = None,
    fps: Annotated[int, typer.Option(help="Frames per second (one frame per step, plus the initial state).")] = 10,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing animation file.")] = False,
    frames: Annotated[Optional[str], typer.Option(
        help="Steps to animate, A:B: frames A to B-1 (frame t = the state after step t; negative counts from the "
             "end) \\[default: all; the last 200 steps of a longer walk].")] = None,
):
    """Re-simulate a saved result and render its animation: one frame per state, frame 0 the start."""
    import time

    from walker.errors import WalkerInputError
    from gait_search.results import record_title, result_path

    result = result_path(result)
    if out is None:
        out = result.parent / "animation.gif"
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise WalkerInputError(f"--out {out}: the animation must be a .gif or .mp4 file")
    if fps < 1:
        raise WalkerInputError(f"--fps must be >= 1, not {fps}")
    if frames is not None:
        from walker.render.canvas import parse_frames

        parse_frames(frames)  # the syntax now; the window against the walk once it is loaded
    if out.exists() and out.is_dir():
        raise WalkerInputError(f"--out {out}: is a folder")
    if out.resolve() == result.resolve():
        raise WalkerInputError(f"--out {out}: would overwrite the result file")
    if out.exists() and not overwrite:
        raise WalkerInputError(f"{out}: exists; pass --overwrite to replace it, or choose another --out")

    from gait_search.results import replay_result
    from gait_search.cli.progress import progress_bar
    from walker.render import save_animation

    res, geometry, _params, states = replay_result(result)

    T = states.shape[0] - 1
    distance = float(states[-1, 0] - states[0, 0])
    title = record_title(res, T, distance)
    from walker.render.canvas import frame_window
    from gait_search.cli.progress import window_notice

    start, stop = frame_window(frames, T + 1)
    window_notice(frames, T + 1)
    t0 = time.perf_counter()
    try:
        with progress_bar(f"rendering {out.name}", total=stop - start) as update:
            save_animation(states, geometry, out, commands=res.get("commands"),
                           legs=None if "commands" in res else res["legs"], fps=fps, title=title, progress=update,
                           frames=(start, stop))
    except OSError as exc:
        raise WalkerInputError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    except KeyboardInterrupt:  # the file is written atomically: it is whole or absent
        print(f"walker: interrupted: {out} was " + ("left as it was" if out.exists() else "not written"),
              file=sys.stderr)
        raise typer.Exit(130) from None
    elapsed = time.perf_counter() - t0
    shown = stop - start
    steps = f"{T} steps" if shown == T + 1 else f"steps {start}-{stop - 1} of {T}"
    sys.stdout.write(f"{out}: {shown} frame{'s' if shown > 1 else ''} ({steps}, {fps} fps), distance_x = {distance:.6f}, "
                     f"rendered in {elapsed:.1f} s\n")
