"""The frame: the cell drawn at one state (:class:`FrameRenderer`), and :func:`render_rgb`.

The cell moves ~0.1 layout units per step against a ~390-unit body, so its motion is read in the
large panel, left: the centre's trail at its own zoomed scale, in layout units. Right, a small
overview of the cell in its real layout, the view centred on the cell: the body outline, every
cirrus coloured by mode and named, the magnified tethers of the attached ones (the view holds their
tips), the commanded cirrus ringed (its name beside the ring, never under it), the centre marked on
the outline (a marker at the centre itself would sit on cirrus h), a heading arrow in the corner and
a scale bar; below it the read-outs and the legend.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np

from walker import layout
from walker.errors import WalkerInputError
from walker.render.canvas import (CENTRE, buffer_rgb, canvas_rgb, check_states, label_collection, length_label,
                                  new_figure, trail_box, trail_corners)
from walker.render.outline import (body_outline, label_shift, nice_number, outline_crossings, rotation,
                                   tether_magnification, tether_segments, tether_tips)
from walker.render.style import (ANIMATION_SIZE, ATTACHED_COLOR, BODY_EDGE, BODY_FACE, COMMAND_COLOR, DPI,
                                 FULL_TRAIL_COLOR, GRID_COLOR, MOVING_COLOR, RGB_FRAME_SIZE,
                                 SCALE_COLOR, START_COLOR, TETHER_COLOR, TRAIL_COLOR, UNIT)

FONT_SIZE = 8.5  # points, at ANIMATION_SIZE; a frame of another size scales fonts, lines and markers
MIN_SCALE = 0.55  # ... but not below this factor
PANEL_TOP, PANEL_TOP_TITLED = 0.93, 0.87  # figure fraction where the panels end (below the title, if any)
READOUT_AT = (0.585, 0.385)  # figure fraction: the read-outs' top left corner, below the overview
LEGEND_AT = (0.575, 0.0)  # figure fraction: the legend's lower left corner
VIEW_MARGIN = 1.06  # the cell window is this much larger than the outline (or the tethers) at its widest
MAX_VIEW_HEADINGS = 720  # headings sampled to size a window (finer spacing changes nothing visible)
COMPASS_AT, COMPASS_LENGTH = (0.82, 0.06), 0.13  # axes fraction: the heading arrow's tail, its length
SCALE_BAR_X, SCALE_BAR_Y, SCALE_TEXT_Y = 0.04, 0.035, 0.045  # axes fraction: the scale bar, its text
RING_SIZE = 1.75  # the commanded ring's diameter, in base-marker sizes
LABEL_GAP = 1.0  # points between the commanded ring and a cirrus name
RENDERER_CACHE_SIZE = 4  # figures kept by render_rgb, one per (geometry, size)


def _panels(top: float):
    """Rectangles (figure fraction) of the zoomed trail panel (left, large) and the cell overview
    (right, its title fitting under ``top``)."""
    return (0.085, 0.12, 0.45, top - 0.19), (0.575, 0.43, 0.415, top - 0.47)


class FrameRenderer:
    """One figure with all the artists of a frame, created once; :meth:`draw` updates their data.

    Args:
        geometry: the layout (names, initial bases: the body outline is built from them).
        size: (W, H) pixels.
        title: text at the top of the frame.
        total_steps: shown as ``step t / total`` when given.
        thetas: headings the view must fit (the overview's window is sized to hold the outline
            at all of them); default: only the heading of each drawn state.
        trail_extent: ``((xmin, ymin), (xmax, ymax))`` of ``(x - x0, y - y0)`` the trail panel must
            hold, fixing its view (an animation knows its whole trail); default: fitted to each frame.
        full_trail: (K, 2) whole trail (``x - x0, y - y0``) drawn faint behind the trail so far.
        tether_reach: ``(half-width, half-height)`` the window must hold around the centre for the
            drawn tethers of every state (an animation knows them); default: those of each frame.
        magnify: the factor tethers are drawn magnified by (default :func:`tether_magnification`).
    """

    def __init__(self, geometry, size=ANIMATION_SIZE, *, title=None, total_steps=None, thetas=None,
                 trail_extent=None, full_trail=None, tether_reach=None, magnify=None):
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Polygon

        self.geometry = geometry
        self.n = geometry.n_cirri
        self.size = (int(size[0]), int(size[1]))
        self.total_steps = total_steps
        self.magnify = tether_magnification(geometry) if magnify is None else float(magnify)
        self.lock = threading.Lock()
        c0 = geometry.centroid
        self.outline0 = body_outline(geometry.bases) - c0  # body frame, relative to the centre
        self.centre_marks0 = outline_crossings(self.outline0)
        self.trail_box = None
        self._fixed_window = None
        if thetas is not None:
            hx, hy = self._window(thetas)
            if tether_reach is not None:
                hx, hy = max(hx, tether_reach[0] * VIEW_MARGIN), max(hy, tether_reach[1] * VIEW_MARGIN)
            self._fixed_window = (hx, hy)

        W, H = self.size
        scale = max(MIN_SCALE, min(W / ANIMATION_SIZE[0], H / ANIMATION_SIZE[1]))
        fs = FONT_SIZE * scale
        self.fig = fig = new_figure(self.size)
        fig.patch.set_facecolor("white")

        trail_panel, cell_panel = _panels(PANEL_TOP_TITLED if title else PANEL_TOP)
        self.tr = tr = fig.add_axes(trail_panel)
        tr.tick_params(labelsize=fs * 0.85, length=2, pad=1)
        tr.set_title("centre of the cell, zoomed: its trail", fontsize=fs, pad=4 * scale)
        tr.set_xlabel(length_label("x − x0"), fontsize=fs * 0.9, labelpad=1)
        tr.set_ylabel(length_label("y − y0"), fontsize=fs * 0.9, labelpad=1)
        tr.ticklabel_format(style="sci", scilimits=(-2, 3), useMathText=True)
        tr.xaxis.get_offset_text().set_fontsize(fs * 0.75)
        tr.yaxis.get_offset_text().set_fontsize(fs * 0.75)
        tr.set_aspect("auto")
        tr.grid(True, lw=0.4, color=GRID_COLOR)
        self.ax = ax = fig.add_axes(cell_panel)
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color(GRID_COLOR)
        ax.set_title("the whole cell (overview)", fontsize=fs * 0.9, pad=3 * scale)
        ax.set_aspect("auto")
        if title:
            fig.text(0.5, 0.985, title, ha="center", va="top", fontsize=fs * 1.1)

        # cell artists
        self.body = Polygon(self.outline0, closed=True, fc=BODY_FACE, ec=BODY_EDGE, lw=1.0 * scale, zorder=1)
        ax.add_patch(self.body)
        self.tethers = LineCollection([], colors=TETHER_COLOR, linewidths=1.4 * scale, zorder=3,
                                      capstyle="round")
        ax.add_collection(self.tethers)
        (self.heading,) = ax.plot([], [], color=BODY_EDGE, lw=1.4 * scale, zorder=2, transform=ax.transAxes)
        (self.heading_tip,) = ax.plot([], [], ls="", marker=">", ms=5 * scale, color=BODY_EDGE, zorder=2,
                                      transform=ax.transAxes)
        self.heading_text = ax.text(COMPASS_AT[0] - 0.02, COMPASS_AT[1], "heading", transform=ax.transAxes,
                                    fontsize=fs * 0.7, color=SCALE_COLOR, va="center", ha="right")
        # the centre, marked where the outline crosses the line through it across the heading
        (self.centre,) = ax.plot([], [], ls="", marker="d", ms=5 * scale, color=BODY_EDGE, zorder=2)
        ms = 6.0 * scale
        (self.att,) = ax.plot([], [], ls="", marker="o", ms=ms, mfc=ATTACHED_COLOR, mec="white", mew=0.5,
                              zorder=4)
        (self.mov,) = ax.plot([], [], ls="", marker="D", ms=ms * 0.9, mfc=MOVING_COLOR, mec="white", mew=0.5,
                              zorder=4)
        (self.cmd,) = ax.plot([], [], ls="", marker="o", ms=ms * RING_SIZE, mfc="none", mec=COMMAND_COLOR,
                              mew=1.4 * scale, zorder=5)
        # cirrus names: one collection of glyph outlines (pixel units) placed at the bases; much
        # cheaper to redraw than N text artists. Each stands clear of the ring its base may get.
        self.labels = label_collection(geometry.names, fs * 0.75, DPI)
        self.labels.set_offset_transform(ax.transData)
        clearance = (self.ring_radius_points() + LABEL_GAP * scale) * DPI / 72.0
        for path in self.labels.get_paths():
            path.vertices = path.vertices + label_shift(np.ptp(path.vertices, axis=0) / 2, clearance)
        ax.add_collection(self.labels, autolim=False)
        (self.scalebar,) = ax.plot([], [], color=SCALE_COLOR, lw=2 * scale, transform=ax.transAxes, zorder=6,
                                   solid_capstyle="butt")
        self.scaletext = ax.text(SCALE_BAR_X, SCALE_TEXT_Y, "", transform=ax.transAxes, fontsize=fs * 0.7,
                                 color=SCALE_COLOR, va="bottom", ha="left")

        # trail artists
        (self.full_trail,) = tr.plot([], [], color=FULL_TRAIL_COLOR, lw=0.9, zorder=1)
        if full_trail is not None:
            self.full_trail.set_data(full_trail[:, 0], full_trail[:, 1])
        (self.trail,) = tr.plot([], [], color=TRAIL_COLOR, lw=1.6 * scale, zorder=2)
        (self.trail_start,) = tr.plot([0.0], [0.0], ls="", marker="o", ms=5 * scale, color=START_COLOR, zorder=3)
        (self.trail_now,) = tr.plot([], [], ls="", marker="o", ms=6 * scale, color=MOVING_COLOR, zorder=4)
        if trail_extent is not None:
            self.trail_box = box = trail_box(trail_extent[0], trail_extent[1], tr, self.size)
            tr.set_xlim(box[0], box[1])
            tr.set_ylim(box[2], box[3])

        # read-outs and legend (right column, below the overview)
        self.info = fig.text(*READOUT_AT, "", fontsize=fs * 0.95, va="top", ha="left", family="monospace",
                             linespacing=1.3)
        handles = [
            Line2D([], [], ls="", marker="o", ms=ms * 0.9, mfc=ATTACHED_COLOR, mec="white", label="attached (0)"),
            Line2D([], [], ls="", marker="D", ms=ms * 0.85, mfc=MOVING_COLOR, mec="white", label="moving (1)"),
            Line2D([], [], color=TETHER_COLOR, lw=1.4 * scale, label=f"tether p−b ×{self.magnify:g}"),
            Line2D([], [], ls="", marker="o", ms=ms * 1.3, mfc="none", mec=COMMAND_COLOR, mew=1.2 * scale,
                   label="commanded"),
            Line2D([], [], ls="", marker="d", ms=5 * scale, color=BODY_EDGE, label="centre (on the outline)"),
            Line2D([], [], ls="-", marker="o", ms=4 * scale, color=TRAIL_COLOR, mfc=START_COLOR, mec=START_COLOR,
                   label="trail, start"),
        ]
        fig.legend(handles=handles, loc="lower left", bbox_to_anchor=LEGEND_AT, fontsize=fs * 0.8, ncol=2,
                   frameon=False, handletextpad=0.4, borderaxespad=0.3, labelspacing=0.35, columnspacing=0.9)
        # what changes from frame to frame, in drawing order (the rest is a fixed background when the
        # views are fixed: see :meth:`freeze`)
        self._animated = [self.body, self.tethers, self.heading, self.heading_tip, self.centre, self.att, self.mov,
                          self.cmd, self.labels, self.scalebar, self.scaletext, self.trail, self.trail_now,
                          self.info]
        self._background = None

    # -- view ----------------------------------------------------------------------------------------
    def _window(self, thetas) -> tuple[float, float]:
        """Half-width and half-height (data units) of a view, centred on the centre, that holds the
        outline at every heading in ``thetas``."""
        th = np.atleast_1d(np.asarray(thetas, dtype=np.float64))
        th = np.unique(np.round(th, 6))
        if th.size > MAX_VIEW_HEADINGS:  # headings more finely spaced than needed: sample them
            th = np.linspace(th.min(), th.max(), MAX_VIEW_HEADINGS)
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        ox, oy = self.outline0[:, 0][None, :], self.outline0[:, 1][None, :]
        hx = float(np.abs(c * ox - s * oy).max())
        hy = float(np.abs(s * ox + c * oy).max())
        hx, hy = hx * VIEW_MARGIN + 1e-9, hy * VIEW_MARGIN + 1e-9
        return hx, hy

    def _fit_aspect(self, hx, hy):
        pos = self.ax.get_position()
        ratio = (pos.width * self.size[0]) / (pos.height * self.size[1])
        if hx / hy < ratio:
            hx = hy * ratio
        else:
            hy = hx / ratio
        return hx, hy

    # -- drawing -------------------------------------------------------------------------------------
    def draw(self, state, *, trail=None, step=None, distance=None, leg=None, origin=None) -> None:
        """Update every artist for ``state``.

        Args:
            state: one state vector.
            trail: (K, 2) centre positions ``(x - x0, y - y0)`` up to and including this state.
            step: step counter to show.
            distance: ``x - x0`` to show.
            leg: the 1-based commanded leg of the step that led here (0/None: none) to ring, or the
                legs of a joint command (a sequence; every one is ringed).
            origin: the start centre ``(x0, y0)`` (default: the layout's centroid, the initial centre).
        """
        n = self.n
        s = state
        cx, cy, theta = float(s[layout.CX]), float(s[layout.CY]), float(s[layout.THETA])
        bx, by, px, py, mode = (layout.block(s, which, n) for which in
                                (layout.BASE_X, layout.BASE_Y, layout.TIP_X, layout.TIP_Y, layout.MODE))
        moving = mode != 0.0
        attached = ~moving

        # view follows the cell and holds the drawn tethers
        if self._fixed_window is not None:
            hx, hy = self._fixed_window
        else:
            hx, hy = self._window([theta])
            tips = tether_tips(s, n, self.magnify)
            if len(tips):
                hx = max(hx, float(np.abs(tips[:, 0]).max()) * VIEW_MARGIN)
                hy = max(hy, float(np.abs(tips[:, 1]).max()) * VIEW_MARGIN)
        hx, hy = self._fit_aspect(hx, hy)
        self.ax.set_xlim(cx - hx, cx + hx)
        self.ax.set_ylim(cy - hy, cy + hy)
        bar = nice_number(0.5 * hx)
        frac = bar / (2 * hx)
        self.scalebar.set_data([SCALE_BAR_X, SCALE_BAR_X + frac], [SCALE_BAR_Y, SCALE_BAR_Y])
        self.scaletext.set_text(f"{bar:g} {UNIT}")

        rot = rotation(theta)
        self.body.set_xy(self.outline0 @ rot.T + (cx, cy))
        marks = np.array([[0.0, y] for y in self.centre_marks0]) @ rot.T + (cx, cy)
        self.centre.set_data(marks[:, 0], marks[:, 1])
        # the heading arrow: fixed in the overview's corner, turned with the cell (equal scale)
        pos = self.ax.get_position()
        aspect = (pos.width * self.size[0]) / (pos.height * self.size[1])
        ex = COMPASS_AT[0] + COMPASS_LENGTH * math.cos(theta)
        ey = COMPASS_AT[1] + COMPASS_LENGTH * math.sin(theta) * aspect
        self.heading.set_data([COMPASS_AT[0], ex], [COMPASS_AT[1], ey])
        self.heading_tip.set_data([ex], [ey])

        self.att.set_data(bx[attached], by[attached])
        self.mov.set_data(bx[moving], by[moving])
        self.tethers.set_segments(tether_segments(bx, by, px, py, attached, self.magnify))
        ringed = step_legs(leg)
        idx = [k - 1 for k in ringed]
        self.cmd.set_data(bx[idx], by[idx])
        self.labels.set_offsets(np.column_stack([bx, by]))

        # trail panel
        x0, y0 = self.geometry.centroid if origin is None else origin
        now = np.array([[cx - x0, cy - y0]])
        pts = now if trail is None or len(trail) == 0 else np.asarray(trail, dtype=np.float64)
        self.trail.set_data(pts[:, 0], pts[:, 1])
        self.trail_now.set_data(now[:, 0], now[:, 1])
        if self.trail_box is None:
            box = trail_box(*trail_corners(np.vstack([pts, now])), self.tr, self.size)
            self.tr.set_xlim(box[0], box[1])
            self.tr.set_ylim(box[2], box[3])

        # read-outs
        lines = []
        if step is not None:
            lines.append(f"step {int(step)}" + (f" / {self.total_steps}" if self.total_steps is not None else ""))
        dist = (cx - x0) if distance is None else float(distance)
        lines.append(f"x − x0 = {dist:+.6f} {UNIT}")
        lines.append(f"heading θ = {theta:+.2e} rad")
        names = self.geometry.names
        lines.append(f"moving {int(moving.sum())} of {n} cirri" +
                     (f"; commanded {names[ringed[0] - 1]} (leg {ringed[0]})" if len(ringed) == 1 else
                      f"; commanded {len(ringed)}: {'+'.join(names[k - 1] for k in ringed)}" if ringed else ""))
        self.info.set_text("\n".join(lines))

    def ring_radius_points(self) -> float:
        """The outer radius of the commanded ring, in points (half its size and half its edge)."""
        return 0.5 * (self.cmd.get_markersize() + self.cmd.get_markeredgewidth())

    def freeze(self) -> None:
        """Render everything that does not change once, and from now on only redraw the animated
        artists over it (blitting). Only valid while both views stay fixed (an animation: fixed
        cell window and trail box)."""
        if self._fixed_window is None or self.trail_box is None:
            raise ValueError("freeze() needs a fixed cell window and trail box")
        # the scale bar depends on the window only, which is fixed now
        self._animated = [a for a in self._animated if a not in (self.scalebar, self.scaletext)]
        for a in self._animated:
            a.set_animated(True)
        self.fig.canvas.draw()
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def rgb(self) -> np.ndarray:
        """The current frame as an (H, W, 3) uint8 array."""
        if self._background is None:
            return canvas_rgb(self.fig, self.size)
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        for a in self._animated:
            self.fig.draw_artist(a)
        return buffer_rgb(canvas, self.size)

    def close(self) -> None:
        self.fig.clear()


def step_legs(command) -> list[int]:
    """A step's commanded cirri as 1-based legs: from one leg (0/None = none) or a sequence of legs."""
    if command is None:
        return []
    if np.ndim(command) == 0:
        return [int(command)] if int(command) else []
    return [int(v) for v in command]


def draw_frame(renderer: FrameRenderer, states: np.ndarray, t: int, legs=None, x0y0=None) -> None:
    """Draw frame ``t`` of a trajectory of states (the state after step ``t``) on ``renderer``;
    ``legs[t - 1]`` is step t's leg (0 = none) or its list of legs (a joint command)."""
    if x0y0 is None:
        x0y0 = states[0, CENTRE]
    trail = states[:t + 1, CENTRE] - x0y0
    leg = legs[t - 1] if legs is not None and t > 0 else None
    renderer.draw(states[t], trail=trail, step=t, distance=float(states[t, layout.CX] - x0y0[0]), leg=leg,
                  origin=x0y0)


# -- single frames -----------------------------------------------------------------------------------

_CACHE: "OrderedDict[tuple, FrameRenderer]" = OrderedDict()
_CACHE_LOCK = threading.Lock()


def _cached_renderer(geometry, size) -> FrameRenderer:
    key = (geometry.digest, geometry.names, int(size[0]), int(size[1]))
    with _CACHE_LOCK:
        r = _CACHE.get(key)
        if r is None:
            r = FrameRenderer(geometry, size)
            _CACHE[key] = r
            while len(_CACHE) > RENDERER_CACHE_SIZE:
                _CACHE.popitem(last=False)[1].close()
        else:
            _CACHE.move_to_end(key)
        return r


def render_rgb(state, geometry, *, trail=None, step=None, distance=None, size=RGB_FRAME_SIZE,
               leg=None) -> np.ndarray:
    """One frame as an (H, W, 3) uint8 array (for ``render_mode="rgb_array"``).

    Args:
        state: one state vector (layout in :mod:`walker.layout`).
        geometry: its layout.
        trail: (K, 2) absolute centre positions so far, the start first (e.g. ``states[:t + 1, :2]``);
            the trail panel shows them relative to ``trail[0]``.
        step: step counter to show.
        distance: ``x - x0`` to show (default: the centre's x minus ``trail[0]``'s, or minus the
            layout's centroid, the initial centre, without a trail).
        size: (W, H) pixels.
        leg: the 1-based leg commanded in the step that led here, ringed (optional), or a sequence
            of legs (a joint command).

    The figure for a (geometry, size) is created once and reused (a small cache), so repeated calls
    cost only the redraw.
    """
    s = check_states(state, geometry)[-1]
    bad = [k for k in step_legs(leg) if not 1 <= k <= geometry.n_cirri]
    if bad:
        raise WalkerInputError(f"leg {bad[0]} does not exist (legs are 1..{geometry.n_cirri})")
    origin = geometry.centroid
    tr = None
    if trail is not None:
        tr = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
        if len(tr):
            origin = tr[0].copy()
        tr = tr - origin
    r = _cached_renderer(geometry, size)
    with r.lock:
        r.draw(s, trail=tr, step=step, distance=distance, leg=step_legs(leg), origin=origin)
        return r.rgb()
