"""numba's kernel cache is keyed by the kernel sources (walker.kernel_cache): an edit anywhere a kernel can
reach gives the next run freshly compiled kernels, with no manual cache clearing."""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

import pytest

from walker import kernel_cache
from conftest import run_python

ROOT = Path(kernel_cache.__file__).resolve().parent.parent


def _copy_packages(tmp_path: Path) -> Path:
    """A copy of walker/ and gait_search/ (sources only) under ``tmp_path/src``."""
    src = tmp_path / "src"
    for package in kernel_cache.PACKAGES:
        shutil.copytree(ROOT / package, src / package, ignore=shutil.ignore_patterns("__pycache__"))
    return src


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path.name} no longer holds {old!r} once: update this test"
    path.write_text(text.replace(old, new))


def _python(code: str, cache_root: Path, pythonpath: Path | None = None, **env):
    """Run ``code`` in a fresh interpreter whose numba cache root is ``cache_root``; its stdout lines."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_root), **env}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    done = run_python(code, env=env, cwd=pythonpath or ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


# -- what the digest covers ----------------------------------------------------------------------------------

def test_digest_is_independent_of_where_the_package_lies(tmp_path):
    assert kernel_cache.source_digest(_copy_packages(tmp_path)) == kernel_cache.source_digest()


def test_digest_follows_every_source_a_kernel_can_reach_and_only_those(tmp_path):
    src = _copy_packages(tmp_path)
    modules = kernel_cache.kernel_modules(src)
    assert {"walker.physics", "walker.rules", "gait_search.domain", "walker"} <= set(modules)
    assert "walker.params" in modules  # no numba in it, but its constants reach the kernels through imports
    assert not any(m.startswith("gait_search.cli") for m in modules)
    before = kernel_cache.source_digest(src)

    cli = src / "gait_search" / "cli" / "__init__.py"
    cli.write_text(cli.read_text() + "\n# an edit outside the kernels' reach\n")
    assert kernel_cache.source_digest(src) == before

    params = src / "walker" / "params.py"
    params.write_text(params.read_text() + "\nSOME_CONSTANT = 1.0\n")
    after_params = kernel_cache.source_digest(src)
    assert after_params != before

    physics = src / "walker" / "physics.py"
    physics.write_text(physics.read_text() + "\n# any edit, even a comment\n")
    assert kernel_cache.source_digest(src) not in (before, after_params)


def test_relative_and_parenthesised_imports_are_followed(tmp_path):
    pkg = tmp_path / "walker"
    (pkg / "sub").mkdir(parents=True)
    (tmp_path / "gait_search").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "kernels.py").write_text("from numba import njit\nfrom ..consts import (\n    A,\n    B)\n"
                                             "from . import helpers\n")
    (pkg / "sub" / "helpers.py").write_text("import walker.deep as deep\n")
    (pkg / "consts.py").write_text("A = B = 1\n")
    (pkg / "deep.py").write_text("X = 2\n")
    (pkg / "unrelated.py").write_text("Y = 3\n")
    assert set(kernel_cache.kernel_modules(tmp_path)) == {"walker", "walker.sub", "walker.sub.kernels",
                                                          "walker.sub.helpers", "walker.consts", "walker.deep"}


# -- where the folder is -------------------------------------------------------------------------------------

SHOW = ("import os, walker; from walker import kernel_cache as k\n"
        "print(k.cache_dir()); print(os.environ['NUMBA_CACHE_DIR']); print(k.source_digest())")


def test_a_user_numba_cache_dir_is_the_root_and_children_keep_it(tmp_path):
    folder, variable, digest = _python(SHOW, tmp_path)
    assert Path(folder) == Path(variable) == tmp_path / f"walker-{digest}"
    assert Path(folder).is_dir()
    # a child process inherits the variable pointing at the digest folder: it must not nest another one
    assert _python(SHOW, Path(folder)) == [folder, folder, digest]


def test_numba_imported_first_is_configured_without_touching_the_environment(tmp_path):
    code = ("import os, numba, walker; print(numba.config.CACHE_DIR); print(os.environ['NUMBA_CACHE_DIR']); "
            "print(walker.kernel_cache.source_digest())")
    folder, variable, digest = _python(code, tmp_path)
    assert Path(folder) == tmp_path / f"walker-{digest}"
    assert variable == str(tmp_path)  # numba had read it already; changing it would make numba reload its config


def test_the_default_root_is_the_user_cache_folder(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    done = run_python("import walker.kernel_cache as k; print(k.cache_dir())",
                      env={**env, "XDG_CACHE_HOME": str(tmp_path), "HOME": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    if sys.platform.startswith("linux"):
        assert Path(done.stdout.strip()).parent == tmp_path / "walker" / "numba"


def test_old_digest_folders_are_pruned_but_recent_and_foreign_ones_kept(tmp_path):
    hour_ago = time.time() - 2 * kernel_cache.IDLE_SECONDS
    old = [tmp_path / f"walker-{i:016x}" for i in range(6)]
    for age, folder in enumerate(old):
        folder.mkdir()
        os.utime(folder, (hour_ago - age, hour_ago - age))  # old[0] is the most recently used
    recent = tmp_path / f"walker-{99:016x}"
    recent.mkdir()  # used just now, by another run of other sources: kept whatever its rank
    foreign = tmp_path / "numba_cache_of_another_package"
    foreign.mkdir()
    os.utime(foreign, (0, 0))
    folder, _, _ = _python(SHOW, tmp_path)  # a new digest folder: the siblings are pruned
    kept = {p.name for p in tmp_path.iterdir()}
    assert kept == {Path(folder).name, recent.name, foreign.name, *(p.name for p in old[:kernel_cache.KEEP - 2])}


def test_compile_notice_only_while_the_cache_of_these_sources_is_empty(tmp_path):
    code = ("import sys; from walker import kernel_cache as k; from gait_search.cli.progress import compile_notice\n"
            "print(k.is_warm(), compile_notice())\n"
            "(k.cache_dir() / 'walker_0123').mkdir()\n"
            "(k.cache_dir() / 'walker_0123' / 'physics.step_inplace-142.py311.nbi').write_bytes(b'')  # as numba's\n"
            "print(k.is_warm(), compile_notice())\n")
    done = run_python(code, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True", "True", "False"]
    assert done.stderr.count("compiling the simulation kernels") == 1 and done.stderr.count("\n") == 1


def test_the_compile_estimate_is_the_same_commands_last_compile(tmp_path):
    code = ("import os, time; from walker import kernel_cache as k\n"
            "root = k.cache_root(); old = root / (k.PREFIX + '0' * k.DIGEST_LENGTH); old.mkdir(parents=True)\n"
            "print(k.compile_estimate('mcts'))  # nothing recorded: the default\n"
            "(old / k.COMPILE_SECONDS_FILE).write_text('41.7\\n')  # an old record, of no command\n"
            "os.utime(old / k.COMPILE_SECONDS_FILE, (1, 1))\n"
            "print(k.compile_estimate('mcts'))\n"
            "k.cache_dir().mkdir(parents=True, exist_ok=True); k.announce_compiles(print, key='greedy')\n"
            "k._notice['seconds'] = 14.46; k._record_compile_seconds()\n"
            "k.announce_compiles(print, key='mcts'); k._notice['seconds'] = 40.0; k._record_compile_seconds()\n"
            "k.announce_compiles(print, key='greedy'); k._notice['seconds'] = 3.0; k._record_compile_seconds()\n"
            "print(k.compile_estimate('greedy'), k.compile_estimate('mcts'), k.compile_estimate('render'))\n"
            "print(sorted(os.listdir(k.cache_dir())))\n")
    lines = _python(code, tmp_path)
    assert lines[:2] == [str(kernel_cache.DEFAULT_COMPILE_SECONDS), "42"]
    # each command its own (a compile under 5 s is not recorded), another the newest record's longest
    assert lines[2].split() == ["14", "40", "40"]
    assert lines[3] == repr([kernel_cache.COMPILE_SECONDS_FILE])  # no temporary file left beside it


# -- the proof: an edited helper changes its callers' results, an unedited rerun loads from the cache ---------

RUN = ("import numpy as np, walker\n"
       "from walker import kernel_cache\n"
       "from gait_search.domain import Problem, domain_committed\n"
       "assert walker.__file__.startswith({src!r}), walker.__file__  # the copy runs, not the checkout\n"
       "warm = kernel_cache.is_warm()\n"
       "p = Problem.make(10)\n"
       "s = p.initial_state()\n"
       "print(warm, repr(float(domain_committed(s, p.kernel_params(), 2))))\n")


@pytest.mark.slow
def test_an_edited_physics_helper_reaches_its_callers_in_other_modules_with_no_cache_clearing(tmp_path):
    src = _copy_packages(tmp_path)
    cache = tmp_path / "cache"
    code = RUN.format(src=str(src))

    def run():
        lines = _python(code, cache, src, NUMBA_DEBUG_CACHE="1")
        warm, gain = lines[-1].split()
        return warm == "True", float(gain), "\n".join(lines[:-1])

    warm, gain, log = run()  # a cold cache: compiles gait_search/domain.py's kernel, inlining physics, and saves it
    assert not warm and "data saved" in log
    warm, again, log = run()  # unedited: loaded, not compiled
    assert warm and again == gain
    assert "data loaded" in log and "data saved" not in log

    # the helper lives in walker/physics.py; its caller domain_committed in gait_search/domain.py is unedited
    _edit(src / "walker" / "physics.py", "    s[CX] = cx\n", "    s[CX] = cx + 0.25\n")
    warm, edited, log = run()
    assert not warm and "data saved" in log  # a new digest: compiled afresh
    assert edited == pytest.approx(gain + 2 * 0.25)  # two committed steps, each 0.25 further
    assert len([p for p in cache.iterdir() if p.name.startswith(kernel_cache.PREFIX)]) == 2


# -- two processes on one cache ------------------------------------------------------------------------------

def test_a_process_waits_while_another_holds_the_cache_and_says_so(tmp_path):
    """While another process holds the digest folder's compile lock, a command neither loads nor
    compiles a kernel: it says it waits, in one line, and goes on when the lock is free."""
    import subprocess

    from filelock import FileLock

    from faultkit import WALKER

    root = tmp_path / "cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(root)}
    folder = root / (kernel_cache.PREFIX + kernel_cache.source_digest())
    folder.mkdir(parents=True)
    lock = FileLock(str(folder / kernel_cache.COMPILE_LOCK_FILE))
    lock.acquire()
    err = tmp_path / "stderr.txt"
    with open(err, "w") as stderr:
        child = subprocess.Popen([*WALKER, "simulate", "--legs", "1,2"], cwd=tmp_path, env=env,
                                 stdout=subprocess.PIPE, stderr=stderr, text=True)
    try:
        deadline = time.monotonic() + 60
        while "waiting for another walker process" not in err.read_text() and time.monotonic() < deadline:
            assert child.poll() is None, err.read_text()
            time.sleep(0.1)
        time.sleep(1.0)
        assert child.poll() is None  # still waiting: it did not load or compile past the lock
        assert err.read_text() == "walker: waiting for another walker process to finish compiling into the " \
                                  "kernel cache...\n"
    finally:
        lock.release()
    out, _ = child.communicate(timeout=300)
    assert child.returncode == 0, err.read_text()
    assert "distance_x" in out or out.strip()


SAVE_SLOWLY = """
import sys, time
import numpy as np
from walker.rules import popcount
if sys.argv[1] == "slowly":  # numba's save: read the index, pick a data file, write the index; widen the gap
    from numba.core import caching
    save_index = caching.IndexDataCacheFile._save_index
    def slow(self, overloads):
        open(sys.argv[3], "w").close()  # the index is read, the data file is picked
        time.sleep(3)
        save_index(self, overloads)
    caching.IndexDataCacheFile._save_index = slow
