"""``walker render``: re-render the animation of any saved ``result.json``."""

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from walker.cli import app

PROGRESS_AFTER_S = 2.0  # show a progress bar once rendering has taken this long


def replay_result(path: Path):
    """Load ``result.json`` at ``path`` and re-simulate it: ``(result, geometry, params, states)``.

    The replayed centre must match the stored ``x`` (else the file does not describe this model).
    Every problem raises :class:`WalkerInputError` naming the file.
    """
    import math

    import numpy as np

    from walker.errors import WalkerInputError
    from walker.io import load_result, result_geometry
    from walker.model import simulate_states
    from walker.params import WalkerParams

    result = load_result(path)
    geometry = result_geometry(result, str(path))
    params = result["params"]
    if not isinstance(params, dict):
        raise WalkerInputError(f"{path}: 'params' must be an object of model parameters")
    try:
        params = WalkerParams(**params)
    except TypeError as exc:
        raise WalkerInputError(f"{path}: 'params': {exc}") from None
    except WalkerInputError as exc:
        raise WalkerInputError(f"{path}: 'params': {exc}") from None
    seed = result["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise WalkerInputError(f"{path}: 'seed' must be an integer or null")
    try:
        states = simulate_states(result["legs"], geometry, params, seed=seed)
    except WalkerInputError as exc:
        raise WalkerInputError(f"{path}: {exc}") from None
    x = result["x"]
    if not isinstance(x, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x):
        raise WalkerInputError(f"{path}: 'x' must be a list of numbers")
    if len(x) != states.shape[0]:
        raise WalkerInputError(f"{path}: 'x' holds {len(x)} values but the {len(result['legs'])} legs "
                               f"give {states.shape[0]} states")
    replayed = states[:, 0]
    stored = np.asarray(x, dtype=np.float64)
    err = np.abs(replayed - stored)
    tol = 1e-9 * np.maximum(1.0, np.abs(stored))
    if not np.all(err <= tol):
        t = int(np.argmax(err - tol))
        raise WalkerInputError(f"{path}: replaying the legs does not reproduce the stored x (step {t}: "
                               f"{replayed[t]!r} vs {stored[t]!r}); the file was made by another model")
    if not math.isfinite(float(replayed[-1])):
        raise WalkerInputError(f"{path}: the replayed trajectory is not finite")
    return result, geometry, params, states


class _Progress:
    """``progress(done, total)`` callback that shows a rich bar on stderr once rendering is slow."""

    def __init__(self, label: str):
        import time

        self.clock = time.perf_counter
        self.start = self.clock()
        self.label = label
        self.bar = None
        self.task = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if self.clock() - self.start < PROGRESS_AFTER_S or done >= total:
                return
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            console = Console(stderr=True)
            if not console.is_terminal:  # no live bar into logs or pipes
                self.bar = False
                return
            self.bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                                TimeRemainingColumn(), console=console, transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total)
        if self.bar:
            self.bar.update(self.task, completed=done)

    def close(self) -> None:
        if self.bar:
            self.bar.stop()


@app.command()
def render(
    result: Annotated[Path, typer.Argument(help="A saved result.json (from a planner or `walker search`).",
                                           show_default=False)],
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="Animation file, .gif or .mp4 (MP4 needs imageio-ffmpeg) "
                            "\\[default: animation.gif beside RESULT]")] = None,
    fps: Annotated[int, typer.Option(help="Frames per second (one frame per step, plus the initial state).")] = 10,
):
    """Re-simulate a saved result and render its animation: one frame per state, frame 0 the start."""
    import time

    from walker.errors import WalkerInputError

    if out is None:
        out = result.parent / "animation.gif"
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise WalkerInputError(f"--out {out}: the animation must be a .gif or .mp4 file")
    if fps < 1:
        raise WalkerInputError(f"--fps must be >= 1, not {fps}")
    if out.exists() and out.is_dir():
        raise WalkerInputError(f"--out {out}: is a folder")
    if out.resolve() == result.resolve():
        raise WalkerInputError(f"--out {out}: would overwrite the result file")

    res, geometry, _params, states = replay_result(result)
    from walker.render import save_animation

    T = states.shape[0] - 1
    distance = float(states[-1, 0] - states[0, 0])
    title = f"{res['planner']} · {geometry.name} · {T} steps · distance_x = {distance:.6f}"
    t0 = time.perf_counter()
    progress = _Progress(f"rendering {out.name}")
    try:
        save_animation(states, geometry, out, legs=res["legs"], fps=fps, title=title, progress=progress)
    except OSError as exc:
        raise WalkerInputError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    finally:
        progress.close()
    elapsed = time.perf_counter() - t0
    sys.stdout.write(f"{out}: {T + 1} frame{'s' if T else ''} ({T} steps, {fps} fps), distance_x = {distance:.6f}, "
                     f"rendered in {elapsed:.1f} s\n")
