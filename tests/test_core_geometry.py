"""Cirrus files: parsing, the default layout, and every malformed file rejected with file and line."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import walker
import walker.gait
from walker.errors import WalkerInputError
from walker.geometry import Geometry, default_geometry, load_geometry, parse_geometry

from conftest import assert_one_line_error, geometry_text

TRIANGLE = "{ a [0, 0] }\n{ b [1, 0] }\n{ c [0, 1] }\n"


def _grid(n):
    return geometry_text([f"c{i}" for i in range(n)], [(float(i % 8) * 10, (i // 8) * 7 + 0.5 * (i % 8) ** 2) for i in range(n)])


# --- good files ---------------------------------------------------------------------------------------

def test_default_geometry_is_larson14():
    g = default_geometry()
    assert g.n_cirri == 14 and g.name == "larson14"
    assert g.names == tuple("abcdefghijklmn")
    assert g.bases[0].tolist() == [384.0, 123.0] and g.bases[-1].tolist() == [51.0, 113.0]
    assert g.bases.shape == (14, 2) and not g.bases.flags.writeable
    assert load_geometry(None) is g
    diff = g.bases[:, None] - g.bases[None]
    assert g.span == pytest.approx(np.sqrt((diff**2).sum(-1)).max())
    np.testing.assert_array_equal(g.centroid, g.bases.mean(0))


def test_free_format_comments_and_whitespace():
    text = "% a comment\n  % indented comment\n{a[0,0]}{ b\n [ 1.5 ,\n -2e1 ]\n }\n\n{ c [3 4] }\n"
    g = parse_geometry(text)
    assert g.names == ("a", "b", "c")
    assert g.bases.tolist() == [[0.0, 0.0], [1.5, -20.0], [3.0, 4.0]]


def test_to_text_round_trip():
    g = default_geometry()
    h = parse_geometry(g.to_text())
    assert h.names == g.names and np.array_equal(h.bases, g.bases) and h.digest == g.digest


def test_translated_changes_only_positions():
    g = default_geometry()
    t = g.translated(3.0, -4.0)
    assert t.names == g.names and np.array_equal(t.bases, g.bases + [3.0, -4.0])
    assert t.span == pytest.approx(g.span, rel=1e-15) and t.digest != g.digest


@pytest.mark.parametrize("n", [3, 63])
def test_extreme_sizes_load_and_simulate(tmp_path, cli, n):
    path = tmp_path / f"grid{n}.txt"
    path.write_text(_grid(n))
    g = load_geometry(path)
    assert g.n_cirri == n and g.name == f"grid{n}"
    legs = [1, n, 2, n - 1, 1, 0, n, 2] * 3
    traj = walker.simulate(legs, g)
    assert traj.modes.shape == (len(legs) + 1, n)
    assert traj.modes[0].sum() == 0
    assert traj.gait_states[1] == 1 << (n - 1)  # leg 1 is the most significant bit
    assert traj.gait_states[2] == (1 << (n - 1)) | 1
    assert np.all(np.isfinite(traj.x)) and traj.x[3] != traj.x[0]  # a command moves the cell two steps later
    rc, out, err = cli("simulate", "--geometry", path, "--legs", ",".join(map(str, legs)), "--format", "json",
                       "--allow-unstable")  # the default eta is unstable at 63 cirri (63·2/20 >= 2)
    assert rc == 0, err
    data = json.loads(out)
    assert data["x"] == traj.x.tolist() and data["modes"] == traj.modes.tolist()
    rc, out, err = cli("simulate", "--geometry", path, "--legs", str(n + 1), "--allow-unstable")
    line = assert_one_line_error(rc, out, err)
    assert f"leg {n + 1}" in line and f"1..{n}" in line


@settings(max_examples=30, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.integers(-10**6, 10**6), st.integers(-10**6, 10**6)), min_size=3, max_size=63, unique=True))
def test_parse_round_trip_property(points):
    names = [f"k{i}" for i in range(len(points))]
    bases = [(x / 8.0, y / 8.0) for x, y in points]
    g = parse_geometry(geometry_text(names, bases))
    assert g.names == tuple(names)
    assert g.bases.tolist() == [list(b) for b in bases]


# --- bad files ----------------------------------------------------------------------------------------

# name -> (file text, line the message must name or None for a file-level error, words the message must contain)
BAD_FILES = {
    "empty": ("", None, "empty"),
    "blank": ("  \n\n\t\n", None, "empty"),
    "only_comments": ("% larson layout\n% nothing here\n", None, "no cirri"),
    "unclosed_brace": ("{ a [0, 0] }\n{ b [1, 0]\n{ c [0, 1] }\n", 2, "unbalanced '{'"),
    "unclosed_brace_at_end": (TRIANGLE + "{ d [2, 2]\n", 4, "unbalanced '{'"),
    "stray_close_brace": ("{ a [0, 0] }\n{ b [1, 0] }\n}\n{ c [0, 1] }\n", 3, "unbalanced '}'"),
    "unclosed_bracket": ("{ a [0, 0] }\n{ b [1, 0 }\n{ c [0, 1] }\n", 2, "unbalanced '['"),
    "unclosed_bracket_at_end": (TRIANGLE + "{ d [2, 2\n", 4, "unbalanced '['"),
    "stray_close_bracket": ("{ a [0, 0] }\n]\n{ b [1, 0] }\n{ c [0, 1] }\n", 2, "unbalanced ']'"),
    "missing_open_bracket": ("{ a [0, 0] }\n{ b 1, 0] }\n{ c [0, 1] }\n", 2, "expected '['"),
    "missing_coordinate": ("{ a [0, 0] }\n{ b [1] }\n{ c [0, 1] }\n", 2, "missing coordinate"),
    "missing_both_coordinates": ("{ a [0, 0] }\n{ b [] }\n{ c [0, 1] }\n", 2, "missing coordinate"),
    "three_coordinates": ("{ a [0, 0] }\n{ b [1, 0, 2] }\n{ c [0, 1] }\n", 2, "more than two coordinates"),
    "non_numeric": ("{ a [0, 0] }\n{ b [1, y] }\n{ c [0, 1] }\n", 2, "'y' is not a number"),
    "nan": ("{ a [0, 0] }\n{ b [NaN, 1] }\n{ c [0, 1] }\n", 2, "not finite"),
    "inf": ("{ a [0, 0] }\n{ b [1, 0] }\n{ c [0, -inf] }\n", 3, "not finite"),
    "overflow_to_inf": ("{ a [0, 0] }\n{ b [1e999, 0] }\n{ c [0, 1] }\n", 2, "not finite"),
    "no_name": ("{ a [0, 0] }\n{ [1, 0] }\n{ c [0, 1] }\n", 2, "without a name"),
    "junk_between_cirri": ("{ a [0, 0] }\njunk\n{ b [1, 0] }\n{ c [0, 1] }\n", 2, "expected '{'"),
    "duplicate_name": ("{ a [0, 0] }\n{ b [1, 0] }\n{ c [0, 1] }\n{ b [2, 2] }\n", 4, "duplicate cirrus name 'b'"),
    "same_point": ("{ a [0, 0] }\n{ b [1, 0] }\n{ c [1.0, 0.0] }\n", 3, "same point"),
    "two_cirri": ("{ a [0, 0] }\n{ b [1, 0] }\n", None, "at least 3"),
    "one_cirrus": ("% one\n{ a [0, 0] }\n", None, "at least 3"),
    "64_cirri": (_grid(64), 64, "at most 63"),
}


def _check_message(line: str, path, lineno, words):
    assert str(path) in line, line
    assert words in line, line
    if lineno is not None:
        assert f"{path}:{lineno}:" in line, line
    else:
        assert not re.search(re.escape(str(path)) + r":\d", line), line


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_file_library(tmp_path, name):
    text, lineno, words = BAD_FILES[name]
    path = tmp_path / f"{name}.txt"
    path.write_text(text)
    with pytest.raises(WalkerInputError) as exc:
        load_geometry(path)
    assert isinstance(exc.value, ValueError)
    _check_message(str(exc.value), path, lineno, words)
    with pytest.raises(WalkerInputError) as exc:
        parse_geometry(text, "layout.txt")
    _check_message(str(exc.value), "layout.txt", lineno, words)


@pytest.mark.parametrize("name", list(BAD_FILES))
@pytest.mark.parametrize("command", ["simulate", "noisy"])
def test_bad_file_cli(tmp_path, cli, name, command):
    text, lineno, words = BAD_FILES[name]
    path = tmp_path / f"{name}.txt"
    path.write_text(text)
    args = ["--legs", "1"] if command == "simulate" else ["--steps", "2", "--runs", "1"]
    rc, out, err = cli(command, "--geometry", path, *args)
    _check_message(assert_one_line_error(rc, out, err), path, lineno, words)


@pytest.mark.parametrize("kind", ["directory", "missing", "binary"])
def test_unreadable_file_cli(tmp_path, cli, kind):
    if kind == "directory":
        path = tmp_path / "a_dir"
        path.mkdir()
    elif kind == "missing":
        path = tmp_path / "does_not_exist.txt"
    else:
        path = tmp_path / "binary.txt"
        path.write_bytes(b"\xff\xfe\x00{ a [0, 0] }\x80\x81")
    rc, out, err = cli("simulate", "--geometry", path, "--legs", "1")
    line = assert_one_line_error(rc, out, err)
    assert str(path) in line
    with pytest.raises(WalkerInputError, match=re.escape(str(path))):
        load_geometry(path)


def test_comment_lines_count_in_line_numbers(tmp_path):
    text = "% header\n%\n{ a [0, 0] }\n\n% gap\n{ b [1, 0] }\n{ c [0, oops] }\n"
    with pytest.raises(WalkerInputError, match=r"^g\.txt:7: "):
        parse_geometry(text, "g.txt")


def test_63_is_the_largest_state_that_fits():
    g = parse_geometry(_grid(63))
    w = walker.Walker(g)
    for leg in range(1, 64):
        w.step(leg)
    assert w.gait_state == (1 << 63) - 1
    assert walker.gait.decode(w.gait_state, 63) == [1] * 63


@pytest.mark.parametrize("n", [2, 64, 70])
def test_a_hand_made_geometry_outside_3_to_63_cirri_is_refused(n):
    # the kernels pack the modes into one int64 gait state: a larger layout would get wrong masks
    names = tuple(f"c{i}" for i in range(n))
    with pytest.raises(WalkerInputError, match=f"{n} cirri"):
        Geometry(names, np.arange(2 * n, dtype=float).reshape(n, 2))
    with pytest.raises(WalkerInputError, match="names but"):
        Geometry(("a", "b", "c"), np.zeros((4, 2)))
