"""``walker playground``: the rules' reasons, the session's physics (bit for bit ``walker simulate``), the
server's hardening, and the page in a real browser (marked ``browser``)."""

from __future__ import annotations

import http.client
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from webtools import Served, console_errors, grid_geometry, ring_geometry, save_screenshot

import gait_search.cli.web  # noqa: F401  (registers `walker view` and `walker playground`)


# -- the rules' reasons (plain) ---------------------------------------------------------------------------

@settings(max_examples=400, deadline=None)
@given(st.data())
def test_why_illegal_is_none_exactly_when_legal(data):
    from walker.gait import GaitRules

    n = data.draw(st.integers(3, 63))
    rules = GaitRules(data.draw(st.integers(0, n)), data.draw(st.booleans()), data.draw(st.integers(1, n)),
                      data.draw(st.sampled_from([None, True, False])))
    word = st.integers(0, (1 << n) - 1)
    g, c, prev = data.draw(word), data.draw(word), data.draw(word)
    if data.draw(st.booleans()):  # small commands, where the interesting reasons are
        c &= (1 << data.draw(st.integers(0, n))) - 1
        c &= ~(data.draw(word) & data.draw(word))
    why = rules.why_illegal(g, c, prev, n)
    assert (why is None) == rules.is_legal(g, c, prev, n), (why, g, c, prev, rules)
    assert why is None or ("\n" not in why and why)


def test_why_illegal_words():
    from walker.gait import GaitRules
    from walker.commands import legs_mask

    r = GaitRules()
    assert r.why_illegal(0, legs_mask([3], 14), legs_mask([3], 14), 14) == "commanded last step"
    assert r.why_illegal(0, legs_mask([3, 4], 14), 0, 14) == "more than 1 leg"
    eleven_moving = legs_mask(range(1, 12), 14)
    assert r.why_illegal(eleven_moving, legs_mask([12], 14), 0, 14).startswith("would leave 2 attached")
    assert "empty" in r.why_illegal(0, 0, 0, 14)
    assert GaitRules(3, True, 2).why_illegal(0, 0, 0, 14) is None


# -- the session: step by step is `walker simulate` (plain) -----------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([1.0, 0.9, 0.5]), st.integers(1, 3))
def test_step_by_step_draws_are_the_simulator_s(seed, p_switch, max_legs):
    from walker.commands import simulate_commands, toggle_draws
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams
    from walker.model import Walker
    from walker import physics

    g, params = default_geometry(), WalkerParams(p_switch=p_switch)
    rng = np.random.default_rng(seed)
    commands = [int(rng.integers(0, 1 << 14)) & int(rng.integers(0, 1 << 14)) for _ in range(12)]
    at_once = simulate_commands(commands, g, params, seed=seed)
    w = Walker(g, params, seed)
    for t, c in enumerate(commands):  # one command at a time, each with its own toggle_draws
        draws = np.asarray(toggle_draws(p_switch, [c], w.rng)[0], np.float64)
        physics.step_command_inplace(w.state, np.int64(c), draws, w.prm)
        assert np.array_equal(w.state, at_once[t + 1])


def _session(geometry=None, rules=None, p_switch=1.0, seed=0, **kw):
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams
    from gait_search.web.session import Session

    return Session(geometry or default_geometry(), WalkerParams(p_switch=p_switch), rules or GaitRules(), seed=seed,
                   **kw)


@pytest.mark.parametrize("p_switch", [1.0, 0.6])
def test_session_undo_redo_replays_like_simulate(p_switch, cli):
    from walker.commands import legs_mask, simulate_commands

    s = _session(p_switch=p_switch, seed=11)
    for legs in ([12], [3], [2], [14], [5]):
        assert s.command(legs) == (True, None)
    assert s.command([5]) == (False, "commanded last step")
    s.undo(), s.undo()
    assert s.redo()
    assert s.command([9]) == (True, None)
    commands = [legs_mask(l, 14) for l in ([12], [3], [2], [14], [9])]
    states = simulate_commands(commands, s.geometry, s.params, seed=11)
    assert np.array_equal(states[-1], s.state)
    # the export line replays it through the CLI
    line = s.export_line()
    argv = line.split()[1:] + ["--format", "json"]
    rc, out, err = cli(*argv)
    assert rc == 0, err
    assert json.loads(out)["x"] == states[:, 0].tolist()
    if p_switch < 1:
        assert "--seed 11" in line and "--p-switch 0.6" in line
    s.goto(0)
    assert s.steps == 0 and s.command([12]) == (True, None)
    assert np.array_equal(s.state, simulate_commands(commands[:1], s.geometry, s.params, seed=11)[1])


