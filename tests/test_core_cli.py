"""The command line: help, light imports, and one-line errors with exit status 2 for every bad input."""

from __future__ import annotations

import json

import pytest

from conftest import assert_one_line_error, run_python

TRIANGLE = "{ a [0, 0] }\n{ b [1, 0] }\n{ c [0, 1] }\n"


def test_help_exits_zero(cli):
    rc, out, err = cli("--help")
    assert rc == 0, err
    assert "simulate" in out and "noisy" in out
    rc, out, err = cli("simulate", "--help")
    assert rc == 0 and "--legs" in out and "--geometry" in out and "--detachment" in out
    rc, out, err = cli("noisy", "--help")
    assert rc == 0 and "--p10" in out and "--p01" in out


def test_no_arguments_shows_help(cli):
    rc, out, err = cli()
    assert rc == 2 and "simulate" in out


def test_import_cli_is_light():
    code = ("import gait_search.cli, sys; "
            "print(sorted(m for m in ('numba','torch','gymnasium','matplotlib') if m in sys.modules))")
    res = run_python(code)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_console_script_help():
    res = run_python("import sys; from gait_search.cli import main; sys.exit(main(['--help']))")
    assert res.returncode == 0 and "simulate" in res.stdout
    res = run_python("import sys; from gait_search.cli import main; sys.exit(main(['simulate', '--legs', '99']))")
    assert res.returncode == 2 and res.stdout == "" and res.stderr.count("\n") == 1 and "leg 99" in res.stderr


def test_legs_zero_is_no_command(cli):
    rc, out, err = cli("simulate", "--legs", "0,0", "--format", "json")
    assert rc == 0, err
    data = json.loads(out)
    assert data["legs"] == [0, 0] and data["distance_x"] == 0.0 and len(data["x"]) == 3


BAD_SIMULATE = {
    "eta_zero": (["--legs", "1", "--eta", "0"], "eta"),
    "eta_negative": (["--legs", "1", "--eta", "-2"], "eta"),
    "eta_nan": (["--legs", "1", "--eta", "nan"], "eta"),
    "eta_inf": (["--legs", "1", "--eta", "inf"], "eta"),
    "eta_not_a_number": (["--legs", "1", "--eta", "fast"], "--eta"),
    "p_switch_above_one": (["--legs", "1", "--p-switch", "1.5"], "p_switch"),
    "p_switch_negative": (["--legs", "1", "--p-switch", "-0.1"], "p_switch"),
    "spring_negative": (["--legs", "1", "--spring-constant", "-1"], "spring_constant"),
    "force_negative": (["--legs", "1", "--cirrus-force", "-1"], "cirrus_force"),
    "detachment_length_negative": (["--legs", "1", "--detachment-length", "-0.5"], "detachment_length"),
    "unknown_detachment_rule": (["--legs", "1", "--detachment", "sometimes"], "--detachment"),
    "leg_too_large": (["--legs", "1,15"], "leg 15"),
    "leg_negative": (["--legs=-1"], "leg -1"),
    "leg_far_too_large": (["--legs", "99999999999999999999999"], "leg"),
    "leg_float": (["--legs", "1,2.5"], "'2.5' is not an integer"),
    "leg_word": (["--legs", "1 two"], "'two' is not an integer"),
    "leg_double_minus": (["--legs=--5"], "'--5' is not an integer"),
    "leg_superscript": (["--legs", "1,\u00b2"], "is not an integer"),
    "unknown_option": (["--legs", "1", "--speed", "3"], "--speed"),
    "both_legs_and_file": (["--legs", "1", "--legs-file", "legs.txt"], "exactly one of --legs or --legs-file"),
    "neither_legs_nor_file": ([], "exactly one of --legs or --legs-file"),
    "legs_file_missing": (["--legs-file", "{tmp}/nope.txt"], "nope.txt"),
    "legs_file_directory": (["--legs-file", "{tmp}"], "cannot read"),
    "legs_file_bad_token": (["--legs-file", "{tmp}/bad_legs.txt"], "bad_legs.txt: 'x' is not an integer"),
    "legs_file_leg_too_large": (["--legs-file", "{tmp}/big_legs.txt"], "leg 4"),
    "format_unknown": (["--legs", "1", "--format", "yaml"], "--format"),
    "seed_not_int": (["--legs", "1", "--seed", "abc"], "--seed"),
}


@pytest.mark.parametrize("name", list(BAD_SIMULATE))
def test_bad_simulate_input(tmp_path, cli, name):
    args, words = BAD_SIMULATE[name]
    (tmp_path / "legs.txt").write_text("1 2 3")
    (tmp_path / "bad_legs.txt").write_text("1 2\n3, x\n")
    (tmp_path / "big_legs.txt").write_text("1 2 3 4\n")
    (tmp_path / "tri.txt").write_text(TRIANGLE)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if name == "legs_file_leg_too_large":
        args += ["--geometry", str(tmp_path / "tri.txt")]
    rc, out, err = cli("simulate", *args)
    line = assert_one_line_error(rc, out, err)
    assert words in line, line


BAD_NOISY = {
    "p10_above_one": (["--p10", "1.5"], "p10"),
    "p01_negative": (["--p01", "-0.5"], "p01"),
    "steps_negative": (["--steps", "-1"], "--steps"),
    "runs_zero": (["--runs", "0"], "--runs"),
    "eta_zero": (["--eta", "0"], "eta"),
    "detachment_length_negative": (["--detachment-length", "-1"], "detachment_length"),
    "unknown_option": (["--legs", "1"], "--legs"),
}


@pytest.mark.parametrize("name", list(BAD_NOISY))
def test_bad_noisy_input(cli, name):
    args, words = BAD_NOISY[name]
    rc, out, err = cli("noisy", "--steps", "3", "--runs", "1", *args)
    line = assert_one_line_error(rc, out, err)
    assert words in line, line


def test_unknown_command(cli):
    rc, out, err = cli("fly")
    line = assert_one_line_error(rc, out, err)
    assert "fly" in line


def test_noisy_json_and_text(cli):
    rc, out, err = cli("noisy", "--steps", "20", "--runs", "2", "--seed", "5", "--format", "json",
                       "--p10", "0.5", "--p01", "0.5")
    assert rc == 0, err
    runs = json.loads(out)["runs"]
    assert len(runs) == 2
    assert set(runs[0]) == {"dx", "dy", "releases_spontaneous", "releases_pulled", "mean_moving",
                            "summed_displacement"}
    assert runs[0]["releases_spontaneous"] > 0
    rc, out2, err = cli("noisy", "--steps", "20", "--runs", "2", "--seed", "5", "--format", "json",
                        "--p10", "0.5", "--p01", "0.5")
    assert out2 == out  # a seed fixes the result
    rc, out, err = cli("noisy", "--steps", "5", "--runs", "1", "--seed", "1")
    assert rc == 0 and "mean" in out


def test_simulate_p_switch_seeded(cli):
    args = ("simulate", "--legs", ",".join(str(k) for k in range(1, 15)), "--p-switch", "0.5", "--format", "json")
    rc, a, _ = cli(*args, "--seed", "1")
    rc2, b, _ = cli(*args, "--seed", "1")
    assert rc == rc2 == 0 and a == b
    modes = json.loads(a)["modes"]
    assert 0 < sum(modes[-1]) < 14  # some toggles failed, some succeeded
