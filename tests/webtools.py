"""Helpers of the browser pages' tests (tests/test_view.py, tests/test_playground.py): layouts, seeded
results written by the project's own writer, a headless chromium, an in-thread playground server."""

from __future__ import annotations

import os
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

INSTALL_HINT = "install: apt-get install chromium chromium-driver"
DOCS = Path(__file__).resolve().parent.parent / "docs"


def ring_geometry(n: int = 9):
    """A ring-like layout of ``n`` cirri (an ellipse of larson14's size)."""
    from walker.geometry import Geometry, parse_geometry

    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    xy = np.column_stack([200 + 180 * np.cos(ang), 60 + 90 * np.sin(ang)])
    text = "".join(f"{{ r{i + 1} [{x!r}, {y!r}] }}\n" for i, (x, y) in enumerate(xy.tolist()))
    return parse_geometry(text, "ring9", "ring9")


def grid_geometry():
    """The 7 x 9 = 63-cirrus grid."""
    from walker.geometry import grid_geometry as factory

    return factory()


def legal_commands(geometry, rules, steps: int, seed: int, params=None) -> list[int]:
    """A seeded random legal gait (bitmasks), stepped through the playground's session."""
    from walker.commands import command_legs
    from walker.params import WalkerParams
    from gait_search.web.session import Session

    s = Session(geometry, params or WalkerParams(), rules, seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        options = rules.legal_commands(s.gait_state(), s.previous_command, geometry.n_cirri)
        c = int(options[rng.integers(len(options))])
        ok, reason = s.command(command_legs(c, geometry.n_cirri))
        assert ok, reason
    return s.commands


def write_result(folder, geometry, rules, params=None, steps: int = 30, seed: int = 0, planner: str = "random"):
    """A result folder of a seeded legal gait, written by the planners' writer."""
    from walker.params import WalkerParams
    from gait_search.domain import Problem
    from gait_search.plan import execute
    from gait_search.results import write_plan

    params = params or WalkerParams()
    commands = legal_commands(geometry, rules, steps, seed, params)
    plan = execute(Problem(geometry, params, rules, len(commands)), planner, {}, commands, seed, 0.0)
    write_plan(plan, folder, animation=False)
    return Path(folder)


def read_coordinates(folder) -> list[dict]:
    import csv

    with open(Path(folder) / "coordinates.csv", newline="") as f:
        return list(csv.DictReader(f))


def browser_paths() -> tuple[str, str]:
    chromium = next(filter(None, map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))), None)
    driver = shutil.which("chromedriver") or next(
        (p for p in ("/usr/lib/chromium/chromedriver", "/usr/bin/chromedriver") if Path(p).is_file()), None)
    if chromium is None or driver is None:
        pytest.skip(INSTALL_HINT)
    return chromium, driver


def make_browser(size=(1400, 1000)):
    chromium, driver_path = browser_paths()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                "--disable-extensions", "--disable-background-networking", "--disable-component-update",
                f"--window-size={size[0]},{size[1]}", "--force-device-scale-factor=1",
                # every host but this machine is unreachable: a page that fetched anything remote would log an error
                "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
    driver.set_page_load_timeout(120)
    driver.set_script_timeout(600)  # Suggest may compile the planner's kernels on its first call
    return driver


def console_errors(driver) -> list[dict]:
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]


def artifact_dir() -> Path:
    """Where the browser tests keep their screenshots (``WALKER_TEST_ARTIFACTS``, default
    outputs/test-artifacts, which git ignores)."""
    path = Path(os.environ.get("WALKER_TEST_ARTIFACTS", Path(__file__).resolve().parent.parent / "outputs"
                                / "test-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


UPDATE_DOCS_PICTURES = "WALKER_UPDATE_DOCS_PICTURES"  # set to 1: the screenshots replace docs/NAME


def save_screenshot(driver, name: str) -> Path:
    """A screenshot kept as a test artifact; copied to docs/NAME (the README's picture) only when
    ``$WALKER_UPDATE_DOCS_PICTURES`` is 1, so that a test run leaves the checkout as it was."""
    path = artifact_dir() / name
    assert driver.save_screenshot(str(path)), path
    if os.environ.get(UPDATE_DOCS_PICTURES) == "1":
        shutil.copyfile(path, DOCS / name)
    return path


class Served:
    """A playground server of ``session`` on a free loopback port, in a thread."""

    def __init__(self, session):
        from gait_search.web.app import bind, create_app, server

        self.session = session
        sock = bind(0)
        self.port = sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}/"
        self.server = server(create_app(session))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [sock]}, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            assert time.monotonic() < deadline, "the playground server did not start"
            time.sleep(0.02)

    def close(self) -> None:
        self.server.should_exit = True
        self.thread.join(10)
