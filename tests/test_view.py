"""``walker view``: the packed data, the page's bounds, the command's errors, and the page itself in a real
browser (marked ``browser``; skipped with the install line where no chromium is found)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import assert_one_line_error
from webtools import (grid_geometry, legal_commands, read_coordinates, ring_geometry, save_screenshot,
                      write_result, console_errors)

import gait_search.cli.web  # noqa: F401  (registers `walker view` and `walker playground`)


# -- packing (plain tests) ----------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(st.integers(3, 63), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_bits_round_trip(n, rows, seed):
    from gait_search.web.pack import pack_bits, unpack_bits

    bits = np.random.default_rng(seed).integers(0, 2, (rows, n)).astype(np.uint8)
    assert np.array_equal(unpack_bits(pack_bits(bits), n), bits)


def test_floats_are_exact_and_commands_are_leg_order():
    from gait_search.web.pack import b64_float64, command_rows, unpack_float64
    from walker.commands import legs_mask

    v = np.random.default_rng(1).normal(size=1000) * 1e3
    assert np.array_equal(unpack_float64(b64_float64(v)), v)
    rows = command_rows([legs_mask([1, 63], 63), 0, legs_mask([2], 63)], 63)
    assert rows[0, 0] == 1 and rows[0, 62] == 1 and rows[0].sum() == 2 and rows[1].sum() == 0 and rows[2, 1] == 1


def _long_states(geometry, rules, steps, seed=0, params=None):
    from walker.commands import simulate_commands

    rng = np.random.default_rng(seed)
    g, prev, n, commands = 0, 0, geometry.n_cirri, []
    for _ in range(steps):  # p_switch = 1, rule commanded: the modes are the toggles of the commands
        mask = rules.legal_mask(g, prev, n)
        legal = [i for i in range(n) if mask[i]]
        c = 1 << (n - 1 - legal[rng.integers(len(legal))])
        commands.append(c)
        g ^= c
        prev = c
    return commands, simulate_commands(commands, geometry, params)


def test_page_of_100000_steps_of_63_cirri_is_under_20_mb():
    from walker.gait import GaitRules
    from walker.params import WalkerParams
    from gait_search.web.pack import payload_bytes, states_payload
    from gait_search.web.view import MAX_PAGE_BYTES, view_html

    geometry = grid_geometry()
    commands, states = _long_states(geometry, GaitRules(), 100_000, params=WalkerParams(eta=80))
    assert np.isfinite(states).all()
    payload = states_payload(states, geometry, commands, label="long", title="long", planner="random")
    del states
    page = view_html([payload])
    assert payload_bytes(payload) < 8 * 2**20
    assert len(page.encode()) < MAX_PAGE_BYTES == 20 * 2**20


# -- the command (plain tests) ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Seeded results: one leg per step and joint, on the default, a ring-like 9-cirrus and the 63-cirrus grid."""
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams

    root = tmp_path_factory.mktemp("results")
    return {
        "one": write_result(root / "one", default_geometry(), GaitRules(), steps=40, seed=3),
        "joint": write_result(root / "joint", default_geometry(), GaitRules(3, True, 3), WalkerParams(p_switch=0.8),
                              steps=40, seed=4),
        "ring": write_result(root / "ring", ring_geometry(), GaitRules(), steps=30, seed=5),
        "grid": write_result(root / "grid", grid_geometry(), GaitRules(3, True, 6), WalkerParams(eta=80), steps=25,
                             seed=6),
    }


def test_view_writes_one_page_beside_the_result(cli, results):
    rc, out, err = cli("view", results["one"])
    assert rc == 0, err
    page = results["one"] / "viewer.html"
    assert page.is_file() and str(page) in out
    text = page.read_text()
    assert "walker-data" in text and "<script src" not in text and "http" not in text.split("walker-data")[1][:2000]


