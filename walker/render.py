"""Pictures of the cirrus walker: animations (GIF/MP4), single RGB frames, trail and gait diagrams.

Everything draws with matplotlib's Agg canvas on a :class:`matplotlib.figure.Figure` (no pyplot,
no global state, no display needed); matplotlib loads only when a function here is first called.

A *frame* (:func:`render_rgb`, every frame of :func:`save_animation`) shows the real layout in the
cell's current pose, read from the state vector (layout in :mod:`walker.layout`):

* the cell body, a smooth outline around the cirrus bases (their convex hull padded by a disk),
  moved and rotated with the cell, and an arrow along the heading ``theta``;
* every cirrus at its base ``b_i``, coloured by mode (attached / moving), labelled with its name;
* the tether ``b_i -> p_i`` of every attached cirrus, magnified by a stated factor (``tethers x200``
  for Larson's layout: a stretch is at most ~0.5 units against a ~390-unit cell);
* the commanded leg of the step that led to this frame (a ring), when the legs are known;
* a second panel with the centre's trail ``(x - x0, y - y0)`` at its own zoomed scale (the cell
  moves ~0.1 units per step), and the step counter, distance ``x - x0`` and heading.

The view follows the cell (the centre stays in the middle of the cell panel); the motion is read
in the trail panel. Frame ``t`` of an animation is the state after step ``t`` (frame 0 = initial).

>>> from walker.model import simulate_states
>>> from walker.geometry import default_geometry
>>> g = default_geometry()
>>> states = simulate_states([12, 3, 2, 14] * 5, g)
>>> render_rgb(states[-1], g, trail=states[:, :2]).shape
(360, 480, 3)
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from walker import layout
from walker.errors import WalkerInputError

ANIMATION_SIZE = (720, 432)  # pixels (W, H); multiples of 16, as H.264 wants
DPI = 100
ATTACHED_COLOR = "#1f5fa8"
MOVING_COLOR = "#e8731a"
TETHER_COLOR = "#0b2e59"
COMMAND_COLOR = "#c0142b"
BODY_FACE = "#f4ead2"
BODY_EDGE = "#9a8a66"
TRAIL_COLOR = "#2a7a3a"
VIDEO_SUFFIXES = (".gif", ".mp4")


# -- geometry helpers (pure numpy) ----------------------------------------------------------------

def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (K, 2) points."""
    pts = np.unique(np.round(np.asarray(points, dtype=np.float64), 12), axis=0)
    if len(pts) < 3:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def body_outline(bases: np.ndarray, pad: float | None = None, samples: int = 48) -> np.ndarray:
    """A smooth cell outline around the bases: their convex hull grown by a disk of radius ``pad``.

    ``pad`` defaults to 12 % of the layout's span. Returns the closed-free (M, 2) polygon, CCW.
    """
    bases = np.asarray(bases, dtype=np.float64)
    if pad is None:
        diff = bases[:, None, :] - bases[None, :, :]
        pad = 0.12 * float(np.sqrt((diff**2).sum(-1)).max())
    ang = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    disk = pad * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return _convex_hull((bases[:, None, :] + disk[None, :, :]).reshape(-1, 2))


def _nice(value: float) -> float:
    """The 1-2-5 number nearest to ``value`` (on a log scale)."""
    if value <= 0:
        return 1.0
    e = math.floor(math.log10(value))
    best = min((m * 10.0**k for k in (e - 1, e, e + 1) for m in (1, 2, 5)),
               key=lambda c: abs(math.log(c / value)))
    return best


def tether_magnification(geometry) -> float:
    """The factor tethers are drawn magnified by: a 1-2-5 number near ``0.4 * span`` (200 for larson14)."""
    return max(1.0, _nice(0.4 * geometry.span))


def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


# -- input checks ------------------------------------------------------------------------------------

def _check_states(states, geometry) -> np.ndarray:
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


def _check_legs(legs, steps: int, n: int) -> np.ndarray | None:
    if legs is None:
        return None
    arr = np.asarray(list(legs), dtype=np.int64) if not isinstance(legs, np.ndarray) else legs.astype(np.int64)
    if arr.ndim != 1 or arr.shape[0] != steps:
        raise WalkerInputError(f"legs must hold one commanded leg per step ({steps}), not {arr.shape[0]}")
    if arr.size and (arr.min() < 0 or arr.max() > n):
        raise WalkerInputError(f"legs must lie in 0..{n} (0 = no command)")
    return arr


