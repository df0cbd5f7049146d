"""Static figures: the centre's trail of a trajectory (:func:`save_trajectory_png`), its gait diagram
(:func:`save_gait_diagram`) and the layout of the cirri (:func:`save_layout_figure`).

Lengths are in layout units (:data:`~walker.render.style.UNIT`), the units of the cirrus file.

Both are written atomically (``walker.io.save_figure``) at :data:`~walker.render.style.DPI`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from walker import layout
from walker.errors import WalkerInputError
from walker.render.canvas import (CENTRE, check_commands, check_states, frame_window, length_label, new_figure,
                                  save_figure, trail_box, trail_corners, unit_note, window_phrase)
from walker.render.style import (ATTACHED_COLOR, BODY_EDGE, BODY_FACE, COMMAND_COLOR, DPI, GRID_COLOR, LABEL_COLOR,
                                 MOVING_COLOR, RULE_COLOR, START_COLOR, SWING_COLOR, TRAIL_COLOR, UNIT)

TRAJECTORY_SIZE = (900, 720)  # pixels (W, H)
# gait diagram, in inches: margins around the rows, one row per cirrus
GAIT_LEFT, GAIT_RIGHT, GAIT_BOTTOM = 1.15, 0.25, 0.55
GAIT_TOP, GAIT_TOP_TITLED = 0.5, 0.75
GAIT_ROW = 0.28
GAIT_WIDTH = (7.0, 16.0)  # inches: the least and the most
GAIT_WIDTH_BASE, GAIT_WIDTH_PER_STEP = 3.0, 0.09  # inches, between those bounds
GAIT_ORDERS = ("front_to_back", "leg")
GAIT_LEFT_POSITIONS = 0.45  # inches more on the left when the row labels carry positions
LAYOUT_SIZE = (900, 520)  # pixels (W, H)


def save_trajectory_png(states, geometry, path, **options) -> Path:
    """Write :func:`trajectory_figure` of ``states`` to ``path`` (``*.png``, ``.svg`` or ``.pdf``)."""
    return save_figure(trajectory_figure(states, geometry, **options), path)


def trajectory_figure(states, geometry, *, legs=None, commands=None, title=None, frames=None):
    """The centre's trail over the gait, at its own zoomed scale, with distance, x and heading vs step.

    Top: ``(x - x0, y - y0)`` at equal scale, start and end marked, ``distance_x`` annotated.
    Bottom: ``x - x0`` and ``theta`` against the step. ``legs`` (T,) or ``commands`` (a list of legs
    per step) are checked and counted only. ``frames`` (``"A:B"`` or ``(A, B)``, a Python slice of
    the T+1 states; default: all, or the last 200 steps of a longer walk): the top panel shows the
    path of those states, from the first of them, and the bottom panels shade them in the whole walk.
    """
    states = check_states(states, geometry)
    T = states.shape[0] - 1
    given = check_commands(legs, commands, T, geometry.n_cirri)
    first, stop = frame_window(frames, T + 1)
    window = window_phrase(first, stop, T + 1)
    fig = new_figure(TRAJECTORY_SIZE)
    gs = fig.add_gridspec(2, 2, height_ratios=(1.25, 1.0), hspace=0.38, wspace=0.28,
                          left=0.09, right=0.97, top=0.86 if title else 0.89, bottom=0.08)
    ax = fig.add_subplot(gs[0, :])
    rel = states[:, CENTRE] - states[0, CENTRE]
    dist = float(rel[-1, 0])
    path_rel = states[first:stop, CENTRE] - states[first, CENTRE]  # the window's path, from its start
    ax.plot(path_rel[:, 0], path_rel[:, 1], color=TRAIL_COLOR, lw=1.4, label="centre")
    ax.plot([0], [0], ls="", marker="o", ms=8, color=START_COLOR, label=f"start (step {first})")
    ax.plot([path_rel[-1, 0]], [path_rel[-1, 1]], ls="", marker="s", ms=8, color=MOVING_COLOR,
            label=f"end (step {stop - 1})")
    box = trail_box(*trail_corners(path_rel), ax, TRAJECTORY_SIZE)
    ax.set_xlim(box[0], box[1])  # equal scale in x and y
    ax.set_ylim(box[2], box[3])
    ax.set_xlabel(length_label("x − x0"))
    ax.set_ylabel(length_label("y − y0"))
    ax.grid(True, lw=0.4, color=GRID_COLOR)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"path of the cell's centre (equal scale; {unit_note(geometry)})" +
                 (f"\n{window}, x0 and y0 at step {first}" if window else ""), fontsize=10)
    ax.annotate(f"distance x(T) − x(0) = {dist:.6f}\nper step = {dist / max(T, 1):.6f}", xy=(0.02, 0.96),
                xycoords="axes fraction", va="top", fontsize=9,
                bbox=dict(boxstyle="round", fc="white", ec=RULE_COLOR))
    steps = np.arange(T + 1)
    ax2 = fig.add_subplot(gs[1, 0])
    ax2.plot(steps, rel[:, 0], color=TRAIL_COLOR, lw=1.2)
    ax2.set_xlabel("step")
    ax2.set_ylabel(length_label("x − x0"))
    ax2.set_title("distance along x", fontsize=10)
    ax2.grid(True, lw=0.4, color=GRID_COLOR)
    ax3 = fig.add_subplot(gs[1, 1])
    ax3.plot(steps, states[:, layout.THETA], color=ATTACHED_COLOR, lw=1.2)
    ax3.set_xlabel("step")
    ax3.set_ylabel("heading θ (rad)")
    ax3.set_title("heading", fontsize=10)
    ax3.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useMathText=True)
    ax3.grid(True, lw=0.4, color=GRID_COLOR)
    if window:  # where the top panel's path lies in the walk
        for a in (ax2, ax3):
            a.axvspan(first, stop - 1, color=RULE_COLOR, alpha=0.5, lw=0, label="path above")
        ax2.legend(loc="best", fontsize=8)
    commands = ""
    if given is not None:  # joint commands also say how many cirri they moved
        joint = any(len(c) > 1 for c in given)
        commands = f"{sum(1 for c in given if c)} commands" + (f" of {sum(map(len, given))} cirri" if joint else "")
    # a result's title already names its layout (and leg cap); the subtitle names it otherwise
    named = bool(title) and geometry.name in title
    sub = (f"{geometry.n_cirri} cirri" if named else f"layout {geometry.name} ({geometry.n_cirri} cirri)") + \
        (f", {commands}" if commands else "")
    # the title (a planner's) already names the steps; without one, the subtitle does
    fig.suptitle(f"{title}\n{sub}" if title else f"{T} steps; {sub}", fontsize=11)
    return fig


def _check_modes(modes) -> np.ndarray:
    m = np.asarray(modes)
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise WalkerInputError(f"modes must be a (T+1, N) array, not shape {m.shape}")
    if not np.isin(m, (0, 1)).all():
        raise WalkerInputError("modes must be 0 (attached) or 1 (moving)")
    return m.astype(np.uint8)


def gait_rows(n: int, geometry=None, order: str | None = None) -> np.ndarray:
    """The 0-based legs of the gait diagram's rows, top first.

    ``order="front_to_back"`` (the default when ``geometry`` is given): by position along the cell
    axis, frontmost first (the initial heading is +x, so by the layout's x, larger first; ties in
    leg order). ``order="leg"`` (the default without a geometry): leg 1 first.
    """
    order = order or ("front_to_back" if geometry is not None else "leg")
    if order not in GAIT_ORDERS:
        raise WalkerInputError(f"gait diagram order must be one of {', '.join(GAIT_ORDERS)}, not {order!r}")
    if order == "leg":
        return np.arange(n)
    if geometry is None:
        raise WalkerInputError("a front-to-back gait diagram needs the layout (geometry=...)")
    return np.lexsort((np.arange(n), -np.asarray(geometry.bases[:, 0], dtype=np.float64)))


def save_gait_diagram(modes, path, **options) -> Path:
    """Write :func:`gait_diagram_figure` of ``modes`` to ``path`` (``*.png``, ``.svg`` or ``.pdf``)."""
    return save_figure(gait_diagram_figure(modes, **options), path)


def gait_diagram_figure(modes, *, legs=None, commands=None, names: Sequence[str] | None = None, title=None,
                        geometry=None, order: str | None = None, frames=None):
    """The gait diagram: one row per cirrus, a bar while it is attached (stance).

    Args:
        modes: (T+1, N) 0/1 modes; column t is the state after step t, drawn over [t - 0.5, t + 0.5].
        legs: (T,) 1-based commanded legs (0 = none): step t's command is marked by a red tick on
            the row of that leg at x = t - 0.5, the boundary where the toggle took effect.
        commands: instead of ``legs``, joint commands (a list per step of 1-based legs): every
            commanded cirrus of a step gets its tick.
        names: cirrus names (``names[i]`` is leg i+1) for the row labels (default: the geometry's).
        geometry: the layout: rows front to back and their labels name each cirrus's position.
        order: ``"front_to_back"`` (default with a geometry) or ``"leg"`` (leg 1 on top); see
            :func:`gait_rows`.
        frames: the columns drawn, ``"A:B"`` or ``(A, B)`` (a Python slice of the T+1 states,
            labelled with their own steps); default: all, or the last 200 steps of a longer walk
            (:func:`walker.render.canvas.frame_window`: a bar per step stays readable).
    """
    m = _check_modes(modes)
    commands = check_commands(legs, commands, m.shape[0] - 1, m.shape[1])
    first, stop = frame_window(frames, m.shape[0])
    window = window_phrase(first, stop, m.shape[0])
    m = m[first:stop]
    T1, n = m.shape
    if geometry is not None and geometry.n_cirri != n:
        raise WalkerInputError(f"modes hold {n} cirri, the layout {geometry.n_cirri}")
    if names is None and geometry is not None:
        names = geometry.names
    if names is not None and len(names) != n:
        raise WalkerInputError(f"names must hold {n} cirrus names, not {len(names)}")
    rows = gait_rows(n, geometry, order)
    front_to_back = geometry is not None and (order or "front_to_back") == "front_to_back"

    def label(i):
        text = f"{names[i]} (leg {i + 1})" if names is not None else f"leg {i + 1}"
        return f"{text}, x {geometry.bases[i, 0]:g}" if geometry is not None else text

    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    left, right, bottom, row_h = GAIT_LEFT + (GAIT_LEFT_POSITIONS if geometry is not None else 0.0), GAIT_RIGHT, GAIT_BOTTOM, GAIT_ROW
    top = GAIT_TOP_TITLED if title else GAIT_TOP
    width = float(np.clip(GAIT_WIDTH_BASE + GAIT_WIDTH_PER_STEP * T1, *GAIT_WIDTH))
    height = bottom + top + row_h * n
    fig = new_figure((int(round(width * DPI)), int(round(height * DPI))))
    ax = fig.add_axes((left / width, bottom / height, 1 - (left + right) / width, row_h * n / height))
    row_of = np.empty(n, dtype=np.int64)
    row_of[rows] = np.arange(n)[::-1]  # the first of ``rows`` on top
    for i in range(n):
        row = row_of[i]
        att = m[:, i] == 0
        edges = np.flatnonzero(np.diff(np.concatenate(([0], att.astype(np.int8), [0]))))
        runs = [(first + s - 0.5, e - s) for s, e in zip(edges[::2], edges[1::2])]  # runs of attached states
        ax.broken_barh([(first - 0.5, T1)], (row - 0.4, 0.8), facecolors=SWING_COLOR, edgecolor="none", zorder=0)
        if runs:
            ax.broken_barh(runs, (row - 0.32, 0.64), facecolors=ATTACHED_COLOR, edgecolor="none", zorder=1)
    if commands is not None:
        shown = range(max(first, 1) - 1, stop - 1)  # the steps into the drawn columns
        t = np.array([k + 1 for k in shown for _ in commands[k]], dtype=np.int64)
        ticked = np.array([leg for k in shown for leg in commands[k]], dtype=np.int64)
        if t.size:
            ax.plot(t - 0.5, row_of[ticked - 1], ls="", marker="|", ms=row_h * 72 * 0.8, mew=2.0,
                    color=COMMAND_COLOR, zorder=3)
    ax.set_yticks(range(n))
    ax.set_yticklabels([label(i) for i in rows[::-1]], fontsize=8)
    ax.set_ylabel(f"cirri, front (top) to back\nx: position along the cell axis ({UNIT})" if front_to_back else
                  "cirri, leg 1 on top", fontsize=9)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(first - 0.5, stop - 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins="auto"))
    ax.set_xlabel("step (column t = state after step t)" + (f"; {window}" if window else ""), fontsize=9)
    ax.tick_params(axis="x", labelsize=8)
    ax.grid(True, axis="x", lw=0.3, color=RULE_COLOR)
    ax.set_axisbelow(True)
    handles = [Patch(fc=ATTACHED_COLOR, label="attached (stance)"),
               Patch(fc=SWING_COLOR, ec=RULE_COLOR, label="moving (swing)")]
    if commands is not None:
        handles.append(Line2D([], [], ls="", marker="|", ms=8, mew=2.0, color=COMMAND_COLOR, label="commanded"))
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8, frameon=False,
              borderaxespad=0.2)
    if title:
        fig.text(0.5, 1 - 0.08 / height, title, ha="center", va="top", fontsize=10)
    return fig


def save_layout_figure(geometry, path, *, title=None) -> Path:
    """The layout of the cirri at the start: every base named (and its leg number) on the cell's
    outline, anterior/posterior and left/right marked, at equal scale in layout units.

    The cell heads along +x at the start, so anterior is +x. Left is +y when the plane is seen with
    +y 90° anticlockwise from +x (looking down on it); Larson's file does not say from which side
    of the cell it was drawn, so left/right are the file's, not necessarily the cell's own.
    """
    from matplotlib.patches import Polygon

    from walker.render.outline import body_outline

    bases = np.asarray(geometry.bases, dtype=np.float64)
    fig = new_figure(LAYOUT_SIZE)
    ax = fig.add_axes((0.09, 0.12, 0.82, 0.72 if title else 0.76))
    outline = body_outline(bases)
    ax.add_patch(Polygon(outline, closed=True, fc=BODY_FACE, ec=BODY_EDGE, lw=1.2, zorder=1))
    ax.plot(bases[:, 0], bases[:, 1], ls="", marker="o", ms=8, mfc=ATTACHED_COLOR, mec="white", zorder=3)
    for i, (name, (x, y)) in enumerate(zip(geometry.names, bases)):
        ax.annotate(f"{name} ({i + 1})", (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8,
                    color=LABEL_COLOR, zorder=4)
    c = geometry.centroid
    ax.plot([c[0]], [c[1]], ls="", marker="+", ms=9, mew=1.5, color=BODY_EDGE, zorder=2, label="centre (centroid)")
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    pad = 0.12 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    mid = 0.5 * (lo + hi)
    arrow = dict(arrowstyle="-|>", color=COMMAND_COLOR, lw=1.4)
    ax.annotate("", xy=(hi[0] + 0.9 * pad, mid[1]), xytext=(hi[0] + 0.1 * pad, mid[1]), arrowprops=arrow)
    for text, xy, ha, va, rot in (("anterior (heading +x)", (hi[0] + 0.5 * pad, mid[1] + 0.15 * pad), "center", "bottom",
                                   90),
                                  ("posterior", (lo[0] - 0.5 * pad, mid[1]), "center", "center", 90),
                                  ("left (+y)", (mid[0], hi[1] + 0.5 * pad), "center", "center", 0),
                                  ("right (−y)", (mid[0], lo[1] - 0.5 * pad), "center", "center", 0)):
        ax.text(*xy, text, ha=ha, va=va, rotation=rot, fontsize=9, color=COMMAND_COLOR)
    ax.set_xlabel(length_label("x"))
    ax.set_ylabel(length_label("y"))
    ax.grid(True, lw=0.4, color=GRID_COLOR)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.85)
    sub = (f"{geometry.name}: {geometry.n_cirri} cirri, name (leg number); {unit_note(geometry)}; "
           "left/right as the file's axes show them")
    fig.suptitle(f"{title}\n{sub}" if title else sub, fontsize=10)
    return save_figure(fig, path)