def test_view_refuses_bad_input_with_one_line(cli, results, tmp_path):
    line = assert_one_line_error(*cli("view", tmp_path / "nothing"))
    assert "nothing" in line
    line = assert_one_line_error(*cli("view", results["one"], "--out", tmp_path / "page.txt"))
    assert ".html" in line
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "result.json").write_text("{")
    assert "not valid JSON" in assert_one_line_error(*cli("view", bad, "--out", tmp_path / "x.html"))
    assert not (tmp_path / "x.html").exists()


# -- the page in a browser ------------------------------------------------------------------------------

def _open(browser, page):
    browser.get_log("browser")
    browser.get(page.resolve().as_uri())
    return browser.execute_script("return window.walkerView.steps()")


def _check_against_csv(browser, folder, index=0, ks=None):
    from walker.gait import decode
    from gait_search.results import replay_result
    from walker import layout

    rows = read_coordinates(folder)
    _, geometry, _, states = replay_result(folder)
    n = geometry.n_cirri
    for k in ks or range(len(rows)):
        assert browser.execute_script(f"return window.walkerView.goto({k})") == k
        s = browser.execute_script(f"return window.walkerView.state({index})")
        row = rows[k]
        assert s["step"] == k
        assert (s["x"], s["y"], s["theta"]) == (float(row["x"]), float(row["y"]), float(row["theta"]))
        assert s["modes"] == decode(int(row["gait_state"]), n)
        last = row["command_into_row"]
        assert s["commanded"] == ([] if last == "0" else [int(v) for v in last.split("+")])
        drawn = browser.execute_script(f"return window.walkerView.cirri({index})")
        bases = np.column_stack([layout.block(states[k], layout.BASE_X, n), layout.block(states[k], layout.BASE_Y, n)])
        tips = np.column_stack([layout.block(states[k], layout.TIP_X, n), layout.block(states[k], layout.TIP_Y, n)])
        assert np.abs(np.array(drawn["bases"]) - bases).max() < 1e-9
        assert np.abs(np.array(drawn["tips"]) - tips).max() < 1e-9


@pytest.mark.browser
def test_command_rings_leave_the_cirrus_names_readable(browser, results, tmp_path):
    from gait_search.web.view import write_view

    page, _, _ = write_view([results["joint"]], tmp_path / "viewer.html")
    T = _open(browser, page)
    overlaps, ringed = browser.execute_script("""
        const T = arguments[0]; let overlaps = [], ringed = 0;
        for (let k = 1; k <= T; k++) {
          window.walkerView.goto(k);
          const rings = document.querySelectorAll('svg.cell circle[stroke-width="1.8"]');
          const labels = document.querySelectorAll('svg.cell text.label');
          rings.forEach((ring, i) => {
            if (ring.getAttribute('visibility') !== 'visible') return;
            ringed++;
            const a = ring.getBoundingClientRect(), b = labels[i].getBoundingClientRect();
            const cx = (a.left + a.right) / 2, cy = (a.top + a.bottom) / 2, r = (a.right - a.left) / 2;
            const nx = Math.max(b.left, Math.min(cx, b.right)), ny = Math.max(b.top, Math.min(cy, b.bottom));
            if (Math.hypot(nx - cx, ny - cy) < r) overlaps.push([k, i + 1]);  // the name's box meets the ring's disc
          });
        }
        return [overlaps, ringed];""", T)
    assert ringed > 0
    assert overlaps == []


@pytest.mark.browser
@pytest.mark.parametrize("which", ["one", "joint", "ring", "grid"])
def test_page_state_equals_coordinates_csv(browser, results, which, tmp_path):
    from gait_search.web.view import write_view

    page, _, _ = write_view([results[which]], tmp_path / "viewer.html")
    T = _open(browser, page)
    assert T == len(read_coordinates(results[which])) - 1
    _check_against_csv(browser, results[which])
    assert console_errors(browser) == []