def _new_figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = int(size[0]), int(size[1])
    if w < 64 or h < 48:
        raise WalkerInputError(f"frame size must be at least 64x48 pixels, not {w}x{h}")
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _canvas_rgb(fig, size) -> np.ndarray:
    fig.canvas.draw()
    return _buffer_rgb(fig.canvas, size)


def _buffer_rgb(canvas, size) -> np.ndarray:
    buf = np.asarray(canvas.buffer_rgba())
    w, h = int(size[0]), int(size[1])
    rgb = buf[:h, :w, :3]
    if rgb.shape[:2] != (h, w):  # float rounding of the figure size; pad with white
        out = np.full((h, w, 3), 255, np.uint8)
        out[:rgb.shape[0], :rgb.shape[1]] = rgb
        return out
    return np.ascontiguousarray(rgb)


# -- the frame ---------------------------------------------------------------------------------------

class FrameRenderer:
    """One figure with all the artists of a frame, created once; :meth:`draw` updates their data.

    Args:
        geometry: the layout (names, initial bases: the body outline is built from them).
        size: (W, H) pixels.
        title: text at the top of the frame.
        total_steps: shown as ``step t / total`` when given.
        thetas: headings the view must fit (the cell panel's window is sized to hold the outline
            at all of them); default: only the heading of each drawn state.
        trail_extent: ``((xmin, ymin), (xmax, ymax))`` of ``(x - x0, y - y0)`` the trail panel must
            hold, fixing its view (an animation knows its whole trail); default: fitted to each frame.
        full_trail: (K, 2) whole trail (``x - x0, y - y0``) drawn faint behind the trail so far.
    """

    def __init__(self, geometry, size=ANIMATION_SIZE, *, title=None, total_steps=None, thetas=None,
                 trail_extent=None, full_trail=None):
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Polygon

        self.geometry = geometry
        self.n = n = geometry.n_cirri
        self.size = (int(size[0]), int(size[1]))
        self.total_steps = total_steps
        self.magnify = tether_magnification(geometry)
        self.lock = threading.Lock()
        c0 = geometry.centroid
        self.outline0 = body_outline(geometry.bases) - c0  # body frame, relative to the centre
        self.trail_box = None
        self._fixed_window = self._window(thetas) if thetas is not None else None

        W, H = self.size
        scale = max(0.55, min(W / 720.0, H / 432.0))
        fs = 8.5 * scale
        self.fig = fig = _new_figure(self.size)
        fig.patch.set_facecolor("white")

        # cell panel (left) and trail panel (right)
        top = 0.90 if title else 0.97
        self.ax = ax = fig.add_axes((0.01, 0.02, 0.63, top - 0.02))
        ax.set_axis_off()
        ax.set_aspect("auto")
        self.tr = tr = fig.add_axes((0.72, 0.50, 0.26, top - 0.57))
        tr.tick_params(labelsize=fs * 0.75, length=2, pad=1)
        tr.set_title("centre trail (x−x0, y−y0)", fontsize=fs * 0.85, pad=9 * scale)
        tr.ticklabel_format(style="sci", scilimits=(-2, 3), useMathText=True)
        tr.xaxis.get_offset_text().set_fontsize(fs * 0.7)
        tr.yaxis.get_offset_text().set_fontsize(fs * 0.7)
        tr.set_aspect("auto")
        tr.grid(True, lw=0.4, color="#dddddd")
        if title:
            fig.text(0.5, 0.985, title, ha="center", va="top", fontsize=fs * 1.1)

        # cell artists
        self.body = Polygon(self.outline0, closed=True, fc=BODY_FACE, ec=BODY_EDGE, lw=1.2 * scale, zorder=1)
        ax.add_patch(self.body)
        self.tethers = LineCollection([], colors=TETHER_COLOR, linewidths=1.8 * scale, zorder=3,
                                      capstyle="round")
        ax.add_collection(self.tethers)
        (self.heading,) = ax.plot([], [], color=BODY_EDGE, lw=1.4 * scale, zorder=2)
        (self.heading_tip,) = ax.plot([], [], ls="", marker=">", ms=6 * scale, color=BODY_EDGE, zorder=2)
        (self.centre,) = ax.plot([], [], ls="", marker="+", ms=7 * scale, mew=1.2 * scale, color=BODY_EDGE,
                                 zorder=2)
        ms = 7.5 * scale
        (self.att,) = ax.plot([], [], ls="", marker="o", ms=ms, mfc=ATTACHED_COLOR, mec="white", mew=0.6,
                              zorder=4)
        (self.mov,) = ax.plot([], [], ls="", marker="D", ms=ms * 0.9, mfc=MOVING_COLOR, mec="white", mew=0.6,
                              zorder=4)
        (self.cmd,) = ax.plot([], [], ls="", marker="o", ms=ms * 2.0, mfc="none", mec=COMMAND_COLOR,
                              mew=1.6 * scale, zorder=5)
        # cirrus names: one collection of glyph outlines (pixel units) placed at the bases; much
        # cheaper to redraw than N text artists
        self.labels = _label_collection(geometry.names, fs * 0.8, DPI)
        self.labels.set_offset_transform(ax.transData)
        ax.add_collection(self.labels, autolim=False)
        (self.scalebar,) = ax.plot([], [], color="#555555", lw=2 * scale, transform=ax.transAxes, zorder=6,
                                   solid_capstyle="butt")
        self.scaletext = ax.text(0.04, 0.045, "", transform=ax.transAxes, fontsize=fs * 0.75, color="#555555",
                                 va="bottom", ha="left")

        # trail artists
        (self.full_trail,) = tr.plot([], [], color="#bbbbbb", lw=0.8, zorder=1)
        if full_trail is not None:
            self.full_trail.set_data(full_trail[:, 0], full_trail[:, 1])
        (self.trail,) = tr.plot([], [], color=TRAIL_COLOR, lw=1.3 * scale, zorder=2)
        (self.trail_start,) = tr.plot([0.0], [0.0], ls="", marker="o", ms=4 * scale, color="#333333", zorder=3)
        (self.trail_now,) = tr.plot([], [], ls="", marker="o", ms=5 * scale, color=MOVING_COLOR, zorder=4)
        if trail_extent is not None:
            self.trail_box = box = _trail_box(trail_extent[0], trail_extent[1], tr, self.size)
            tr.set_xlim(box[0], box[1])
            tr.set_ylim(box[2], box[3])

        # read-outs and legend (right column, below the trail)
        self.info = fig.text(0.70, 0.385, "", fontsize=fs, va="top", ha="left", family="monospace",
                             linespacing=1.35)
        handles = [
            Line2D([], [], ls="", marker="o", ms=ms * 0.8, mfc=ATTACHED_COLOR, mec="white", label="attached (0)"),
            Line2D([], [], ls="", marker="D", ms=ms * 0.75, mfc=MOVING_COLOR, mec="white", label="moving (1)"),
            Line2D([], [], color=TETHER_COLOR, lw=1.8 * scale, label=f"tether p−b ×{self.magnify:g}"),
            Line2D([], [], ls="", marker="o", ms=ms * 1.2, mfc="none", mec=COMMAND_COLOR, mew=1.4 * scale,
                   label="commanded leg"),
        ]
        fig.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.69, 0.0), fontsize=fs * 0.85,
                   frameon=False, handletextpad=0.4, borderaxespad=0.3, labelspacing=0.35)
        # what changes from frame to frame, in drawing order (the rest is a fixed background when the
        # views are fixed: see :meth:`freeze`)
        self._animated = [self.body, self.tethers, self.heading, self.heading_tip, self.centre, self.att, self.mov,
                          self.cmd, self.labels, self.scalebar, self.scaletext, self.trail, self.trail_now,
                          self.info]
        self._background = None

    # -- view ----------------------------------------------------------------------------------------
    def _window(self, thetas) -> tuple[float, float]:
        """Half-width and half-height (data units) of a view, centred on the centre, that holds the
        outline at every heading in ``thetas`` and matches the cell panel's pixel aspect."""
        th = np.atleast_1d(np.asarray(thetas, dtype=np.float64))
        th = np.unique(np.round(th, 6))
        if th.size > 720:  # headings more finely spaced than needed: sample them
            th = np.linspace(th.min(), th.max(), 720)
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        ox, oy = self.outline0[:, 0][None, :], self.outline0[:, 1][None, :]
        hx = float(np.abs(c * ox - s * oy).max())
        hy = float(np.abs(s * ox + c * oy).max())
        hx, hy = hx * 1.06 + 1e-9, hy * 1.06 + 1e-9
        return hx, hy

    def _fit_aspect(self, hx, hy):
        pos = self.ax.get_position()
        ratio = (pos.width * self.size[0]) / (pos.height * self.size[1])
        if hx / hy < ratio:
            hx = hy * ratio
        else:
            hy = hx / ratio
        return hx, hy

    def _trail_limits(self, pts: np.ndarray):
        lo = np.minimum(pts.min(axis=0), 0.0)
        hi = np.maximum(pts.max(axis=0), 0.0)
        return _trail_box(lo, hi, self.tr, self.size)

    # -- drawing -------------------------------------------------------------------------------------
    def draw(self, state, *, trail=None, step=None, distance=None, leg=None, origin=None) -> None:
        """Update every artist for ``state``.

        Args:
            state: one state vector.
            trail: (K, 2) centre positions ``(x - x0, y - y0)`` up to and including this state.
            step: step counter to show.
            distance: ``x - x0`` to show.
            leg: the 1-based commanded leg of the step that led here (0/None: none) to ring.
            origin: the start centre ``(x0, y0)`` (default: the layout's centroid, the initial centre).
        """
        n = self.n
        s = state
        cx, cy, theta = float(s[layout.CX]), float(s[layout.CY]), float(s[layout.THETA])
        bx, by, px, py, mode = (layout.block(s, which, n) for which in
                                  (layout.BASE_X, layout.BASE_Y, layout.TIP_X, layout.TIP_Y, layout.MODE))
        moving = mode != 0.0
        attached = ~moving

        # view follows the cell
        hx, hy = self._fixed_window if self._fixed_window is not None else self._window([theta])
        hx, hy = self._fit_aspect(hx, hy)
        self.ax.set_xlim(cx - hx, cx + hx)
        self.ax.set_ylim(cy - hy, cy + hy)
        bar = _nice(0.5 * hx)
        frac = bar / (2 * hx)
        self.scalebar.set_data([0.04, 0.04 + frac], [0.035, 0.035])
        self.scaletext.set_text(f"{bar:g} units")

        outline = self.outline0 @ _rot(theta).T + (cx, cy)
        self.body.set_xy(outline)
        L = 0.18 * 2 * hx
        hxv, hyv = math.cos(theta), math.sin(theta)
        self.heading.set_data([cx, cx + L * hxv], [cy, cy + L * hyv])
        self.heading_tip.set_data([cx + L * hxv], [cy + L * hyv])
        self.centre.set_data([cx], [cy])

        self.att.set_data(bx[attached], by[attached])
        self.mov.set_data(bx[moving], by[moving])
        m = self.magnify
        ia = np.flatnonzero(attached)
        segs = np.empty((ia.size, 2, 2))
        segs[:, 0, 0] = bx[ia]
        segs[:, 0, 1] = by[ia]
        segs[:, 1, 0] = bx[ia] + m * (px[ia] - bx[ia])
        segs[:, 1, 1] = by[ia] + m * (py[ia] - by[ia])
        self.tethers.set_segments(segs)
        if leg:
            self.cmd.set_data([bx[leg - 1]], [by[leg - 1]])
        else:
            self.cmd.set_data([], [])
        self.labels.set_offsets(np.column_stack([bx, by + 0.045 * 2 * hy]))

        # trail panel
        x0, y0 = self.geometry.centroid if origin is None else origin
        now = np.array([[cx - x0, cy - y0]])
        pts = now if trail is None or len(trail) == 0 else np.asarray(trail, dtype=np.float64)
        self.trail.set_data(pts[:, 0], pts[:, 1])
        self.trail_now.set_data(now[:, 0], now[:, 1])
        if self.trail_box is None:
            box = self._trail_limits(np.vstack([pts, now]))
            self.tr.set_xlim(box[0], box[1])
            self.tr.set_ylim(box[2], box[3])

        # read-outs
        lines = []
        if step is not None:
            lines.append(f"step {int(step)}" + (f" / {self.total_steps}" if self.total_steps is not None else ""))
        dist = (cx - x0) if distance is None else float(distance)
        lines.append(f"x−x0 = {dist:+.6f}")
        lines.append(f"θ    = {theta:+.2e} rad")
        lines.append(f"moving {int(moving.sum())}/{n}" + (f", leg {int(leg)}" if leg else ""))
        self.info.set_text("\n".join(lines))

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
            return _canvas_rgb(self.fig, self.size)
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        for a in self._animated:
            self.fig.draw_artist(a)
        return _buffer_rgb(canvas, self.size)

    def close(self) -> None:
        self.fig.clear()


