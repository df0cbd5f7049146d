"""Newcomer polish (issue 12): failed commands leave nothing, Ctrl-C says what was kept, messages
speak plain language, noisy/render behave like the planners, search_seconds is the search alone."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import assert_one_line_error, run_python

FOUR = "{ a [0, 0] }\n{ b [10, 0] }\n{ c [0, 10] }\n{ d [10, 10] }\n"


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _entries(path):
    return sorted(p.name for p in path.iterdir())


# -- failed commands leave nothing behind ---------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["beam", "--width", "0"], "width"),
    (["sweep", "--depths", "1-x"], "--depths"),
    (["compare", "--dqn", "missing.pt", "--steps", "5", "--seeds", "2"], "missing.pt"),
    (["mcts", "--leaf", "comitted", "--steps", "2"], "did you mean 'committed'?"),
    (["noisy", "--steps", "0", "--p10", "2", "--out", "nz"], "p10"),
])
def test_failed_commands_create_nothing(cli, in_tmp, argv, needle):
    line = assert_one_line_error(*cli(*argv))
    assert needle in line
    assert _entries(in_tmp) == [], _entries(in_tmp)


def test_dead_end_layout_writes_nothing_and_says_why_in_words(cli, in_tmp):
    (in_tmp / "four.txt").write_text(FOUR)
    line = assert_one_line_error(*cli("mcts", "--geometry", "four.txt", "--steps", "5", "--out", "lay"))
    assert "no legal command left after" in line and "--min-attached" in line
    assert "{" not in line and "'min_attached'" not in line
    assert _entries(in_tmp) == ["four.txt"]


def test_out_under_a_file_is_refused_before_the_run(cli, in_tmp):
    (in_tmp / "afile").write_text("x")
    line = assert_one_line_error(*cli("random", "--steps", "2", "--out", "afile/run"))
    assert "afile" in line and "cannot create" in line


# -- messages ---------------------------------------------------------------------------------------

def test_choice_errors_suggest_without_pydantic_prefix(cli, in_tmp):
    for argv, hint in ((["simulate", "--legs", "1", "--detachment", "al"], "'all'"),
                       (["sweep", "--planner", "mcst"], "'mcts'"),
                       (["greedy", "--ties", "lowset"], "'lowest'")):
        line = assert_one_line_error(*cli(*argv))
        assert "Value error" not in line and f"did you mean {hint}?" in line, line


def test_depths_error_names_depths_not_vary(cli, in_tmp):
    line = assert_one_line_error(*cli("sweep", "--depths", "1-x"))
    assert "--depths" in line and "--vary" not in line


@pytest.mark.parametrize("text", ["12,,3", ",12", "1, ,2"])
def test_empty_leg_field_is_refused(cli, text):
    line = assert_one_line_error(*cli("simulate", "--legs", text))
    assert "empty" in line


def test_help_shows_no_bool_metavar(cli):
    for command in ("mcts", "noisy", "render"):
        rc, out, _ = cli(command, "--help")
        assert rc == 0 and "--help" in out
        assert "<bool>" not in out, command


def test_replay_mismatch_speaks_numbers_not_reprs(cli, in_tmp):
    rc, _, err = cli("random", "--steps", "3", "--out", "r", "--no-animation")
    assert rc == 0, err
    record = json.loads((in_tmp / "r" / "result.json").read_text())
    record["x"][-1] += 1.0
    (in_tmp / "r" / "result.json").write_text(json.dumps(record))
    line = assert_one_line_error(*cli("analyze", "r"))
    assert "np.float64" not in line and "another model" in line


def test_unstable_parameters_are_refused_unless_allowed(cli):
    from walker.params import WalkerParams

    assert WalkerParams().instability(14) is None  # the study's: 14 * 2 / 20 = 1.4
    assert WalkerParams(spring_constant=3.0).stability_ratio(14) == pytest.approx(2.1)
    line = assert_one_line_error(*cli("simulate", "--legs", "1", "--spring-constant", "3", "--format", "json"))
    assert "2.1" in line and "eta > N·k/2 = 21" in line and "--allow-unstable" in line
    rc, out, err = cli("simulate", "--legs", "1", "--spring-constant", "3", "--format", "json", "--allow-unstable")
    assert rc == 0 and json.loads(out)["legs"] == [1]
    assert err.count("\n") == 1 and err.startswith("walker: warning: unstable") and "2.1" in err
    rc, _, err = cli("simulate", "--legs", "1", "--format", "json")
    assert rc == 0 and err == ""
    # an input error prints its one line alone: the warning would only distract from it
    line = assert_one_line_error(*cli("simulate", "--legs", "99", "--spring-constant", "3", "--allow-unstable"))
    assert "leg 99" in line


def test_the_warned_regime_really_is_unstable():
    """The check is not a guess: at N k / eta >= 2 a stretched cell's x blows up, below it stays put."""
    from walker.model import simulate
    from walker.params import WalkerParams

    legs = [1, 0, 1] + [0] * 40  # release and re-attach leg 1: a stretch, then no commands
    calm = simulate(legs, params=WalkerParams(detachment_length=1e9))
    wild = simulate(legs, params=WalkerParams(spring_constant=4.0, detachment_length=1e9))
    assert np.ptp(calm.x[-10:]) < 1e-6
    assert np.ptp(wild.x[-10:]) > 1.0


