"""Figures and names that read right: folder names and titles that name the layout and the leg cap,
sweep.png's search time on a panel of its own, compare.png's labels inside their plots, the cirrus
names of a frame clear of the commanded ring, ``walker analyze``'s period in steps, and the column of
coordinates.csv that says which command led into a row."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from walker.commands import legs_mask, parse_commands
from walker.gait import GaitRules
from walker.geometry import default_geometry
from gait_search.domain import Problem
from gait_search.plan import execute
from gait_search.results import parse_sequence, record_title, result_title, write_plan
from webtools import ring_geometry

N = 14
CLEAR_OF_FRAME_PX = 3.0  # a label this close to a plot's top edge runs into its frame line


@pytest.fixture
def ring_file(tmp_path):
    path = tmp_path / "layouts" / "ring9.txt"
    path.parent.mkdir()
    path.write_text(ring_geometry().to_text())
    return path


def _only_folder(root):
    (folder,) = [p for p in root.iterdir() if not p.name.startswith(".")]
    return folder.name


# -- folder names -----------------------------------------------------------------------------------

def test_a_planner_folder_names_its_layout_and_leg_cap(cli, tmp_path, monkeypatch, ring_file):
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli("random", "--steps", "5", "--geometry", ring_file, "--max-legs", "3", "--no-animation")
    assert rc == 0, err
    assert _only_folder(tmp_path / "outputs") == "random_ring9_k3_legal_steps5_seed0"
    assert out.rstrip().endswith("outputs/random_ring9_k3_legal_steps5_seed0")


def test_sweep_and_compare_folders_are_named_by_the_same_rule(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = cli("compare", "--steps", "3", "--seeds", "1", "--planners", "random", "--workers", "1")
    assert rc == 0, err
    rc, _, err = cli("sweep", "--planner", "random", "--vary", "steps=3,4", "--seeds", "1", "--workers", "1",
                     "--max-legs", "2")
    assert rc == 0, err
    names = sorted(p.name for p in (tmp_path / "outputs").iterdir() if not p.name.startswith("."))
    assert names == ["compare_larson14_k1_steps3", "sweep_random_steps_larson14_k2"]


def test_folder_name_helper():
    from gait_search.naming import folder_name, layout_tag

    g = default_geometry()
    assert folder_name("mcts", g, GaitRules(max_legs=14), "depth4", "steps30", "seed0") == \
        "mcts_larson14_k14_depth4_steps30_seed0"
    assert folder_name("dqn", g, GaitRules(), "episodes500", "seed0") == "dqn_larson14_k1_episodes500_seed0"
    assert folder_name("sweep_mcts_steps", g, GaitRules(), "") == "sweep_mcts_steps_larson14_k1"
    assert layout_tag("my layout/v2 (é)") == "my-layout-v2"


# -- titles -----------------------------------------------------------------------------------------

def test_titles_name_the_layout_and_the_leg_cap():
    assert result_title("mcts", 20, 2.64399, "larson14", 1) == \
        "mcts on larson14, 1 cirrus per step: 20 steps, distance 2.6440"
    assert "ring9, up to 9 cirri per step" in result_title("beam", 30, 3.9, "ring9", 9)
    old = {"planner": "mcts", "geometry": {"name": "larson14"}, "rules": {"min_attached": 3, "no_repeat": True}}
    assert record_title(old, 20, 2.6) == "mcts on larson14, 1 cirrus per step: 20 steps, distance 2.6000"


def test_every_picture_of_a_result_carries_that_title(tmp_path, monkeypatch):
    from walker import render

    titles = {}
    for module, name in ((render.figures, "trajectory_figure"), (render.figures, "gait_diagram_figure"),
                         (render, "save_animation")):
        real = getattr(module, name)

        def spy(*args, _real=real, _name=name, **kwargs):
            titles[_name] = kwargs["title"]
            return _real(*args, **kwargs)

        monkeypatch.setattr(module, name, spy)
    problem = Problem(ring_geometry(), Problem.make(4).params, GaitRules(max_legs=3), 4)
    plan = execute(problem, "beam", {}, parse_commands("1+2,3,0,4+5", 9), 0, 0.0)
    write_plan(plan, tmp_path / "run", animation=True, fps=5)
    assert set(titles) == {"trajectory_figure", "gait_diagram_figure", "save_animation"}
    assert all(t.startswith("beam on ring9, up to 3 cirri per step: 4 steps") for t in titles.values()), titles


# -- sweep.png and compare.png ------------------------------------------------------------------------

@pytest.fixture
def saved_figures(monkeypatch):
    """The figures written through ``walker.io.save_figure``, captured (drawn) before they are saved."""
    import walker.io

    real = walker.io.save_figure
    figures = []

    def keep(fig, path, **kwargs):
        fig.canvas.draw()
        figures.append({"axes": [(ax, ax.get_window_extent(), [t for t in ax.texts]) for ax in fig.axes],
                        "ylabels": [ax.get_ylabel() for ax in fig.axes], "title": fig.axes[0].get_title(),
                        "suptitle": fig.get_suptitle()})
        return real(fig, path, **kwargs)

    monkeypatch.setattr(walker.io, "save_figure", keep)
    return figures


def test_sweep_figure_gives_search_time_its_own_panel(tmp_path, saved_figures):
    from gait_search.sweep.figure import sweep_figure
    from gait_search.sweep.run import SweepResult

    rows = [{"depth": str(d), "seed": str(s), "distance_x": str(1.0 + 0.001 * d), "search_seconds": str(0.004 * d),
             "geometry": "ring9", "max_legs": "3"} for d in (1, 2, 3) for s in (0, 1)]
    result = SweepResult(tmp_path / "sweep.csv", "mcts", "depth", [1, 2, 3], [0, 1], list(rows[0]), rows, 6, 0,
                         False, 0.0, {"steps": 12, "simulations": 100})
    sweep_figure(result, tmp_path / "sweep.png")
    (fig,) = saved_figures
    assert len(fig["axes"]) == 2, "distance and search time, one panel each (no twin axis)"
    (top, top_box, _), (bottom, bottom_box, _) = fig["axes"]
    assert "distance" in fig["ylabels"][0] and "search time" in fig["ylabels"][1]
    assert bottom_box.y1 < top_box.y0, "the time panel lies below the distance panel, not over it"
    assert top.get_ylim()[0] == 0.0 and bottom.get_ylim()[0] == 0.0
    (times,) = bottom.containers  # the errorbar of the mean search time, in ms
    assert times.lines[0].get_ydata().tolist() == pytest.approx([4.0, 8.0, 12.0])
    assert not top.containers[0].lines[0].get_ydata().tolist() == pytest.approx([4.0, 8.0, 12.0])
    assert "ring9, up to 3 cirri per step" in fig["title"]


def test_compare_labels_stay_inside_their_plots(tmp_path, saved_figures):
    from gait_search.compare import CompareResult, compare_figure, summarize

    seconds = {"random": 9.7e-6, "greedy": 2.78e-4, "beam": 0.153, "mcts": 0.021}  # a newcomer's trial
    rows = [{"planner": p, "seed": s, "steps": 12, "distance_x": d, "fraction_of_best": d / 0.9962,
             "search_seconds": seconds[p], "settings": {}}
            for p, d in (("random", 0.386), ("greedy", 0.993), ("beam", 0.9962), ("mcts", 0.9962)) for s in (0, 1)]
    result = CompareResult(12, list(seconds), [0, 1], {}, rows, 0.9962, "beam", False, 0.0,
                           problem=Problem.make(12, rules=GaitRules(max_legs=14)))
    result.summary = summarize(result)
    compare_figure(result, tmp_path / "compare.png")
    (fig,) = saved_figures
    labels = 0
    for ax, box, texts in fig["axes"]:
        renderer = ax.figure.canvas.get_renderer()
        for text in texts:
            extent = text.get_window_extent(renderer)
            assert box.x0 <= extent.x0 and extent.x1 <= box.x1, text.get_text()
            # inside, and clear of the frame line along the top (it is drawn about a pixel wide)
            assert box.y0 <= extent.y0 and extent.y1 <= box.y1 - CLEAR_OF_FRAME_PX, (text.get_text(), extent.y1, box.y1)
            labels += 1
    assert labels == 12 and any("153 ms" == t.get_text() for _, _, ts in fig["axes"] for t in ts)
    assert "larson14, up to 14 cirri per step" in fig["suptitle"]


# -- the frame: names beside the commanded ring ---------------------------------------------------------

@pytest.mark.parametrize("geometry, size", [(default_geometry(), (720, 432)), (default_geometry(), (480, 360)),
                                            (ring_geometry(), (720, 432))])
def test_no_cirrus_name_lies_under_a_commanded_ring(geometry, size):
    """Measured on the drawn artists: the ring's outer radius (marker size and edge) around each base,
    and the box of every name's glyphs where the frame placed them."""
    from walker.layout import initial_state
    from walker.render.frame import FrameRenderer
    from walker.render.style import DPI

    renderer = FrameRenderer(geometry, size, title="t")
    renderer.draw(initial_state(geometry.bases), leg=list(range(1, geometry.n_cirri + 1)))  # every cirrus ringed
    renderer.fig.canvas.draw()
    ax = renderer.ax
    ring = renderer.ring_radius_points() * DPI / 72.0
    rings = ax.transData.transform(np.column_stack(renderer.cmd.get_data()))
    assert len(rings) == geometry.n_cirri
    offsets = ax.transData.transform(renderer.labels.get_offsets())
    for i, path in enumerate(renderer.labels.get_paths()):
        e = path.get_extents()
        lo, hi = offsets[i] + (e.x0, e.y0), offsets[i] + (e.x1, e.y1)
        nearest = np.clip(rings, lo, hi)  # the point of the name's box nearest to each ring's centre
        gaps = np.hypot(*(nearest - rings).T) - ring
        assert gaps.min() > 0, (geometry.names[i], gaps.min())
    renderer.close()