def _label_collection(names, fontsize: float, dpi: float):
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
            v = (v - 0.5 * (lo + hi)) * (dpi / 72.0)
        paths.append(MPath(v, tp.codes))
    coll = PathCollection(paths, offsets=np.zeros((len(paths), 2)), transform=IdentityTransform(),
                          facecolors="#444444", edgecolors="none", zorder=6)
    return coll


def _trail_box(lo, hi, ax, size):
    """Limits ``(xmin, xmax, ymin, ymax)`` holding ``[lo, hi]`` at equal scale in axes ``ax``."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo) * 1.12
    floor = max(float(half.max()) * 0.02, 1e-3)  # a still centre still gets a readable box
    half = np.maximum(half, floor)
    pos = ax.get_position()
    fig_w, fig_h = size
    ratio = (pos.width * fig_w) / (pos.height * fig_h)
    if half[0] / half[1] < ratio:
        half[0] = half[1] * ratio
    else:
        half[1] = half[0] / ratio
    return (mid[0] - half[0], mid[0] + half[0], mid[1] - half[1], mid[1] + half[1])


def draw_frame(renderer: FrameRenderer, states: np.ndarray, t: int, legs=None, x0y0=None) -> None:
    """Draw frame ``t`` of a trajectory of states (the state after step ``t``) on ``renderer``."""
    if x0y0 is None:
        x0y0 = states[0, :2]
    trail = states[:t + 1, :2] - x0y0
    leg = int(legs[t - 1]) if legs is not None and t > 0 else None
    renderer.draw(states[t], trail=trail, step=t, distance=float(states[t, 0] - x0y0[0]), leg=leg, origin=x0y0)


# -- single frames -----------------------------------------------------------------------------------

_CACHE: "OrderedDict[tuple, FrameRenderer]" = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 4


def _cached_renderer(geometry, size) -> FrameRenderer:
    key = (geometry.digest, geometry.names, int(size[0]), int(size[1]))
    with _CACHE_LOCK:
        r = _CACHE.get(key)
        if r is None:
            r = FrameRenderer(geometry, size)
            _CACHE[key] = r
            while len(_CACHE) > _CACHE_SIZE:
                _CACHE.popitem(last=False)[1].close()
        else:
            _CACHE.move_to_end(key)
        return r


def render_rgb(state, geometry, *, trail=None, step=None, distance=None, size=(480, 360), leg=None) -> np.ndarray:
    """One frame as an (H, W, 3) uint8 array (for ``render_mode="rgb_array"``).

    Args:
        state: one state vector (layout in :mod:`walker.physics`).
        geometry: its layout.
        trail: (K, 2) absolute centre positions so far, the start first (e.g. ``states[:t + 1, :2]``);
            the trail panel shows them relative to ``trail[0]``.
        step: step counter to show.
        distance: ``x - x0`` to show (default: the centre's x minus ``trail[0]``'s, or minus the
            layout's centroid, the initial centre, without a trail).
        size: (W, H) pixels.
        leg: the 1-based leg commanded in the step that led here, ringed (optional).

    The figure for a (geometry, size) is created once and reused (a small cache), so repeated calls
    cost only the redraw.
    """
    s = _check_states(state, geometry)[-1]
    if leg is not None and not 0 <= int(leg) <= geometry.n_cirri:
        raise WalkerInputError(f"leg {leg} does not exist (legs are 1..{geometry.n_cirri})")
    origin = geometry.centroid
    tr = None
    if trail is not None:
        tr = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
        if len(tr):
            origin = tr[0].copy()
        tr = tr - origin
    r = _cached_renderer(geometry, size)
    with r.lock:
        r.draw(s, trail=tr, step=step, distance=distance, leg=int(leg) if leg else None, origin=origin)
        return r.rgb()


# -- animations --------------------------------------------------------------------------------------

def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise WalkerInputError("MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use a .gif") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def _animation_renderer(states, geometry, legs, title) -> FrameRenderer:
    x0y0 = states[0, :2]
    rel = states[:, :2] - x0y0
    lo = np.minimum(rel.min(axis=0), 0.0)
    hi = np.maximum(rel.max(axis=0), 0.0)
    r = FrameRenderer(geometry, ANIMATION_SIZE, title=title, total_steps=states.shape[0] - 1,
                      thetas=states[:, 2], full_trail=rel, trail_extent=(lo, hi))
    draw_frame(r, states, 0, legs, x0y0)  # sets the (fixed) view before the background is rendered
    r.freeze()
    return r


def iter_frames(states, geometry, *, legs=None, title=None, progress=None):
    """Yield the T+1 animation frames of ``states`` as (H, W, 3) uint8 arrays."""
    states = _check_states(states, geometry)
    legs = _check_legs(legs, states.shape[0] - 1, geometry.n_cirri)
    r = _animation_renderer(states, geometry, legs, title)
    total = states.shape[0]
    x0y0 = states[0, :2]
    try:
        for t in range(total):
            draw_frame(r, states, t, legs, x0y0)
            yield r.rgb()
            if progress is not None:
                progress(t + 1, total)
    finally:
        r.close()


def save_animation(states, geometry, path, *, legs=None, fps=10, title=None,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the animation of a trajectory: exactly T+1 frames, frame t = the state after step t.

    Args:
        states: (T+1, S) state vectors from :func:`walker.model.simulate_states`.
        geometry: their layout.
        path: ``*.gif`` (Pillow; byte-identical for the same input) or ``*.mp4`` (H.264 through the
            ffmpeg binary of imageio-ffmpeg).
        legs: (T,) 1-based commanded legs (0 = none): the commanded cirrus of each step is ringed.
        fps: frames per second (> 0).
        title: text at the top of every frame.
        progress: called as ``progress(done, total)`` after each frame.

    The file is written atomically (a temporary file beside it, renamed on success). A GIF keeps
    every frame in memory as 8-bit palette images (~0.3 MB each); prefer MP4 for thousands of steps.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise WalkerInputError(f"{path}: an animation is a .gif or .mp4 file, not {path.suffix or 'no suffix'!r}")
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise WalkerInputError(f"fps must be a number, not {fps!r}") from None
    if not (math.isfinite(fps) and fps > 0):
        raise WalkerInputError(f"fps must be > 0, not {fps}")
    states = _check_states(states, geometry)
    _check_legs(legs, states.shape[0] - 1, geometry.n_cirri)
    if suffix == ".mp4":
        _ffmpeg_exe()  # fail before rendering anything
    from walker.io import atomic_path

    frames = iter_frames(states, geometry, legs=legs, title=title, progress=progress)
    with atomic_path(path) as tmp:
        if suffix == ".gif":
            _write_gif(frames, tmp, fps)
        else:
            _write_mp4(frames, tmp, fps)
    return path


def _write_gif(frames, tmp: Path, fps: float) -> None:
    from PIL import Image

    first_rgb = next(frames)
    first = Image.fromarray(first_rgb)
    # One palette for all frames: from frame 0 and a swatch of every colour a frame may use (frame 0
    # has no trail and no moving cirrus in the cell), pure and blended into the backgrounds.
    palette = Image.fromarray(np.vstack([first_rgb, _swatch(first_rgb.shape[1])])).quantize(
        colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)

    def to_p(img):
        return img.quantize(palette=palette, dither=Image.Dither.NONE)

    rest = (to_p(Image.fromarray(f)) for f in frames)
    duration = max(20, int(round(1000.0 / fps / 10.0)) * 10)  # GIF delays are in 1/100 s
    to_p(first).save(tmp, format="GIF", save_all=True, append_images=rest, duration=duration, loop=0,
                     optimize=False, disposal=1)


def _swatch(width: int) -> np.ndarray:
    """Blocks of the frame colours, pure and blended with white and the body colour (for the palette)."""
    def rgb(h):
        return np.array([int(h[i:i + 2], 16) for i in (1, 3, 5)], dtype=np.float64)

    inks = [ATTACHED_COLOR, MOVING_COLOR, TETHER_COLOR, COMMAND_COLOR, BODY_EDGE, TRAIL_COLOR, "#bbbbbb",
            "#444444", "#333333", "#555555", "#000000"]
    grounds = ["#ffffff", BODY_FACE]
    colours = [rgb(BODY_FACE)]
    for ink in inks:
        for ground in grounds:
            for w in (1.0, 0.75, 0.5, 0.25):
                colours.append(w * rgb(ink) + (1 - w) * rgb(ground))
    block = 12
    per_row = max(1, width // block)
    rows = -(-len(colours) // per_row)
    out = np.full((rows * block, width, 3), 255, np.uint8)
    for k, c in enumerate(colours):
        r, q = divmod(k, per_row)
        out[r * block:(r + 1) * block, q * block:(q + 1) * block] = np.round(c).astype(np.uint8)
    return out


def _write_mp4(frames, tmp: Path, fps: float) -> None:
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(str(tmp), ANIMATION_SIZE, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                         macro_block_size=16, ffmpeg_log_level="error", quality=7,
                                         output_params=["-f", "mp4"])
    writer.send(None)  # start ffmpeg (imageio-ffmpeg's own binary, see ``get_ffmpeg_exe``)
    try:
        for f in frames:
            writer.send(f)
    finally:
        writer.close()


# -- static figures ----------------------------------------------------------------------------------

def _save_figure(fig, path: Path) -> Path:
    from walker.io import save_figure

    save_figure(fig, path, dpi=DPI)
    fig.clear()
    return Path(path)


def save_trajectory_png(states, geometry, path, *, legs=None, title=None) -> Path:
    """The centre's trail over the gait, at its own zoomed scale, with distance, x and heading vs step.

    Top: ``(x - x0, y - y0)`` at equal scale, start and end marked, ``distance_x`` annotated.
    Bottom: ``x - x0`` and ``theta`` against the step. ``legs`` (T,) is checked and counted only.
    """
    states = _check_states(states, geometry)
    T = states.shape[0] - 1
    legs = _check_legs(legs, T, geometry.n_cirri)
    fig_size = (900, 720)
    fig = _new_figure(fig_size)
    gs = fig.add_gridspec(2, 2, height_ratios=(1.25, 1.0), hspace=0.38, wspace=0.28,
                          left=0.09, right=0.97, top=0.86 if title else 0.89, bottom=0.08)
    ax = fig.add_subplot(gs[0, :])
    rel = states[:, :2] - states[0, :2]
    dist = float(rel[-1, 0])
    ax.plot(rel[:, 0], rel[:, 1], color=TRAIL_COLOR, lw=1.4, label="centre")
    ax.plot([0], [0], ls="", marker="o", ms=8, color="#333333", label="start (step 0)")
    ax.plot([rel[-1, 0]], [rel[-1, 1]], ls="", marker="s", ms=8, color=MOVING_COLOR, label=f"end (step {T})")
    box = _trail_box(np.minimum(rel.min(axis=0), 0.0), np.maximum(rel.max(axis=0), 0.0), ax, fig_size)
    ax.set_xlim(box[0], box[1])  # equal scale in x and y
    ax.set_ylim(box[2], box[3])
    ax.set_xlabel("x − x0")
    ax.set_ylabel("y − y0")
    ax.grid(True, lw=0.4, color="#dddddd")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"centre trail (equal scale; the cell spans {geometry.span:.0f} units)", fontsize=10)
    ax.annotate(f"distance_x = {dist:.6f}\nper step = {dist / max(T, 1):.6f}", xy=(0.02, 0.96),
                xycoords="axes fraction", va="top", fontsize=9,
                bbox=dict(boxstyle="round", fc="white", ec="#cccccc"))
    steps = np.arange(T + 1)
    ax2 = fig.add_subplot(gs[1, 0])
    ax2.plot(steps, rel[:, 0], color=TRAIL_COLOR, lw=1.2)
    ax2.set_xlabel("step")
    ax2.set_ylabel("x − x0")
    ax2.grid(True, lw=0.4, color="#dddddd")
    ax3 = fig.add_subplot(gs[1, 1])
    ax3.plot(steps, states[:, 2], color=ATTACHED_COLOR, lw=1.2)
    ax3.set_xlabel("step")
    ax3.set_ylabel("heading θ (rad)")
    ax3.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useMathText=True)
    ax3.grid(True, lw=0.4, color="#dddddd")
    sub = f"{geometry.name}: {T} steps" + (f", {int(np.count_nonzero(legs))} commands" if legs is not None else "")
    fig.suptitle(f"{title}\n{sub}" if title else sub, fontsize=11)
    return _save_figure(fig, path)


def save_gait_diagram(modes, path, *, legs=None, names: Sequence[str] | None = None, title=None) -> Path:
    """The gait diagram: one row per cirrus (leg 1 at the top), a bar while it is attached (stance).

    Args:
        modes: (T+1, N) 0/1 modes; column t is the state after step t, drawn over [t - 0.5, t + 0.5].
        path: ``*.png`` (or ``.svg``/``.pdf``).
        legs: (T,) 1-based commanded legs (0 = none): step t's command is marked by a red tick on
            the row of that leg at x = t - 0.5, the boundary where the toggle took effect.
        names: cirrus names (``names[i]`` is leg i+1) for the row labels.
    """
    m = np.asarray(modes)
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise WalkerInputError(f"modes must be a (T+1, N) array, not shape {m.shape}")
    if not np.isin(m, (0, 1)).all():
        raise WalkerInputError("modes must be 0 (attached) or 1 (moving)")
    m = m.astype(np.uint8)
    T1, n = m.shape
    legs = _check_legs(legs, T1 - 1, n)
    if names is not None and len(names) != n:
        raise WalkerInputError(f"names must hold {n} cirrus names, not {len(names)}")
    labels = [f"{names[i]} (leg {i + 1})" if names is not None else f"leg {i + 1}" for i in range(n)]
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    # margins in inches, one 0.28-inch row per cirrus
    left, right, bottom, top, row_h = 1.15, 0.25, 0.55, 0.75 if title else 0.5, 0.28
    width = float(np.clip(3.0 + 0.09 * T1, 7.0, 16.0))
    height = bottom + top + row_h * n
    fig = _new_figure((int(round(width * DPI)), int(round(height * DPI))))
    ax = fig.add_axes((left / width, bottom / height, 1 - (left + right) / width, row_h * n / height))
    for i in range(n):
        row = n - 1 - i  # leg 1 on top
        att = m[:, i] == 0
        edges = np.flatnonzero(np.diff(np.concatenate(([0], att.astype(np.int8), [0]))))
        runs = [(s - 0.5, e - s) for s, e in zip(edges[::2], edges[1::2])]  # runs of attached states
        ax.broken_barh([(-0.5, T1)], (row - 0.4, 0.8), facecolors="#f3f3f3", edgecolor="none", zorder=0)
        if runs:
            ax.broken_barh(runs, (row - 0.32, 0.64), facecolors=ATTACHED_COLOR, edgecolor="none", zorder=1)
    if legs is not None:
        t = np.flatnonzero(legs) + 1
        if t.size:
            ax.plot(t - 0.5, n - legs[t - 1], ls="", marker="|", ms=row_h * 72 * 0.8, mew=2.0,
                    color=COMMAND_COLOR, zorder=3)
    ax.set_yticks(range(n))
    ax.set_yticklabels(labels[::-1], fontsize=8)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(-0.5, T1 - 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins="auto"))
    ax.set_xlabel("step (column t = state after step t)", fontsize=9)
    ax.tick_params(axis="x", labelsize=8)
    ax.grid(True, axis="x", lw=0.3, color="#cccccc")
    ax.set_axisbelow(True)
    handles = [Patch(fc=ATTACHED_COLOR, label="attached (stance)"),
               Patch(fc="#f3f3f3", ec="#cccccc", label="moving (swing)")]
    if legs is not None:
        handles.append(Line2D([], [], ls="", marker="|", ms=8, mew=2.0, color=COMMAND_COLOR, label="commanded"))
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8, frameon=False,
              borderaxespad=0.2)
    if title:
        fig.text(0.5, 1 - 0.08 / height, title, ha="center", va="top", fontsize=10)
    return _save_figure(fig, path)