# -- Ctrl-C -----------------------------------------------------------------------------------------

def _interrupt_animation(monkeypatch):
    from walker import render

    real = render.save_animation

    def stopped(*args, progress=None, **kwargs):
        def ctrl_c(done, total):
            if done >= 1:
                raise KeyboardInterrupt
        return real(*args, progress=ctrl_c, **kwargs)

    monkeypatch.setattr(render, "save_animation", stopped)


def test_ctrl_c_while_drawing_keeps_whole_files_and_says_so(cli, in_tmp, monkeypatch):
    _interrupt_animation(monkeypatch)
    rc, out, err = cli("random", "--steps", "4", "--out", "run")
    assert rc == 130 and out == ""
    assert err.count("\n") == 1 and "kept result.json" in err and "not written: animation.gif" in err
    assert "walker render run" in err
    names = _entries(in_tmp / "run")
    assert "animation.gif" not in names and not [n for n in names if n.startswith(".")]
    record = json.loads((in_tmp / "run" / "result.json").read_text())
    assert record["interrupted"] is True and record["missing_files"] == ["animation.gif"]
    monkeypatch.undo()
    rc, out, err = cli("render", in_tmp / "run")  # (undo also left in_tmp) the line's advice works
    assert rc == 0, err
    assert (in_tmp / "run" / "animation.gif").exists()


def test_unhandled_ctrl_c_prints_one_line(cli, monkeypatch):
    reached = []

    def boom(*a, **k):
        reached.append(True)
        raise KeyboardInterrupt

    monkeypatch.setattr("walker.commands.simulate_commands", boom)  # `walker simulate`'s one path
    rc, out, err = cli("simulate", "--legs", "1")
    assert reached, "the interrupt was not raised inside the simulation"
    assert rc == 130 and out == "" and err.startswith("walker: interrupted") and err.count("\n") == 1
    assert "Traceback" not in err


@pytest.mark.parametrize("phase", ["building the commands", "parsing the options"])
def test_ctrl_c_before_the_command_runs_prints_one_line(cli, monkeypatch, phase):
    """typer turns a Ctrl-C while it parses into a silent exit 130; walker says it was interrupted."""
    import typer

    reached = []

    def boom(*a, **k):
        reached.append(True)
        raise KeyboardInterrupt

    if phase == "building the commands":
        monkeypatch.setattr(typer.main, "get_command", boom)
    else:
        monkeypatch.setattr(typer._click.core.Command, "make_context", boom)
    rc, out, err = cli("simulate", "--legs", "1")
    assert reached
    assert rc == 130 and out == "" and err.startswith("walker: interrupted: ") and err.count("\n") == 1


def test_ctrl_c_while_the_command_line_loads_prints_one_line():
    """The console script (``gait_search.entry_point``) imports the command line inside a guard."""
    code = """
import sys
class Interrupting:  # a Ctrl-C while typer and the commands are imported
    def find_spec(self, name, path=None, target=None):
        if name == "typer":
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupting())
from gait_search.entry_point import main
sys.exit(main(["simulate", "--legs", "1"]))
"""
    done = run_python(code)
    assert done.returncode == 130 and done.stdout == ""
    assert done.stderr == "walker: interrupted: nothing had been saved yet\n"


