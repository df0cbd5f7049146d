"""Shared helpers for the core tests: golden data under tests/data/ and a CLI runner."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

# One numba cache root per xdist worker, set before anything imports walker (which points numba at it).
# A shared one is safe (walker.kernel_cache locks it around every load and compile: two workers once
# crossed each other's entries of one kernel, a segfault, before that lock), but a worker would then
# wait for another's compile in the middle of a timed fault test. The commands a worker runs inherit it.
if os.environ.get("PYTEST_XDIST_WORKER") and \
        f"pytest-{os.environ['PYTEST_XDIST_WORKER']}" not in os.environ.get("NUMBA_CACHE_DIR", ""):  # (not twice)
    _ROOT = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "walker", "numba")
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(_ROOT, f"pytest-{os.environ['PYTEST_XDIST_WORKER']}")

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
PARAM_NAMES = ("eta", "spring_constant", "cirrus_force", "detachment_length")


def load_cases() -> list[dict]:
    return json.loads((DATA / "larson_v5a_cases.json").read_text())


def load_noisy_stats() -> dict:
    return json.loads((DATA / "larson_v4_stats.json").read_text())


def angle_diff(a, b) -> np.ndarray:
    """|a - b| modulo 2*pi, folded into [0, pi]."""
    d = np.mod(np.asarray(a, dtype=float) - np.asarray(b, dtype=float), 2 * math.pi)
    return np.minimum(d, 2 * math.pi - d)


def geometry_text(names, bases) -> str:
    return "".join(f"{{ {n} [{float(x)!r}, {float(y)!r}] }}\n" for n, (x, y) in zip(names, np.asarray(bases).tolist()))


@pytest.fixture(scope="module")
def browser():
    """A headless chromium per test module (:func:`webtools.make_browser`: skipped, with the install line, where
    no chromium is found)."""
    from webtools import make_browser

    driver = make_browser()
    yield driver
    driver.quit()


@pytest.fixture
def cli(capsys):
    """``cli(*argv)`` runs ``gait_search.cli.main(argv)`` and returns ``(rc, stdout, stderr)``.

    The once-per-process compile notice is switched off here: which in-process test compiles first
    depends on the order the workers take them, and the notice is tested in fresh processes
    (test_kernel_cache)."""
    from walker import kernel_cache

    from gait_search.cli import main

    kernel_cache.mark_announced()

    def run(*argv):
        capsys.readouterr()  # drop anything printed before
        rc = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def assert_one_line_error(rc: int, out: str, err: str) -> str:
    """Exit status 2, nothing on stdout, exactly one line on stderr (no traceback); returns the line."""
    assert rc == 2, (rc, out, err)
    assert out == "", out
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert "Traceback" not in err
    line = err.rstrip("\n")
    assert line.startswith("walker: error: ") and len(line) > len("walker: error: "), line
    return line


def run_python(code: str, timeout: float = 300, **kwargs):
    """Run ``code`` in a fresh interpreter (no import of this test session leaks in): the CompletedProcess."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, **kwargs)