print(popcount(getattr(np, sys.argv[2])(7)))
"""
LOAD_BOTH = """
import numpy as np
from walker.rules import popcount
print(popcount(np.int64(7)), popcount(np.int32(7)), sum(popcount.stats.cache_misses.values()),
      sum(popcount.stats.cache_hits.values()))
"""


@pytest.mark.slow
def test_two_processes_compiling_one_kernel_at_once_both_reach_the_cache(tmp_path):
    """numba's race (its issues 4807 and 10128), made certain: one process saves a signature of a
    kernel slowly, another compiles a second signature meanwhile. Without the cache lock the second
    process writes the index in the gap and the first overwrites it (one signature is lost; with
    other timing, an index entry points at the other signature's code). With it, the second waits,
    and a third process loads both signatures from the cache and compiles nothing."""
    import subprocess

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    marker = tmp_path / "index_read"
    first = subprocess.Popen([sys.executable, "-c", SAVE_SLOWLY, "slowly", "int64", str(marker)], env=env,
                             cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert first.poll() is None and time.monotonic() < deadline, first.communicate()
        time.sleep(0.05)
    second = subprocess.run([sys.executable, "-c", SAVE_SLOWLY, "now", "int32"], env=env, cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, (err, second.stderr)
    assert out.strip() == second.stdout.strip() == "3"
    assert _python(LOAD_BOTH, tmp_path / "cache") == ["3 3 0 2"]


THREADS_LOAD_AT_ONCE = """
import threading
import numpy as np
from filelock import FileLock
from walker import kernel_cache
from walker.rules import popcount
types = [np.int64, np.int32, np.int16, np.uint8]
threads = [threading.Thread(target=popcount, args=(t(7),)) for t in types]
for t in threads:
    t.start()
for t in threads:
    t.join()
free = FileLock(str(kernel_cache.cache_dir() / kernel_cache.COMPILE_LOCK_FILE))
free.acquire(timeout=0)  # another holder (a new descriptor) gets it: nothing of this process holds it
print(len(popcount.overloads), kernel_cache._cache_lock["depth"])
"""


def test_threads_compiling_at_once_release_the_cache_lock(tmp_path):
    assert _python(THREADS_LOAD_AT_ONCE, tmp_path / "cache") == ["4 0"]


FIRST_LOAD = """
import sys
import numpy as np
from walker import kernel_cache
if sys.argv[1] == "skip":
    kernel_cache.skip_scipy_blas()
from walker.rules import popcount
popcount(np.int64(7))
print("scipy.linalg" in sys.modules, kernel_cache.SCIPY_BLAS in sys.modules)
import scipy.linalg.cython_blas  # put back: what needs it later finds it
print(sys.modules[kernel_cache.SCIPY_BLAS] is not None)
"""


def test_the_first_kernel_load_can_go_without_scipys_blas(tmp_path):
    """numba imports SciPy's BLAS at its first kernel load where SciPy is installed (a test extra);
    ``skip_scipy_blas`` (the walker command's) keeps that load from importing it, and only that load."""
    import subprocess

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def first_load(mode):
        done = subprocess.run([sys.executable, "-c", FIRST_LOAD, mode], env=env, cwd=tmp_path, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        return done.stdout.split()

    assert first_load("plain") == ["True", "True", "True"]
    assert first_load("skip") == ["False", "False", "True"]


@pytest.mark.slow
def test_every_module_that_defines_kernels_has_numba_watched():
    """The cache lock is in place in any process that loads a kernel: importing any module that
    defines kernels, alone, registers the listeners (and ``import walker`` alone does not: test_env)."""
    import re
    import subprocess

    modules = sorted(path.relative_to(ROOT).with_suffix("").as_posix().replace("/", ".")
                     for package in kernel_cache.PACKAGES for path in (ROOT / package).rglob("*.py")
                     if re.search(r"^(from numba import|import numba)", path.read_text(), re.M))
    assert len(modules) >= 15, modules
    check = "import importlib, sys; importlib.import_module(sys.argv[1]); from walker import kernel_cache; " \
            "print(kernel_cache._notice['watching'])"
    children = {m: subprocess.Popen([sys.executable, "-c", check, m], cwd=ROOT, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for m in modules}
    unwatched = []
    for module, child in children.items():
        out, err = child.communicate(timeout=300)
        assert child.returncode == 0, (module, err)
        if out.strip() != "True":
            unwatched.append(module)
    assert unwatched == []


FORK_AFTER_A_LOAD = """
import multiprocessing
import numpy as np
from walker.rules import popcount
popcount(np.int64(7))  # the lock was taken and released here: the child inherits the released lock object
def child():
    print(popcount(np.int32(7)), flush=True)  # a new signature: a compile in the child, under its own lock
p = multiprocessing.get_context("fork").Process(target=child)
p.start(); p.join()
print(p.exitcode)
"""


def test_a_forked_child_takes_the_cache_lock_afresh(tmp_path):
    """A sweep's pool forks after its parent loaded kernels: the child's first load must not reuse the
    parent's lock object (filelock refuses one inherited across a fork)."""
    assert _python(FORK_AFTER_A_LOAD, tmp_path / "cache") == ["3", "0"]


BEAM_RUN = """
from gait_search.beam import beam_search
from gait_search.domain import Problem
from walker.gait import GaitRules
print(beam_search(Problem.make(5, rules=GaitRules(max_legs=14)), 10, 0).distance_x)
"""


@pytest.mark.slow
def test_a_beam_compiled_against_cached_parallel_children_runs_from_the_cache(tmp_path):
    # numba #8578: a kernel compiled against an already cached parallel callee (score_children's
    # prange) is cached without the step that starts numba's threads, and its next run from the cache
    # segfaulted (rc -11) until the beam started them itself (children.launch_threads)
    from test_joint import SAMPLED_CHILDREN_RUN

    _python(SAMPLED_CHILDREN_RUN, tmp_path)  # the parallel callee cached alone
    compiled, loaded = (_python(BEAM_RUN, tmp_path) for _ in range(2))  # the beam compiled against it, then loaded
    assert compiled == loaded