ENDED_BY_THE_CONSOLE_SCRIPT = """
import atexit, os, sys
from gait_search.entry_point import main
os._exit = lambda status, _exit=os._exit: (sys.stderr.write(f"os._exit({status})\\n"), _exit(status))
def command(argv):  # stands in for the command line: registers an exit handler, prints, ends
    atexit.register(lambda: print("the command's own exit handler ran", file=sys.stderr))
    print("x" * 100_000)  # a pipe, not a terminal: block-buffered, still in the buffer at the end
    if argv == ["bug"]:
        raise RuntimeError("a bug")
    return int(argv[0])
import gait_search.cli
gait_search.cli.main = command
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("status", [0, 2, 130])
def test_the_console_script_ends_without_teardown_and_loses_nothing(status):
    """After the command returns, the last exit handler flushes both streams and ends the process
    with the command's status (``os._exit``: no teardown of numba's objects); the command's own
    exit handlers have run before it."""
    done = run_python(ENDED_BY_THE_CONSOLE_SCRIPT.replace("sys.argv[1:]", f"[{str(status)!r}]"))
    assert done.returncode == status
    assert done.stdout == "x" * 100_000 + "\n"
    assert done.stderr == f"the command's own exit handler ran\nos._exit({status})\n"


def test_an_exception_that_escapes_ends_as_python_ends():
    done = run_python(ENDED_BY_THE_CONSOLE_SCRIPT.replace("sys.argv[1:]", "['bug']"))
    assert done.returncode == 1 and done.stdout == "x" * 100_000 + "\n"
    assert "RuntimeError: a bug" in done.stderr and "os._exit" not in done.stderr
    assert "the command's own exit handler ran" in done.stderr


# -- render -----------------------------------------------------------------------------------------

def test_render_accepts_a_folder_and_refuses_to_overwrite(cli, in_tmp):
    rc, _, err = cli("random", "--steps", "3", "--out", "r")
    assert rc == 0, err
    gif = in_tmp / "r" / "animation.gif"
    before = gif.read_bytes()
    line = assert_one_line_error(*cli("render", "r"))
    assert "--overwrite" in line and gif.read_bytes() == before
    rc, out, err = cli("render", "r", "--overwrite")
    assert rc == 0, err
    assert gif.read_bytes() == before  # same title, same frames: the planner's GIF, byte for byte
    rc, out, _ = cli("render", "--help")
    assert "walker search" not in out


# -- noisy ------------------------------------------------------------------------------------------

def test_noisy_has_no_detachment_and_defaults_to_seed_0(cli):
    rc, out, _ = cli("noisy", "--help")
    assert "--detachment " not in out and "--detachment-length" in out
    first = cli("noisy", "--steps", "20", "--runs", "3", "--format", "json")
    second = cli("noisy", "--steps", "20", "--runs", "3", "--format", "json", "--seed", "0")
    assert first[0] == 0 and first[1] == second[1]


def test_noisy_out_writes_runs_csv_and_figure(cli, in_tmp):
    rc, out, err = cli("noisy", "--steps", "30", "--runs", "4", "--out", "nz")
    assert rc == 0, err
    lines = (in_tmp / "nz" / "runs.csv").read_text().splitlines()
    assert lines[0] == "run,dx,dy,releases_spontaneous,releases_pulled,mean_moving,summed_displacement"
    assert len(lines) == 5 and [r.split(",")[0] for r in lines[1:]] == ["0", "1", "2", "3"]
    rc, out, _ = cli("noisy", "--steps", "30", "--runs", "4", "--format", "json")
    assert [r["dx"] for r in json.loads(out)["runs"]] == [float(r.split(",")[1]) for r in lines[1:]]
    assert (in_tmp / "nz" / "noisy.png").stat().st_size > 1000
    line = assert_one_line_error(*cli("noisy", "--steps", "5", "--runs", "1", "--out", "nz"))
    assert "--overwrite" in line
    rc, _, err = cli("noisy", "--steps", "5", "--runs", "1", "--out", "nz", "--overwrite")
    assert rc == 0, err


def test_tables_fit_80_columns(cli, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    rc, out, _ = cli("simulate", "--legs", "12,3,2")
    assert rc == 0 and "00100000000100" in out and "…" not in out
    rc, out, _ = cli("noisy", "--steps", "10", "--runs", "2")
    assert rc == 0 and "…" not in out and "rel. pulled" in out
    assert max(len(line) for line in out.splitlines()) <= 80


# -- search_seconds ---------------------------------------------------------------------------------

def test_search_seconds_excludes_kernel_loading(monkeypatch):
    """One run's search time is the search alone: each planner loads its kernels (``plan.warm_up``)
    before its clock starts. On a clock that jumps 1000 s in every warm-up, search_seconds stays below that."""
    import sys
    import time

    from gait_search import plan as plan_module
    from gait_search.domain import Problem
    from gait_search.registry import get

    real_clock, real_warm_up = time.perf_counter, plan_module.warm_up
    jump, warmed = [0.0], []

    def slow_warm_up(kernel, *args):
        real_warm_up(kernel, *args)
        warmed.append(kernel)
        jump[0] += 1000.0

    monkeypatch.setattr(time, "perf_counter", lambda: real_clock() + jump[0])
    for name in ("random", "greedy"):
        planner = get(name)
        planner.plan(Problem.make(3), planner.config(), 0, None)  # imports the planner's modules
        for module in [m for n, m in sys.modules.items() if n.startswith("gait_search")]:
            if getattr(module, "warm_up", None) is real_warm_up:
                monkeypatch.setattr(module, "warm_up", slow_warm_up)
        warmed.clear()
        plan = planner.plan(Problem.make(3), planner.config(), 0, None)
        assert warmed, f"{name} loads no kernel before its clock starts"
        assert plan.search_seconds < 1000.0, (name, plan.search_seconds)


def test_out_folder_is_created_only_with_its_first_file(in_tmp):
    from gait_search.results import prepare_out_dir

    path = prepare_out_dir(None, "x")
    assert (in_tmp / path).resolve() == (in_tmp / "outputs" / "x").resolve()  # under the working folder
    assert not (in_tmp / "outputs").exists()