def test_every_cirrus_name_is_drawn():
    """A glyph under a pixel wide (l, i) must not vanish on the pixel grid: the frame with its names
    differs from the frame without them inside every name's box."""
    from walker.layout import initial_state
    from walker.render.frame import FrameRenderer

    geometry = default_geometry()
    renderer = FrameRenderer(geometry)
    renderer.draw(initial_state(geometry.bases), leg=12)
    named = renderer.rgb().astype(int)
    renderer.labels.set_visible(False)
    bare = renderer.rgb().astype(int)
    H = named.shape[0]
    offsets = renderer.ax.transData.transform(renderer.labels.get_offsets())
    for i, path in enumerate(renderer.labels.get_paths()):
        e = path.get_extents()
        x0, x1 = int(offsets[i][0] + e.x0), int(np.ceil(offsets[i][0] + e.x1))
        y0, y1 = int(H - (offsets[i][1] + e.y1)), int(np.ceil(H - (offsets[i][1] + e.y0)))
        inked = (np.abs(named - bare)[y0:y1 + 1, x0:x1 + 1].max(axis=2) > 60).sum()
        assert inked >= 3, (geometry.names[i], inked)
    renderer.close()


# -- walker analyze: the period in steps ------------------------------------------------------------------

def _analyze_rows(cli, folder, monkeypatch) -> dict:
    monkeypatch.setenv("COLUMNS", "200")
    rc, out, err = cli("analyze", folder)
    assert rc == 0, err
    rows = {}
    for line in out.splitlines():
        cells = [c.strip() for c in re.split(r"[│┃|]", line) if c.strip()]
        if len(cells) == 2:
            rows[cells[0]] = cells[1]
    return rows


