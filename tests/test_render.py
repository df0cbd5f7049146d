"""Rendering: animations (GIF/MP4), single RGB frames, trail and gait diagrams, ``walker render``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

import walker
from walker.errors import WalkerInputError
from walker.geometry import default_geometry, parse_geometry
from walker.io import write_json
from gait_search.results import geometry_record
from walker.model import simulate, simulate_states
from walker.params import WalkerParams

GAIT = [12, 3, 2, 14]  # a forward gait of larson14 (distance 0.05 after 4 steps)


@pytest.fixture(scope="module")
def geometry():
    return default_geometry()


@pytest.fixture(scope="module")
def states(geometry):
    return simulate_states(GAIT * 3, geometry)  # 12 steps, 13 states


def _one_line_error(rc, out, err) -> str:
    assert rc == 2, (rc, out, err)
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err)
    assert err.startswith("walker: error: ") and "Traceback" not in err
    return err.strip()


def _run(capsys, *argv):
    from gait_search.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _write_result(path, legs, geometry=None, params=None, seed=None, **changes):
    geometry = geometry or default_geometry()
    params = params or WalkerParams()
    tr = simulate(legs, geometry, params, seed=seed)
    record = {"legs": list(legs), "distance_x": tr.distance_x, "x": tr.x.tolist(), "y": tr.y.tolist(),
              "theta": tr.theta.tolist(), "planner": "manual", "settings": {}, "rules": {},
              "params": params.to_dict(), "geometry": geometry_record(geometry), "seed": seed,
              "version": walker.__version__, "search_seconds": 0.0}
    record.update(changes)
    write_json(path, record)
    return path


# -- single frames ------------------------------------------------------------------------------------

def test_render_rgb_shape_and_dtype(states, geometry):
    from walker.render import render_rgb

    img = render_rgb(states[5], geometry, trail=states[:6, :2], step=5)
    assert img.shape == (360, 480, 3) and img.dtype == np.uint8
    small = render_rgb(states[5], geometry, size=(321, 203))
    assert small.shape == (203, 321, 3)
    assert img.std() > 10  # not a blank canvas


def test_render_rgb_shows_the_modes(geometry):
    from walker.render import MOVING_COLOR, render_rgb

    s0 = simulate_states([], geometry)[0]  # all attached
    s2 = simulate_states([12, 3], geometry)[-1]  # legs 12 and 3 moving
    assert s2[3 + 6 * 14 + 11] == 1.0 and s2[3 + 6 * 14 + 2] == 1.0
    a = render_rgb(s0, geometry, step=0)
    b = render_rgb(s2, geometry, step=0, distance=0.0)
    diff = np.any(a != b, axis=-1)
    assert diff.sum() > 100
    # the moving cirri's colour appears only in b's cell overview (right column, top; the legend below
    # it and the trail's current point, left, hold it in both)
    orange = np.array([int(MOVING_COLOR[i:i + 2], 16) for i in (1, 3, 5)])
    def n_orange(img):
        h, w = img.shape[:2]
        overview = img[:int(0.55 * h), int(0.575 * w):]
        return int(np.all(np.abs(overview.astype(int) - orange) < 12, axis=-1).sum())
    assert n_orange(a) == 0 and n_orange(b) > 20


def test_render_rgb_repeatable_and_pose_dependent(states, geometry):
    from walker.render import render_rgb

    a = render_rgb(states[3], geometry, step=3)
    render_rgb(states[9], geometry, step=9)  # the cached figure must not keep anything of this
    assert np.array_equal(a, render_rgb(states[3], geometry, step=3))
    # the stretch of attached cirri shows (magnified tethers): same modes, different frames
    same_modes = [t for t in range(1, len(states)) if np.array_equal(states[t, 3 + 6 * 14:], states[0, 3 + 6 * 14:])]
    assert same_modes
    t = same_modes[0]
    assert np.abs(states[t, 3 + 2 * 14:3 + 3 * 14] - states[t, 3:3 + 14]).max() > 0.01
    assert not np.array_equal(render_rgb(states[0], geometry, step=t), render_rgb(states[t], geometry, step=t))


def test_render_rgb_rejects_a_state_of_another_layout(geometry):
    from walker.render import render_rgb

    with pytest.raises(WalkerInputError, match="state vectors for 14 cirri"):
        render_rgb(np.zeros(3 + 7 * 9), geometry)


# -- animations ---------------------------------------------------------------------------------------

def test_gif_has_one_frame_per_state_and_is_deterministic(states, geometry, tmp_path):
    from walker.render import save_animation

    calls = []
    a = save_animation(states, geometry, tmp_path / "a.gif", legs=GAIT * 3, fps=5, title="t",
                       progress=lambda i, n: calls.append((i, n)))
    b = save_animation(states, geometry, tmp_path / "b.gif", legs=GAIT * 3, fps=5, title="t")
    with Image.open(a) as im:
        assert im.n_frames == len(states) == 13
        assert im.info["duration"] == 200
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(12)
        last = np.asarray(im.convert("RGB"))
    assert first.shape == (432, 720, 3) and not np.array_equal(first, last)
    # the shared palette keeps the colours that frame 0 lacks (the trail; moving cirri in the cell)
    from walker.render import TRAIL_COLOR
    green = np.array([int(TRAIL_COLOR[i:i + 2], 16) for i in (1, 3, 5)])
    def n_green(img):  # in the trail panel (left; the legend, right, shows the colour in every frame)
        return int(np.all(np.abs(img[:, :int(0.55 * img.shape[1])].astype(int) - green) < 16, axis=-1).sum())
    assert n_green(first) == 0 and n_green(last) > 30
    assert a.read_bytes() == b.read_bytes()
    assert calls == [(i, 13) for i in range(1, 14)]
    assert not list(tmp_path.glob(".*.tmp*"))  # the temporary files are gone


def test_gif_of_the_initial_state_only(geometry, tmp_path):
    from walker.render import save_animation

    p = save_animation(simulate_states([], geometry), geometry, tmp_path / "one.gif")
    with Image.open(p) as im:
        assert im.n_frames == 1


def test_gif_of_a_nine_cirrus_layout(tmp_path):
    from walker.render import save_animation

    g = parse_geometry("".join(f"{{ c{i} [{30 * np.cos(i):.3f}, {20 * np.sin(i):.3f}] }}\n" for i in range(9)))
    legs = [1, 4, 0, 7, 1, 4]
    p = save_animation(simulate_states(legs, g), g, tmp_path / "nine.gif", legs=legs)
    with Image.open(p) as im:
        assert im.n_frames == 7


def test_animation_rejects_bad_input(states, geometry, tmp_path):
    from walker.render import save_animation

    with pytest.raises(WalkerInputError, match=r"\.gif or \.mp4"):
        save_animation(states, geometry, tmp_path / "a.avi")
    with pytest.raises(WalkerInputError, match="fps"):
        save_animation(states, geometry, tmp_path / "a.gif", fps=0)
    with pytest.raises(WalkerInputError, match="one commanded leg per step"):
        save_animation(states, geometry, tmp_path / "a.gif", legs=[1, 2])
    with pytest.raises(WalkerInputError, match="state vectors"):
        save_animation(states[:, :-1], geometry, tmp_path / "a.gif")
    assert not list(tmp_path.iterdir())


def test_mp4(states, geometry, tmp_path):
    import imageio_ffmpeg  # noqa: F401  (in the test extra: MP4 is tested, never skipped)
    from walker.render import save_animation

    p = save_animation(states, geometry, tmp_path / "a.mp4", legs=GAIT * 3, fps=10)
    data = p.read_bytes()
    assert len(data) > 2000 and data[4:8] == b"ftyp"


def test_mp4_without_imageio_ffmpeg_says_how_to_fix(states, geometry, tmp_path, monkeypatch):
    import sys

    from walker.render import save_animation

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(WalkerInputError, match="MP4 needs imageio-ffmpeg"):
        save_animation(states, geometry, tmp_path / "a.mp4")
    assert not (tmp_path / "a.mp4").exists()


# -- static figures -----------------------------------------------------------------------------------

def test_trajectory_png(states, geometry, tmp_path):
    from walker.render import save_trajectory_png

    p = save_trajectory_png(states, geometry, tmp_path / "traj.png", legs=GAIT * 3, title="gait")
    with Image.open(p) as im:
        assert im.format == "PNG" and im.size == (900, 720)
        assert np.asarray(im.convert("L")).std() > 10
    assert p.stat().st_size > 20_000


def test_gait_diagram(geometry, tmp_path):
    from walker.render import save_gait_diagram

    tr = simulate(GAIT * 5, geometry)
    p = save_gait_diagram(tr.modes, tmp_path / "gait.png", legs=tr.legs, names=geometry.names, title="gait")
    with Image.open(p) as im:
        w, h = im.size
        assert h > 14 * 25 and w >= 700
        assert np.asarray(im.convert("L")).std() > 10
    # without names or legs too; wrong shapes are refused
    save_gait_diagram(tr.modes, tmp_path / "plain.png")
    with pytest.raises(WalkerInputError, match="one commanded leg per step"):
        save_gait_diagram(tr.modes, tmp_path / "x.png", legs=[1])
    with pytest.raises(WalkerInputError, match="0 .attached. or 1"):
        save_gait_diagram(tr.modes * 2, tmp_path / "x.png")


def test_gait_diagram_rows_follow_the_modes(tmp_path):
    """Leg 1 is the top row: a bar (dark) for every attached column, light for moving ones."""
    from walker.render import save_gait_diagram

    modes = np.zeros((9, 3), dtype=np.uint8)
    modes[:, 0] = 1  # leg 1 always moving
    def grey(m, name):
        with Image.open(save_gait_diagram(m, tmp_path / name)) as im:
            return np.asarray(im.convert("L"), dtype=float)

    a = grey(modes, "a.png")
    modes2 = modes.copy()
    modes2[:, 0] = 0
    modes2[:, 2] = 1  # now leg 3 moving
    b = grey(modes2, "b.png")
    changed = np.flatnonzero(np.any(a != b, axis=1))
    top_rows, bottom_rows = changed[changed < a.shape[0] / 2], changed[changed >= a.shape[0] / 2]
    assert top_rows.size and bottom_rows.size
    # the top band is darker in b (leg 1 attached), the bottom band darker in a (leg 3 attached)
    assert b[top_rows].mean() < a[top_rows].mean() and a[bottom_rows].mean() < b[bottom_rows].mean()


# -- walker render ------------------------------------------------------------------------------------

def test_cli_render_default_gif(tmp_path, capsys):
    res = _write_result(tmp_path / "run" / "result.json", GAIT * 2)
    rc, out, err = _run(capsys, "render", res)
    assert rc == 0, err
    gif = tmp_path / "run" / "animation.gif"
    with Image.open(gif) as im:
        assert im.n_frames == 9
    assert out.count("\n") == 1 and str(gif) in out and "9 frames" in out
    first = gif.read_bytes()
    rc, out, err = _run(capsys, "render", res, "--fps", "4", "--overwrite")  # replacing needs --overwrite
    assert rc == 0, err
    assert gif.read_bytes() != first
    with Image.open(gif) as im:
        assert im.info["duration"] == 250


def test_cli_render_out_and_stochastic_replay(tmp_path, capsys):
    params = WalkerParams(p_switch=0.6)
    res = _write_result(tmp_path / "result.json", GAIT * 3, params=params, seed=7)
    rc, out, err = _run(capsys, "render", res, "--out", tmp_path / "sub" / "walk.gif", "--fps", "3")
    assert rc == 0, err
    with Image.open(tmp_path / "sub" / "walk.gif") as im:
        assert im.n_frames == 13


def test_cli_render_mp4(tmp_path, capsys):
    import imageio_ffmpeg  # noqa: F401  (in the test extra: MP4 is tested, never skipped)
    res = _write_result(tmp_path / "result.json", GAIT)
    rc, out, err = _run(capsys, "render", res, "-o", tmp_path / "a.mp4")
    assert rc == 0, err
    assert (tmp_path / "a.mp4").read_bytes()[4:8] == b"ftyp"


@pytest.mark.parametrize("case, words", [
    ("missing", "cannot read"),
    ("not_json", "not valid JSON"),
    ("missing_key", "missing key 'params'"),
    ("tampered_x", "does not reproduce"),
    ("short_x", "'x' holds"),
    ("bad_leg", "leg 15 does not exist"),
    ("bad_params", "'params'"),
    ("bad_geometry", "geometry"),
])
def test_cli_render_bad_results(tmp_path, capsys, case, words):
    path = tmp_path / "result.json"
    if case == "not_json":
        path.write_text("{not json")
    elif case != "missing":
        _write_result(path, GAIT * 2)
        data = json.loads(path.read_text())
        if case == "missing_key":
            del data["params"]
        elif case == "tampered_x":
            data["x"][-1] += 1e-3
        elif case == "short_x":
            data["x"] = data["x"][:-1]
        elif case == "bad_leg":
            data["legs"][0] = 15
        elif case == "bad_params":
            data["params"]["warp"] = 9
        elif case == "bad_geometry":
            data["geometry"] = {"name": "x"}
        path.write_text(json.dumps(data))
    line = _one_line_error(*_run(capsys, "render", path))
    assert str(path) in line and words in line, line
    assert not (tmp_path / "animation.gif").exists()


@pytest.mark.parametrize("argv, words", [
    (["--out", "{d}/a.png"], ".gif or .mp4"),
    (["--out", "{d}/noext"], ".gif or .mp4"),
    (["--fps", "0"], "--fps"),
    (["--fps", "-3"], "--fps"),
    (["--fps", "abc"], "fps"),
])
def test_cli_render_bad_options(tmp_path, capsys, argv, words):
    res = _write_result(tmp_path / "result.json", GAIT)
    line = _one_line_error(*_run(capsys, "render", res, *[a.format(d=tmp_path) for a in argv]))
    assert words in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_cli_import_stays_light():
    import subprocess
    import sys

    code = ("import sys, gait_search.cli, walker.render; "
            "print(sorted(m for m in ('matplotlib', 'PIL', 'imageio_ffmpeg') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# -- readable pictures: units, orientation, row order, the animation's panels ---------------------

def test_gait_rows_run_front_to_back_with_leg_order_as_an_option(geometry, tmp_path):
    from walker.render import gait_rows, save_gait_diagram

    rows = gait_rows(geometry.n_cirri, geometry)
    x = geometry.bases[rows, 0]
    assert np.all(np.diff(x) <= 0)  # frontmost (largest x along the initial heading) first
    assert geometry.names[rows[0]] == "a" and geometry.names[rows[-1]] == "m"
    assert gait_rows(geometry.n_cirri, geometry, "leg").tolist() == list(range(geometry.n_cirri))
    assert gait_rows(4).tolist() == [0, 1, 2, 3]  # without a layout: leg order
    with pytest.raises(WalkerInputError, match="front_to_back, leg"):
        gait_rows(14, geometry, "random")
    with pytest.raises(WalkerInputError, match="needs the layout"):
        gait_rows(14, None, "front_to_back")
    tr = simulate(GAIT * 3, geometry)
    a = save_gait_diagram(tr.modes, tmp_path / "a.png", legs=tr.legs, geometry=geometry)
    b = save_gait_diagram(tr.modes, tmp_path / "b.png", legs=tr.legs, geometry=geometry, order="leg")
    again = save_gait_diagram(tr.modes, tmp_path / "c.png", legs=tr.legs, geometry=geometry)
    assert a.read_bytes() != b.read_bytes() and a.read_bytes() == again.read_bytes()


def test_animation_frame_zooms_large_labels_units_and_holds_the_tethers(geometry):
    from walker.render import UNIT
    from walker.render.frame import FrameRenderer, draw_frame
    from walker.render.outline import max_stretch, tether_magnification, tether_tips

    legs = GAIT * 10  # long enough for stretches beyond what x200 fits
    states = simulate_states(legs, geometry)
    stretch = max_stretch(states, geometry.n_cirri)
    magnify = tether_magnification(geometry, stretch)
    assert magnify <= tether_magnification(geometry) and stretch * magnify <= 0.3 * geometry.span + 1e-9
    tips = tether_tips(states, geometry.n_cirri, magnify)
    r = FrameRenderer(geometry, title="t", thetas=states[:, 2], tether_reach=np.abs(tips).max(axis=0),
                      magnify=magnify)
    zoom, overview = r.tr.get_position(), r.ax.get_position()
    assert zoom.width * zoom.height > 1.5 * overview.width * overview.height  # the zoom is the readable one
    assert UNIT in r.tr.get_xlabel() and UNIT in r.tr.get_ylabel()
    for t in range(states.shape[0]):
        draw_frame(r, states, t, legs)
        (x0, x1), (y0, y1) = r.ax.get_xlim(), r.ax.get_ylim()
        ends = tether_tips(states[t], geometry.n_cirri, magnify) + states[t, :2]
        assert np.all((ends[:, 0] > x0) & (ends[:, 0] < x1) & (ends[:, 1] > y0) & (ends[:, 1] < y1)), t
    # the centre is marked on the outline, not on cirrus h (7 units from the centroid)
    marks = np.column_stack(r.centre.get_data())
    h = geometry.bases[geometry.names.index("h")]
    assert np.hypot(*(marks - (h - geometry.centroid + states[-1, :2])).T).min() > 0.1 * geometry.span
    assert UNIT in r.info.get_text()
    r.close()


def test_layout_figure_is_written_and_reproducible(geometry, tmp_path):
    from walker.render import save_layout_figure

    a = save_layout_figure(geometry, tmp_path / "a.png")
    b = save_layout_figure(geometry, tmp_path / "b.png", title="Larson's layout")
    with Image.open(a) as im:
        assert im.size == (900, 520)
    assert a.read_bytes() == save_layout_figure(geometry, tmp_path / "c.png").read_bytes()
    assert a.read_bytes() != b.read_bytes()


def test_compare_times_read_as_plain_numbers():
    from gait_search.compare import time_label

    assert [time_label(v) for v in (0.12, 1.5, 0.0934, 0.00028, 3.5e-5, 12.3)] == [
        "120 ms", "1.5 s", "93 ms", "280 µs", "35 µs", "12 s"]


def test_sweep_figure_draws_the_best_known_only_on_the_default_problem(tmp_path):
    from gait_search.reference import BEST_KNOWN
    from gait_search.sweep import run_sweep, sweep_figure
    from gait_search.sweep.figure import best_known_line

    sw = run_sweep("greedy", "steps", [10, 15], range(2), out_dir=tmp_path / "a", workers=1)
    assert best_known_line(sw) == {"10": BEST_KNOWN[10], "15": BEST_KNOWN[15]}
    assert sweep_figure(sw, tmp_path / "a" / "sweep.png").stat().st_size > 0
    other = run_sweep("greedy", "ties", ["lowest", "random"], range(2), steps=15, out_dir=tmp_path / "b",
                      workers=1, params=WalkerParams(eta=25.0))
    assert best_known_line(other) == {}
    same = run_sweep("greedy", "ties", ["lowest", "random"], range(2), steps=15, out_dir=tmp_path / "c", workers=1)
    assert best_known_line(same) == {"lowest": BEST_KNOWN[15], "random": BEST_KNOWN[15]}


def test_visited_states_axes_name_the_cirri():
    from gait_search.dqn.plots import _cirri

    names = default_geometry().names
    assert _cirri(names, 0, 7) == "a–g" and _cirri(names, 7, 14) == "h–n" and _cirri(names, 7, 8) == "h"
    assert _cirri(None, 0, 7) == "legs 1–7"
