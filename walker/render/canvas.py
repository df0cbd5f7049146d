"""What every picture needs: input checks, an Agg figure of an exact pixel size, its pixels, and
equal-scale limits for the centre's trail.

matplotlib loads only inside :func:`new_figure` (and :func:`save_figure`'s writer), never at import.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from walker import layout
from walker.errors import WalkerInputError
from walker.render.style import DPI, LABEL_COLOR, MIN_FRAME_SIZE, UNIT

CENTRE = slice(layout.CX, layout.CY + 1)  # the (x, y) columns of a state vector
TRAIL_MARGIN = 1.12  # the trail box is this much larger than the trail
TRAIL_MIN_HALF = 0.02  # a trail box's half-side is at least this fraction of its longer one ...
TRAIL_MIN_HALF_UNITS = 1e-3  # ... and at least this many units: a still centre still gets a readable box
LONG_WALK_WINDOW = 200  # steps: a longer walk's pictures show its last this many steps (unless told otherwise)


def length_label(what: str) -> str:
    """An axis label for a length: ``what`` and the unit (:data:`~walker.render.style.UNIT`)."""
    return f"{what} ({UNIT})"


def unit_note(geometry) -> str:
    """The unit convention in one phrase, with the cell's size to read it by."""
    return f"lengths in {UNIT}; the cell is {geometry.span:.0f} long"


# -- input checks ------------------------------------------------------------------------------------

def check_states(states, geometry) -> np.ndarray:
    """``states`` as a (T+1, S) float64 array of finite state vectors of ``geometry``'s cirri."""
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    n = geometry.n_cirri
    if arr.ndim != 2 or arr.shape[1] != layout.state_size(n):
        raise WalkerInputError(f"states must be (T+1, {layout.state_size(n)}) state vectors for {n} cirri, "
                               f"not shape {np.shape(states)}")
    if arr.shape[0] == 0:
        raise WalkerInputError("states is empty (need at least the initial state)")
    if not np.isfinite(arr).all():
        raise WalkerInputError("states contain NaN or inf")
    return arr


def check_legs(legs, steps: int, n: int) -> np.ndarray | None:
    """``legs`` as a (steps,) int64 array of 1-based legs (0 = no command), or None."""
    if legs is None:
        return None
    arr = np.asarray(list(legs), dtype=np.int64) if not isinstance(legs, np.ndarray) else legs.astype(np.int64)
    if arr.ndim != 1 or arr.shape[0] != steps:
        raise WalkerInputError(f"legs must hold one commanded leg per step ({steps}), not {arr.shape[0]}")
    if arr.size and (arr.min() < 0 or arr.max() > n):
        raise WalkerInputError(f"legs must lie in 0..{n} (0 = no command)")
    return arr


def check_commands(legs, commands, steps: int, n: int) -> list[list[int]] | None:
    """The commanded cirri of every step as lists of 1-based legs (``[]`` = none), or None.

    ``legs`` is the one-leg form ((T,) legs, 0 = none); ``commands`` the joint one (a list per step
    of 1-based legs, as ``result.json`` writes it). At most one of them may be given.
    """
    if commands is None:
        arr = check_legs(legs, steps, n)
        return None if arr is None else [[int(v)] if v else [] for v in arr]
    if legs is not None:
        raise WalkerInputError("give the commanded cirri as legs or as commands, not both")
    out = [[int(v) for v in step] for step in commands]
    if len(out) != steps:
        raise WalkerInputError(f"commands must hold one command per step ({steps}), not {len(out)}")
    if any(not 1 <= v <= n for step in out for v in step):
        raise WalkerInputError(f"commanded legs must lie in 1..{n}")
    return out


# -- windows of long walks ---------------------------------------------------------------------------

