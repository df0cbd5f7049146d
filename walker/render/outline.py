"""The drawn shape of the cell: its body outline, where its centre is marked, its tethers (the
factor they are magnified by, their drawn ends) and where a cirrus's name stands beside its base.

Pure numpy (no matplotlib).
"""

from __future__ import annotations

import math

import numpy as np

from walker import layout

BODY_PAD = 0.12  # the outline stands this fraction of the layout's span outside the bases
OUTLINE_SAMPLES = 48  # points on each base's padding disk
TETHER_VIEW = 0.4  # a unit stretch is drawn as about this fraction of the layout's span ...
TETHER_REACH = 0.3  # ... but the longest drawn tether reaches at most this fraction of it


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


def body_outline(bases: np.ndarray, pad: float | None = None, samples: int = OUTLINE_SAMPLES) -> np.ndarray:
    """A smooth cell outline around the bases: their convex hull grown by a disk of radius ``pad``.

    ``pad`` defaults to 12 % of the layout's span. Returns the closed-free (M, 2) polygon, CCW.
    """
    bases = np.asarray(bases, dtype=np.float64)
    if pad is None:
        diff = bases[:, None, :] - bases[None, :, :]
        pad = BODY_PAD * float(np.sqrt((diff**2).sum(-1)).max())
    ang = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    disk = pad * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return _convex_hull((bases[:, None, :] + disk[None, :, :]).reshape(-1, 2))


def nice_number(value: float) -> float:
    """The 1-2-5 number nearest to ``value`` (on a log scale)."""
    if value <= 0:
        return 1.0
    e = math.floor(math.log10(value))
    best = min((m * 10.0**k for k in (e - 1, e, e + 1) for m in (1, 2, 5)),
               key=lambda c: abs(math.log(c / value)))
    return best


def tether_magnification(geometry, max_stretch: float | None = None) -> float:
    """The factor tethers are drawn magnified by: a 1-2-5 number near ``0.4 * span`` (200 for larson14),
    lowered to the 1-2-5 number that keeps the longest stretch ``max_stretch`` (when given) within
    ``0.3 * span`` of its base."""
    magnify = max(1.0, nice_number(TETHER_VIEW * geometry.span))
    if max_stretch is not None and max_stretch * magnify > TETHER_REACH * geometry.span:
        limit = TETHER_REACH * geometry.span / max_stretch
        candidates = [m * 10.0**k for k in range(-6, 7) for m in (1, 2, 5) if m * 10.0**k <= limit]
        magnify = max(candidates) if candidates else limit
    return magnify


def rotation(theta: float) -> np.ndarray:
    """The 2x2 matrix rotating by ``theta``."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def outline_crossings(outline: np.ndarray) -> tuple[float, float]:
    """Where the body-frame outline crosses the line through the centre across the heading
    (``x = 0``): its lowest and highest y (the centre is marked there)."""
    ys = []
    for (x1, y1), (x2, y2) in zip(outline, np.roll(outline, -1, axis=0)):
        if (x1 <= 0.0 <= x2 or x2 <= 0.0 <= x1) and x1 != x2:
            ys.append(y1 + (y2 - y1) * (0.0 - x1) / (x2 - x1))
    if not ys:  # the centre outside its outline cannot happen (convex hull of the bases), but be safe
        ys = [outline[:, 1].min(), outline[:, 1].max()]
    return float(min(ys)), float(max(ys))


def tether_tips(states: np.ndarray, n: int, magnify: float) -> np.ndarray:
    """(K, 2) ends of the drawn (magnified) tethers of the attached cirri in ``states``, relative
    to the centre of their state."""
    states = np.atleast_2d(states)
    bx, by, px, py, mode = (layout.block(states, which, n) for which in
                            (layout.BASE_X, layout.BASE_Y, layout.TIP_X, layout.TIP_Y, layout.MODE))
    att = mode == 0.0
    tx = bx + magnify * (px - bx) - states[:, [layout.CX]]
    ty = by + magnify * (py - by) - states[:, [layout.CY]]
    return np.column_stack([tx[att], ty[att]])


def max_stretch(states: np.ndarray, n: int) -> float:
    """The longest tether ``|p - b|`` of an attached cirrus in ``states``."""
    tips = tether_tips(states, n, 1.0)
    bases = tether_tips(states, n, 0.0)
    return float(np.hypot(*(tips - bases).T).max()) if len(tips) else 0.0


def tether_segments(bx, by, px, py, attached, magnify: float) -> np.ndarray:
    """(K, 2, 2) segments from the base of each attached cirrus along its tether, magnified."""
    ia = np.flatnonzero(attached)
    segs = np.empty((ia.size, 2, 2))
    segs[:, 0, 0] = bx[ia]
    segs[:, 0, 1] = by[ia]
    segs[:, 1, 0] = bx[ia] + magnify * (px[ia] - bx[ia])
    segs[:, 1, 1] = by[ia] + magnify * (py[ia] - by[ia])
    return segs


def label_shift(half_size, clearance: float) -> np.ndarray:
    """Where the centre of a name of ``half_size`` (half width, half height) stands from its base:
    above and to the right, with the box's nearest corner ``clearance / sqrt 2`` from the base on
    both axes, so no part of the name lies within ``clearance`` of the base (any length unit).

    The commanded ring around a base has a radius below ``clearance``, so it never covers the name;
    diagonal, because cirri of a layout often stand in rows and columns (larson14's d above g).
    """
    return np.asarray(half_size, dtype=np.float64) + clearance / math.sqrt(2.0)
