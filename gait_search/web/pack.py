"""What the browser pages draw, packed compactly: a result's states as a JSON-ready payload.

A run of T steps on N cirri is sent as

* ``x``, ``y``, ``theta``: the centre and heading of the T+1 states, float64 little-endian,
  base64 (exact: the page's ``state()`` gives back the very numbers of ``coordinates.csv``);
* ``modes``: the T+1 mode vectors bit-packed, ``ceil(N / 8)`` bytes a state, leg 1 the most
  significant bit of the first byte (the gait state's convention), base64;
* ``commands``: the T commands packed the same way (row t is step t + 1's command).

Everything else the page draws is derived from these and the layout: a base sits rigidly on the
body (``b_i = c + R(theta) (b0_i - c0)``), an attached cirrus's tip is where its base was when it
last attached, a moving one's tip is its base (:mod:`walker.physics`, steps 2-3 and 5-6). At
100,000 steps of 63 cirri a payload is about 6 MB (:func:`payload_bytes`).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from walker import layout

MAX_LABEL = 200  # characters of a title or a folder name shown on the page


def b64_float64(values) -> str:
    """float64 little-endian bytes of ``values``, base64."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f8").tobytes()).decode("ascii")


def unpack_float64(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<f8")


def pack_bits(rows) -> str:
    """(K, N) 0/1 rows -> base64 of ``ceil(N / 8)`` bytes a row, column 0 the most significant bit."""
    rows = np.asarray(rows, dtype=np.uint8).reshape(len(rows), -1) if len(rows) else np.zeros((0, 1), np.uint8)
    return base64.b64encode(np.packbits(rows != 0, axis=1, bitorder="big").tobytes()).decode("ascii")


def unpack_bits(text: str, n: int) -> np.ndarray:
    """The inverse of :func:`pack_bits`: (K, n) uint8 rows."""
    width = (n + 7) // 8
    raw = np.frombuffer(base64.b64decode(text), dtype=np.uint8).reshape(-1, width)
    return np.unpackbits(raw, axis=1, count=n, bitorder="big")


def command_rows(commands, n: int) -> np.ndarray:
    """Command bitmasks -> (T, n) 0/1 rows (leg 1 first)."""
    c = np.array([int(v) for v in commands], dtype=np.uint64).reshape(-1, 1)
    shifts = np.arange(n - 1, -1, -1, dtype=np.uint64).reshape(1, -1)
    return ((c >> shifts) & np.uint64(1)).astype(np.uint8)


def layout_payload(geometry) -> dict:
    """The layout as the pages draw it: names, body-frame bases and outline (relative to the
    centroid, the initial centre), the tether magnification, the gait diagram's row order and
    the colours of :mod:`walker.render.style` (so a colour exists once)."""
    from walker.render import style
    from walker.render.figures import gait_rows
    from walker.render.outline import body_outline, tether_magnification

    c0 = geometry.centroid
    bases0 = geometry.bases - c0
    outline = body_outline(geometry.bases) - c0
    colours = {name.lower(): getattr(style, name) for name in dir(style) if name.endswith("_COLOR")}
    colours.update(body_face=style.BODY_FACE, body_edge=style.BODY_EDGE)
    return {
        "layout": geometry.name[:MAX_LABEL],
        "n": geometry.n_cirri,
        "names": list(geometry.names),
        "centroid": [float(v) for v in c0],
        "bases0": np.round(bases0, 12).tolist(),
        "outline": np.round(outline, 6).tolist(),
        "radius": float(np.sqrt((outline ** 2).sum(axis=1)).max()),
        "span": float(geometry.span),
        "magnify": float(tether_magnification(geometry)),
        "rows": [int(i) for i in gait_rows(geometry.n_cirri, geometry)],
        "unit": style.UNIT,
        "colours": colours,
    }


def result_payload(path: str | Path, label: str | None = None) -> dict:
    """Load and replay one result (the project's loader, :func:`gait_search.results.replay_result`,
    so a bad file is refused exactly as everywhere else) and pack it for the viewer."""
    from gait_search.results import record_title, replay_result, result_commands, result_path

    path = result_path(path)
    res, geometry, params, states = replay_result(path)
    n = geometry.n_cirri
    commands = result_commands(res, n, str(path))
    return states_payload(states, geometry, commands, label=label or path.parent.name,
                          title=record_title(res, len(commands), float(states[-1, 0] - states[0, 0])),
                          planner=str(res["planner"]), rules=res.get("rules"), params=params.to_dict(),
                          seed=res.get("seed"))


def states_payload(states, geometry, commands, *, label: str, title: str, planner: str, rules=None, params=None,
                   seed=None) -> dict:
    """Pack (T+1, S) ``states`` and the T ``commands`` (bitmasks) of one run."""
    n = geometry.n_cirri
    states = np.asarray(states, dtype=np.float64)
    if not np.isfinite(states).all():
        from walker.errors import WalkerInputError

        raise WalkerInputError(f"{label}: the trajectory is not finite (the cell flew off): nothing to draw")
    modes = layout.block(states, layout.MODE, n) != 0.0
    # the drawn tethers of the whole run, to size the view once (the view never jumps)
    bx, by = layout.block(states, layout.BASE_X, n), layout.block(states, layout.BASE_Y, n)
    px, py = layout.block(states, layout.TIP_X, n), layout.block(states, layout.TIP_Y, n)
    stretch = float(np.sqrt((px - bx) ** 2 + (py - by) ** 2).max()) if len(states) else 0.0
    from walker.render.outline import tether_magnification

    out = layout_payload(geometry)
    out["magnify"] = float(tether_magnification(geometry, stretch if stretch > 0 else None))
    out.update({
        "label": str(label)[:MAX_LABEL],
        "title": str(title)[:MAX_LABEL],
        "planner": str(planner)[:MAX_LABEL],
        "steps": int(states.shape[0] - 1),
        "max_stretch": stretch,
        "x": b64_float64(states[:, layout.CX]),
        "y": b64_float64(states[:, layout.CY]),
        "theta": b64_float64(states[:, layout.THETA]),
        "modes": pack_bits(modes),
        "commands": pack_bits(command_rows(commands, n)),
        "rules": rules,
        "params": params,
        "seed": seed,
    })
    return out


def script_json(obj) -> str:
    """JSON safe inside ``<script type="application/json">``: no ``<``, ``>`` or ``&`` appear
    literally, so no text in the data (a cirrus name, a folder name) can end the script."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026") \
        .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def payload_bytes(payload: dict) -> int:
    return len(script_json(payload).encode("utf-8"))