def parse_frames(text: str, option: str = "--frames") -> tuple[int | None, int | None]:
    """``"A:B"`` as ``(A, B)`` (either may be empty: ``None``), or a plain-words error."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        return tuple(int(p) if p.strip() else None for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise WalkerInputError(f"{option} must be A:B (frames A to B-1, e.g. 0:200 or -200:), not {text!r}") \
            from None


def frame_window(frames, n_frames: int, option: str = "--frames") -> tuple[int, int]:
    """The frames ``[start, stop)`` a picture of ``n_frames`` (T+1 states) shows.

    ``frames``: ``"A:B"`` or ``(A, B)``, frames A to B-1 like a Python slice (frame t is the state
    after step t; negative counts from the end, an empty end is the walk's); ``None``: the whole
    walk, or its last :data:`LONG_WALK_WINDOW` steps (frames T-200 to T) when it is longer.
    """
    if frames is None:
        return (max(0, n_frames - LONG_WALK_WINDOW - 1), n_frames)
    a, b = parse_frames(frames, option) if isinstance(frames, str) else frames
    start, stop, _ = slice(a, b).indices(n_frames)
    if stop - start < 1:
        raise WalkerInputError(f"{option} {'' if a is None else a}:{'' if b is None else b} holds no frame of "
                               f"this walk (frames 0 to {n_frames - 1})")
    return start, stop


def window_phrase(start: int, stop: int, n_frames: int) -> str:
    """``steps 99800-100000 of 100000`` (empty when the window is the whole walk)."""
    if (start, stop) == (0, n_frames):
        return ""
    return f"steps {start}-{stop - 1} of {n_frames - 1}"


def check_positive(value, what: str) -> float:
    """``value`` as a finite float > 0 (``what`` names it in the error)."""
    number = _as_number(value, what)
    if not (math.isfinite(number) and number > 0):
        raise WalkerInputError(f"{what} must be > 0, not {number}")
    return number


def _as_number(value, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise WalkerInputError(f"{what} must be a number, not {value!r}") from None


# -- figures and their pixels ------------------------------------------------------------------------

def new_figure(size):
    """A :class:`~matplotlib.figure.Figure` of ``size = (W, H)`` pixels on its own Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = int(size[0]), int(size[1])
    if w < MIN_FRAME_SIZE[0] or h < MIN_FRAME_SIZE[1]:
        raise WalkerInputError(f"frame size must be at least {MIN_FRAME_SIZE[0]}x{MIN_FRAME_SIZE[1]} pixels, "
                               f"not {w}x{h}")
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def canvas_rgb(fig, size) -> np.ndarray:
    """Draw ``fig`` and return its pixels as an (H, W, 3) uint8 array."""
    fig.canvas.draw()
    return buffer_rgb(fig.canvas, size)


def buffer_rgb(canvas, size) -> np.ndarray:
    """The pixels already drawn on ``canvas`` as an (H, W, 3) uint8 array of exactly ``size``."""
    buf = np.asarray(canvas.buffer_rgba())
    w, h = int(size[0]), int(size[1])
    rgb = buf[:h, :w, :3]
    if rgb.shape[:2] != (h, w):  # float rounding of the figure size; pad with white
        out = np.full((h, w, 3), 255, np.uint8)
        out[:rgb.shape[0], :rgb.shape[1]] = rgb
        return out
    return np.ascontiguousarray(rgb)


def save_figure(fig, path) -> Path:
    """Write ``fig`` atomically at :data:`DPI` and free it."""
    from walker.io import save_figure as write_figure

    write_figure(fig, path, dpi=DPI)
    fig.clear()
    return Path(path)


def png_bytes(fig) -> bytes:
    """The PNG :func:`save_figure` would write for ``fig`` (at :data:`DPI`), and free it."""
    from walker.io import figure_bytes

    data = figure_bytes(fig, ".png", DPI)
    fig.clear()
    return data


def trail_box(lo, hi, ax, size):
    """Limits ``(xmin, xmax, ymin, ymax)`` holding ``[lo, hi]`` at equal scale in axes ``ax``."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo) * TRAIL_MARGIN
    floor = max(float(half.max()) * TRAIL_MIN_HALF, TRAIL_MIN_HALF_UNITS)
    half = np.maximum(half, floor)
    pos = ax.get_position()
    fig_w, fig_h = size
    ratio = (pos.width * fig_w) / (pos.height * fig_h)
    if half[0] / half[1] < ratio:
        half[0] = half[1] * ratio
    else:
        half[1] = half[0] / ratio
    return (mid[0] - half[0], mid[0] + half[0], mid[1] - half[1], mid[1] + half[1])


def trail_corners(rel: np.ndarray):
    """``(lo, hi)`` corners of a trail ``(x - x0, y - y0)`` and its start ``(0, 0)``."""
    return np.minimum(rel.min(axis=0), 0.0), np.maximum(rel.max(axis=0), 0.0)


def label_collection(names, fontsize: float, dpi: float):
    """A PathCollection holding the outline of each name, centred on its offset, in pixels."""
    from matplotlib.collections import PathCollection
    from matplotlib.font_manager import FontProperties
    from matplotlib.path import Path as MPath
    from matplotlib.textpath import TextPath
    from matplotlib.transforms import IdentityTransform

    prop = FontProperties(family="DejaVu Sans")
    paths = []
    for name in names:
        tp = TextPath((0, 0), str(name), size=fontsize, prop=prop)
        v = tp.vertices.copy()
        if len(v):
            lo, hi = v.min(axis=0), v.max(axis=0)
            v = (v - 0.5 * (lo + hi)) * (dpi / 72.0)  # points to pixels
        paths.append(MPath(v, tp.codes))
    coll = PathCollection(paths, offsets=np.zeros((len(paths), 2)), transform=IdentityTransform(),
                          facecolors=LABEL_COLOR, edgecolors="none", zorder=6)
    coll.set_snap(False)  # snapped to the pixel grid, a glyph under a pixel wide (l, i) can vanish
    return coll
