"""Joint commands at the interfaces: --legs/--max-legs, result files, pictures and the analysis."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_one_line_error
from gait_search.domain import Problem
from gait_search.plan import execute
from gait_search.results import format_sequence, parse_sequence, replay_result, write_plan
from walker.commands import commands_as_lists, commands_from_lists, format_command, legs_mask, parse_commands
from walker.gait import GaitRules
from walker.model import simulate

N = 14
JOINT = "5+6+7,4,0,1+2,9+10+11+12,3,-,13+14,8"
ONE_LEG_EQUIVALENT = "12,3,2,14,5,6,7"

commands_strategy = st.lists(st.sets(st.integers(1, N), max_size=N), min_size=1, max_size=12)


@given(commands_strategy)
@settings(max_examples=200, deadline=None)
def test_parse_format_round_trip(steps):
    masks = [legs_mask(sorted(s), N) for s in steps]
    text = ",".join("+".join(map(str, sorted(s))) or "0" for s in steps)
    assert parse_commands(text, N) == masks
    assert commands_from_lists(commands_as_lists(masks, N), N) == masks
    # the sequence.txt word form reads back through parse_sequence's grammar
    words = [format_command(m, N) for m in masks]
    assert all(w == "none" if not s else w == "+".join(f"leg{k}" for k in sorted(s)) for w, s in zip(words, steps))


def test_parse_refuses_empty_fields_but_keeps_a_trailing_comma():
    assert parse_commands("12,3,", N) == parse_commands("12,3", N)
    for bad in ("12,,3", ",12", "12,3,,", "1++2", "0+3", "1+1"):
        with pytest.raises(Exception):
            parse_commands(bad, N)


def test_simulate_joint_json_and_text(cli):
    rc, out, err = cli("simulate", "--legs", JOINT, "--format", "json")
    assert rc == 0, err
    data = json.loads(out)
    assert "legs" not in data
    assert data["commands"] == [[5, 6, 7], [4], [], [1, 2], [9, 10, 11, 12], [3], [], [13, 14], [8]]
    assert len(data["x"]) == 10
    assert data["modes"][1][4:7] == [1, 1, 1] and data["modes"][3] == data["modes"][2]
    rc, text, err = cli("simulate", "--legs", JOINT)
    assert rc == 0 and "command" in text and "5+6+7" in text and f"{data['distance_x']:.6f}" in text


def test_simulate_one_leg_keeps_its_output_and_adds_commands(cli):
    rc, out, err = cli("simulate", "--legs", ONE_LEG_EQUIVALENT, "--format", "json")
    data = json.loads(out)
    legs = [int(v) for v in ONE_LEG_EQUIVALENT.split(",")]
    assert data["legs"] == legs and data["commands"] == [[v] for v in legs]
    traj = simulate(legs)
    assert data["x"] == traj.x.tolist() and data["theta"] == traj.theta.tolist()
    # the same gait written with '+'-free joint syntax through a file, ending with a trailing comma
    rc2, out2, _ = cli("simulate", "--legs", ONE_LEG_EQUIVALENT.replace(",", " ") + ",", "--format", "json")
    assert rc2 == 0 and out2 == out


BAD = {
    "empty_field": (["--legs", "12,,3"], "empty step"),
    "leading_comma": (["--legs", ",12"], "empty step"),
    "leg_twice": (["--legs", "3+3"], "leg 3 appears twice"),
    "zero_joined": (["--legs", "0+3"], "joins 0"),
    "empty_plus": (["--legs", "1++2"], "empty leg"),
    "too_large": (["--legs", "1+15"], "leg 15"),
    "word": (["--legs", "1+x"], "'x' is not an integer"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_simulate_joint_errors(cli, name):
    args, words = BAD[name]
    line = assert_one_line_error(*cli("simulate", *args))
    assert words in line, line


@pytest.mark.parametrize("args, words", [
    (["--max-legs", "15"], "--max-legs must be 1..14"),
    (["--max-legs", "0"], "--max-legs must be >= 1"),
])
def test_max_legs_is_checked_against_the_layout(cli, tmp_path, args, words):
    out = tmp_path / "run"
    line = assert_one_line_error(*cli("random", "--steps", "3", "--out", str(out), *args))
    assert words in line and not out.exists()


def test_max_legs_in_every_planner_help(cli):
    for command in ("mcts", "beam", "greedy", "random", "sweep", "compare"):
        rc, out, _ = cli(command, "--help")
        assert rc == 0 and "--max-legs" in out, command


def _joint_plan(seed=0):
    problem = Problem.make(9, rules=GaitRules(3, True, 14))
    commands = parse_commands("5+6+7,4,0,1+2,9+10+11+12,3,-,13+14,8", N)
    return execute(problem, "beam", {"width": 1}, commands, seed, 0.0)


def test_joint_result_files(tmp_path):
    plan = _joint_plan()
    write_plan(plan, tmp_path, animation=True, fps=5)
    record = json.loads((tmp_path / "result.json").read_text())
    assert "legs" not in record and record["commands"][0] == [5, 6, 7] and record["commands"][2] == []
    seq = parse_sequence((tmp_path / "sequence.txt").read_text())
    assert seq["commands"] == record["commands"] and seq["legs"] is None
    assert "Action: leg5+leg6+leg7" in (tmp_path / "sequence.txt").read_text()
    assert "Action: none" in (tmp_path / "sequence.txt").read_text()
    rows = (tmp_path / "coordinates.csv").read_text().splitlines()
    assert rows[0].endswith(",command_into_row") and rows[1].endswith(",0") and rows[2].endswith(",5+6+7")
    assert rows[4].endswith(",0")
    result, _g, _p, states = replay_result(tmp_path)
    assert np.array_equal(states[:, 0], plan.trajectory.x)
    analysis = json.loads((tmp_path / "analysis.json").read_text())
    assert analysis["legs_per_command"]["histogram"] == [2, 3, 2, 1, 1]
    assert analysis["legs_per_command"]["mean"] == pytest.approx(14 / 9)  # 3+1+0+2+4+1+0+2+1 legs
    groups = {tuple(g["legs"]): g["count"] for g in analysis["release_groups"]}
    assert groups[(5, 6, 7)] == 1 and groups[(9, 10, 11, 12)] == 1
    assert all((tmp_path / f).stat().st_size > 0 for f in ("animation.gif", "gait_diagram.png", "trajectory.png"))


def test_joint_result_cli_render_and_analyze(tmp_path, cli):
    write_plan(_joint_plan(), tmp_path / "r", animation=False)
    rc, out, err = cli("render", str(tmp_path / "r"), "--out", str(tmp_path / "a.gif"))
    assert rc == 0, err
    assert "10 frames" in out
    rc, out, err = cli("analyze", str(tmp_path / "r"), "--format", "json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["legs_per_command"]["max"] == 4 and data["legs_per_command"]["joint_commands"] == 4


def test_tampered_joint_result_is_refused(tmp_path, cli):
    write_plan(_joint_plan(), tmp_path, animation=False)
    record = json.loads((tmp_path / "result.json").read_text())
    record["commands"][0] = [5, 6]
    (tmp_path / "result.json").write_text(json.dumps(record))
    line = assert_one_line_error(*cli("analyze", str(tmp_path)))
    assert "does not reproduce the stored x" in line


def test_a_plan_of_one_leg_per_step_writes_the_one_leg_files(tmp_path):
    """The format rule: a plan whose every command is one leg, at any cap, writes the one-leg files
    (``legs`` in result.json, ``Action: legK``, single legs in ``command_into_row``, no ``cycle_commands``)."""
    legs = [12, 3, 2, 14, 5, 6, 7, 8] * 3
    commands = [legs_mask([k], N) for k in legs]
    one = execute(Problem.make(len(legs)), "beam", {}, commands, 0, 0.0)
    capped = execute(Problem.make(len(legs), rules=GaitRules(max_legs=14)), "beam", {}, commands, 0, 0.0)
    write_plan(one, tmp_path / "one", animation=False)
    write_plan(capped, tmp_path / "capped", animation=False)
    for name in ("sequence.txt", "coordinates.csv", "analysis.json"):  # (the pictures' titles name the cap)
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "capped" / name).read_bytes(), name
    assert "Action: leg12\n" in (tmp_path / "one" / "sequence.txt").read_text()
    assert (tmp_path / "one" / "coordinates.csv").read_text().splitlines()[0].endswith(",command_into_row")
    analysis = json.loads((tmp_path / "one" / "analysis.json").read_text())
    assert "cycle_commands" not in analysis and analysis["cycle_legs"]
    record = json.loads((tmp_path / "one" / "result.json").read_text())
    assert record["legs"] == legs and record["commands"] == [[k] for k in legs]
    seq = parse_sequence((tmp_path / "one" / "sequence.txt").read_text())
    assert seq["legs"] == legs


def test_format_sequence_one_leg_unchanged():
    traj = simulate([12, 3])
    text = format_sequence("mcts", [12, 3], traj.modes, traj.x, traj.y)
    assert "Action: leg12" in text and "+" not in text.split("Coordinates")[0]