def test_mask_is_the_one_leg_mask_at_one_leg_and_completes_joint_commands():
    from walker.gait import GaitRules

    s = _session()
    s.command([12])
    legal = s.rules.legal_mask(s.gait_state(), s.previous_command, 14)
    assert [r is None for r in s.mask([])["legs"]] == list(legal)
    joint = _session(rules=GaitRules(3, True, 3))
    for legs in ([1, 2, 3], [4, 5, 6], [7, 8, 9]):
        assert joint.command(legs)[0]
    m = joint.mask([10, 11])  # 9 moving, 5 attached: releasing 10 and 11 leaves 3, a third release 2
    assert m["command"] is None
    assert m["legs"][11] is not None and m["legs"][11].startswith("would leave 2 attached")
    assert m["legs"][0] is None  # ... but attaching leg 1 may be added
    m = joint.mask([10])  # room for two more: 12 may be added, as attaching a moving leg then keeps 3
    assert m["legs"][11] is None and m["command"] is None


# -- the server (plain, loopback) -----------------------------------------------------------------------------

@pytest.fixture
def served():
    s = _session(p_switch=0.7, seed=2)
    srv = Served(s)
    yield srv
    srv.close()


def _raw(port, method, path, body=b"", headers=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    h = {"Host": f"127.0.0.1:{port}", **(headers or {})}
    c.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    for k, v in h.items():
        c.putheader(k, v)
    c.endheaders(body)
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, data


def test_server_refuses_bad_requests_and_survives_1000(served):
    port = served.port
    json_h = {"Content-Type": "application/json"}
    cases = [
        ("GET", "/../../etc/passwd", b"", {}),
        ("GET", "/assets/../../../etc/passwd", b"", {}),
        ("GET", "/assets/..%2F..%2Fgait_search%2Fweb%2Fapp.py", b"", {}),
        ("GET", "/assets/view.py", b"", {}),
        ("POST", "/api/command", b"x" * (200 * 1024), {**json_h, "Content-Length": str(200 * 1024)}),
        ("POST", "/api/command", b"{\"legs\": [1", {**json_h, "Content-Length": "11"}),
        ("POST", "/api/command", b"[1, 2]", {**json_h, "Content-Length": "6"}),
        ("POST", "/api/command", b"{\"legs\": [99]}", {**json_h, "Content-Length": "14"}),
        ("POST", "/api/command", b"{\"legs\": [1]}", {"Content-Type": "text/plain", "Content-Length": "13"}),
        ("GET", "/api/state", b"", {"Host": "evil.example:80"}),
        ("GET", "/", b"", {"Host": "127.0.0.1.evil.example"}),
        ("DELETE", "/api/state", b"", {}),
    ]
    for method, path, body, headers in cases:
        status, data = _raw(port, method, path, body, headers)
        assert 400 <= status < 500, (path, status, data)
        text = data.decode()
        assert text.endswith("\n") and text.count("\n") == 1 and len(text) > 5, (path, text)
    for i in range(1000):
        method, path, body, headers = cases[i % len(cases)]
        assert 400 <= _raw(port, method, path, body, headers)[0] < 500
    status, data = _raw(port, "GET", "/api/state")
    assert status == 200 and json.loads(data)["step"] == 0
    status, data = _raw(port, "POST", "/api/command", b'{"legs": [12]}', {**json_h, "Content-Length": "14"})
    assert status == 200 and json.loads(data)["ok"] is True


def test_cli_playground_prints_its_port_and_stops_on_ctrl_c(tmp_path):
    code = "import sys, gait_search.cli.web; from gait_search.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, "playground", "--max-legs", "2", "--p-switch", "0.9",
                             "--seed", "4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        line = proc.stdout.readline()
        assert line.startswith("walker playground: http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        status, data = _raw(port, "GET", "/api/state")
        state = json.loads(data)
        assert status == 200 and state["settings"]["rules"]["max_legs"] == 2 and state["settings"]["seed"] == 4
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "stopped" in out


def test_cli_playground_refuses_bad_options(cli):
    from conftest import assert_one_line_error

    assert "planner" in assert_one_line_error(*cli("playground", "--planner", "mctz"))
    assert "--max-legs" in assert_one_line_error(*cli("playground", "--max-legs", "15"))
    assert "--port" in assert_one_line_error(*cli("playground", "--port", "70000"))


# -- the page in a browser ------------------------------------------------------------------------------------

def _open(browser, srv):
    browser.get_log("browser")
    browser.get(srv.url)
    browser.execute_script("return window.walkerPlayground.ready")


def _assert_state_is_simulate(browser, session, commands):
    from walker.commands import simulate_commands
    from walker import layout

    states = simulate_commands(commands, session.geometry, session.params, seed=session.seed)
    s = browser.execute_script("return window.walkerPlayground.state()")
    assert s["step"] == len(commands)
    assert (s["x"], s["y"], s["theta"]) == tuple(float(v) for v in states[-1, :3])
    assert s["modes"] == [int(v) for v in layout.block(states[-1], layout.MODE, session.n)]


@pytest.mark.browser
@pytest.mark.parametrize("p_switch", [1.0, 0.5])
def test_click_three_legal_and_one_illegal(browser, p_switch, tmp_path):
    from walker.commands import legs_mask

    session = _session(p_switch=p_switch, seed=3, export_root=str(tmp_path))
    srv = Served(session)
    try:
        _open(browser, srv)
        commands = []
        for leg in (12, 3, 2):  # real clicks on the cirri, then on Step
            browser.find_element("id", f"cirrus-{leg}").click()
            assert browser.execute_script("return window.walkerPlayground.selection()") == [leg]
            browser.find_element("id", "step").click()
            browser.execute_script("return window.walkerPlayground.ready")
            _wait(lambda: browser.execute_script("return window.walkerPlayground.steps()") == len(commands) + 1)
            commands.append(legs_mask([leg], 14))
            _assert_state_is_simulate(browser, session, commands)
        # leg 2 was commanded last step: greyed, and a click on it is refused with the reason
        assert browser.execute_script("return window.walkerPlayground.reasons()[1]") == "commanded last step"
        assert "disabled" in browser.find_element("id", "cirrus-2").get_attribute("class")
        browser.find_element("id", "cirrus-2").click()
        _wait(lambda: "commanded last step" in browser.find_element("id", "status").text)
        assert browser.execute_script("return window.walkerPlayground.selection()") == []
        refused = browser.execute_script("return window.walkerPlayground.command([2])")
        assert refused == {"ok": False, "reason": "commanded last step"}
        _assert_state_is_simulate(browser, session, commands)
        if p_switch < 1:
            failed = [r.failed for r in session.history]
            assert any(failed), failed  # seed 3 at p_switch 0.5 fails some toggle
            assert "seed 3" in browser.find_element("id", "counter").text
        # undo, then the handle steps on
        assert browser.execute_script("return window.walkerPlayground.undo()") == {"ok": True}
        assert browser.execute_script("return window.walkerPlayground.command([7])") == {"ok": True, "reason": None}
        commands = commands[:2] + [legs_mask([7], 14)]
        _assert_state_is_simulate(browser, session, commands)
        assert console_errors(browser) == []
    finally:
        srv.close()


def _wait(condition, timeout=20):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


@pytest.mark.browser
def test_suggest_is_the_planner_s_own_choice(browser, tmp_path):
    from gait_search.domain import Problem
    from gait_search.registry import get
    from gait_search.web.suggest import StartedProblem

    session = _session(seed=0, export_root=str(tmp_path))
    srv = Served(session)
    try:
        _open(browser, srv)
        # from the start, the planner's own plan of the same problem, run here independently
        own = get("mcts").plan(Problem(session.geometry, session.params, session.rules, 20), None, 0)
        got = browser.execute_script("return window.walkerPlayground.suggest()")
        assert got["planner"] == "mcts"
        assert got["legs"] == [14 - int(own.commands[0]).bit_length() + 1]
        for legs in ([12], [3], [2]):
            browser.execute_script(f"return window.walkerPlayground.command({legs})")
        start = session.state.copy()
        own = get("mcts").plan(StartedProblem(session.geometry, session.params, session.rules, 20, start=start),
                               None, 0)
        got = browser.execute_script("return window.walkerPlayground.suggest()")
        assert got["legs"] == [14 - int(own.commands[0]).bit_length() + 1]
        # Auto walks on its own, and stops when asked
        browser.find_element("id", "auto").click()
        _wait(lambda: browser.execute_script("return window.walkerPlayground.steps()") >= 6, timeout=120)
        browser.find_element("id", "auto").click()
        assert console_errors(browser) == []
    finally:
        srv.close()


@pytest.mark.browser
@pytest.mark.parametrize("layout", ["ring", "grid"])
def test_export_round_trips_through_view(browser, layout, tmp_path, cli):
    from walker.gait import GaitRules
    from walker.params import WalkerParams
    from gait_search.web.session import Session
    from gait_search.web.view import write_view

    geometry, rules = (ring_geometry(), GaitRules()) if layout == "ring" else (grid_geometry(), GaitRules(3, True, 4))
    session = Session(geometry, WalkerParams(eta=80, p_switch=0.8), rules, seed=9, export_root=str(tmp_path))
    srv = Served(session)
    try:
        _open(browser, srv)
        chosen = [[1], [4], [7], [2]] if layout == "ring" else [[1, 2, 3], [10, 20], [], [5, 63]]
        for legs in chosen:
            assert browser.execute_script(f"return window.walkerPlayground.command({legs})")["ok"]
        if layout == "grid":
            save_screenshot(browser, "playground.png")
        records = [session.record(t) for t in range(session.steps + 1)]
        line = browser.execute_script("return window.walkerPlayground.exportLine()")
        assert line.startswith("walker simulate --legs ") and "--seed 9" in line
        folder = browser.execute_script("return window.walkerPlayground.exportResult()")
        assert console_errors(browser) == []
    finally:
        srv.close()
    rc, out, err = cli("analyze", folder)
    assert rc == 0, err
    page, _, _ = write_view([folder], tmp_path / "viewer.html")
    browser.get(page.resolve().as_uri())
    for k, rec in enumerate(records):
        browser.execute_script(f"window.walkerView.goto({k})")
        s = browser.execute_script("return window.walkerView.state()")
        assert (s["x"], s["y"], s["theta"], s["modes"], s["commanded"]) == \
            (rec["x"], rec["y"], rec["theta"], rec["modes"], rec["commanded"])
    assert console_errors(browser) == []