@pytest.mark.browser
def test_keyboard_slider_and_gait_diagram_click(browser, results, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    from gait_search.web.view import write_view

    page, _, _ = write_view([results["one"]], tmp_path / "viewer.html")
    T = _open(browser, page)
    body = browser.find_element("tag name", "body")
    step = lambda: browser.execute_script("return window.walkerView.state().step")  # noqa: E731
    body.send_keys(Keys.ARROW_RIGHT, Keys.ARROW_RIGHT, Keys.ARROW_RIGHT)
    assert step() == 3
    body.send_keys(Keys.ARROW_LEFT)
    assert step() == 2
    body.send_keys(Keys.SHIFT, Keys.ARROW_RIGHT)
    assert step() == 12
    body.send_keys(Keys.END)
    assert step() == T
    body.send_keys(Keys.HOME)
    assert step() == 0
    # the slider drives the page
    slider = browser.find_element("id", "slider")
    slider.click()
    assert step() == int(slider.get_attribute("value")) and 0 < step() < T
    # a click on the gait diagram jumps to the step under it
    canvas = browser.find_element("css selector", ".gait canvas.overview")
    width = canvas.size["width"]
    ActionChains(browser).move_to_element_with_offset(canvas, -20, 0).click().perform()  # offsets from its centre
    k = step()
    gutter, plot = browser.execute_script(
        "const g = document.querySelector('.gait canvas.overview'); return [46, g.width - 46 - 4]")
    expected = int((width / 2 - 20 - gutter) / (plot / (T + 1)))
    assert abs(k - expected) <= 1, (k, expected)
    # play runs on by itself, pause stops it
    browser.execute_script("window.walkerView.goto(0); window.walkerView.play()")
    time.sleep(0.6)
    browser.execute_script("window.walkerView.pause()")
    assert step() > 0
    # hover on a cirrus: name, leg, mode and its time in it
    browser.execute_script("window.walkerView.goto(10)")
    ActionChains(browser).move_to_element(browser.find_element("id", "r0-cirrus-3")).perform()
    tip = browser.find_element("css selector", ".tooltip")
    assert tip.is_displayed()
    assert tip.text.startswith("c (leg 3): ") and ("attached for" in tip.text or "moving for" in tip.text)
    assert "so far attached" in tip.text
    assert console_errors(browser) == []


@pytest.mark.browser
def test_side_by_side_on_one_slider(browser, results, tmp_path):
    from gait_search.web.view import write_view

    page, _, _ = write_view([results["one"], results["joint"], results["grid"]], tmp_path / "viewer.html")
    T = _open(browser, page)
    assert T == 40 and browser.execute_script("return window.walkerView.results()") == 3
    _check_against_csv(browser, results["joint"], index=1, ks=[0, 1, 17, 40])
    browser.execute_script("window.walkerView.goto(33)")
    assert browser.execute_script("return window.walkerView.state(2).step") == 25  # the shorter run stays at its end
    page, _, _ = write_view([results["one"], results["joint"]], tmp_path / "two.html")  # the README's picture
    _open(browser, page)
    browser.execute_script("window.walkerView.goto(12)")
    save_screenshot(browser, "viewer.png")
    assert console_errors(browser) == []


@pytest.mark.browser
def test_100000_steps_stay_responsive(browser, tmp_path):
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from gait_search.web.pack import states_payload
    from gait_search.web.view import view_html

    geometry = default_geometry()
    commands, states = _long_states(geometry, GaitRules(), 100_000, seed=2)
    page = tmp_path / "long.html"
    page.write_text(view_html([states_payload(states, geometry, commands, label="long", title="long",
                                               planner="random")]))
    t0 = time.perf_counter()
    assert _open(browser, page) == 100_000
    load = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k in range(0, 100_001, 5_000):
        s = browser.execute_script(f"window.walkerView.goto({k}); return window.walkerView.state()")
        assert s["x"] == states[k, 0]
    per_goto = (time.perf_counter() - t0) / 21
    assert load < 30 and per_goto < 0.5, (load, per_goto)
    assert console_errors(browser) == []