@pytest.mark.parametrize("max_legs, gait", [(14, "1+2,3+4"), (1, "12,3,2,14,5,6,7,8")])
def test_analyze_reports_the_period_in_steps_and_lists_one_cycle(cli, tmp_path, monkeypatch, max_legs, gait):
    commands = parse_commands(",".join([gait] * 8), N)
    plan = execute(Problem.make(len(commands), rules=GaitRules(max_legs=max_legs)), "beam", {}, commands, 0, 0.0)
    write_plan(plan, tmp_path / "run", animation=False)
    rows = _analyze_rows(cli, tmp_path / "run", monkeypatch)
    analysis = json.loads((tmp_path / "run" / "analysis.json").read_text())
    period = len(gait.split(","))
    assert analysis["period"] == period and analysis["cycle"] == 2 * period  # each leg toggled once a period
    assert rows["command period (steps)"].startswith(f"{period}:")
    assert rows["gait cycle (steps)"].startswith(f"{2 * period}:")
    (label,) = [k for k in rows if k.startswith("one gait cycle")]
    listed = rows[label].split()
    assert label == f"one gait cycle ({len(listed)} commands)" and len(listed) == 2 * period
    assert listed == (gait.split(",") * 2)
    assert not any("(legs)" in k for k in rows)


# -- coordinates.csv: the command that led into a row ---------------------------------------------------

@pytest.mark.parametrize("commands_text, max_legs", [("12,3,2,14,5,6", 1), ("5+6+7,4,0,1+2,9+10", 14)])
def test_coordinates_name_the_command_that_led_into_each_row(tmp_path, commands_text, max_legs):
    commands = parse_commands(commands_text, N)
    plan = execute(Problem.make(len(commands), rules=GaitRules(max_legs=max_legs)), "beam", {}, commands, 0, 0.0)
    write_plan(plan, tmp_path, animation=False)
    with open(tmp_path / "coordinates.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["step", "x", "y", "theta", "gait_state", "command_into_row"]
    sequence = parse_sequence((tmp_path / "sequence.txt").read_text())
    assert rows[0]["command_into_row"] == "0"
    for t, row in enumerate(rows[1:], start=1):  # row t: the state after step t, and step t's command ...
        legs = [int(v) for v in row["command_into_row"].split("+")] if row["command_into_row"] != "0" else []
        assert legs == sequence["commands"][t - 1]  # ... which sequence.txt shows beside state t - 1
    for t, modes in enumerate(sequence["states"]):  # the rows and the lines are the same states
        assert int(rows[t]["gait_state"]) == int("".join(map(str, modes)), 2)
    assert [int(r["step"]) for r in rows] == list(range(len(commands) + 1))
    first = sequence["commands"][0]
    assert rows[1]["command_into_row"] == "+".join(map(str, first)) and legs_mask(first, N) == commands[0]
