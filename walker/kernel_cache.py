"""numba's on-disk kernel cache, in a folder named by a digest of the kernel sources, so no kernel goes stale.

numba checks a cached kernel against its own source file only. A kernel inlines the helpers it calls
from other modules and freezes the global constants it reads, so after an edit to ``walker/physics.py``
the cached beam, MCTS and env kernels would keep the old physics without a word (numba documents this
limitation). Here the whole cache folder is chosen by a digest of every source a kernel can reach:
an edit to any of them gives a new, empty folder, and the next run compiles afresh.

What the digest covers: the modules of ``walker`` and ``gait_search`` that import numba, and every
module of the two packages that those import, transitively (a constant or helper can only reach a
kernel through an import), with the ``__init__`` of each package on the way. Imports are read from
the source text, inside functions too, which can only make the set larger. The rest (the CLI,
rendering, the analysis) can change without a recompile. Reading and hashing them takes about 5 ms.
(``gait_search`` is named here only to read its files: the cache folder is one per process, so it
must cover both packages' kernels; nothing of ``gait_search`` is imported.)

Where the folder is: ``<root>/walker-<16 hex digits>``, with ``<root>``

* ``$NUMBA_CACHE_DIR`` when the user set it (it stays the root; the digest folder goes under it);
* else the platform's user cache folder: ``$XDG_CACHE_HOME/walker/numba`` (default ``~/.cache``),
  ``~/Library/Caches/walker/numba`` on macOS, ``%LOCALAPPDATA%\\walker\\numba`` on Windows. It sits
  outside the package, so an editable install and a read-only wheel install work alike;
* a folder in the temporary directory when that one cannot be written.

:func:`configure` runs when ``walker`` or ``gait_search`` is imported, before any kernel is defined
(numba fixes a kernel's cache folder when its decorator runs). It does not import numba: it sets
``NUMBA_CACHE_DIR`` for numba to read on import, or, when numba is imported already, numba's
``numba.config.CACHE_DIR``. Child processes inherit the variable; they recognise the digest folder
and keep its root. Each run refreshes its folder's time; when a new digest folder is made, the
folders beyond the newest :data:`KEEP` that have not been used for :data:`IDLE_SECONDS` are removed
(a run still using an older folder is left alone). To clear the cache, remove the root folder.

numba's cache is not safe for two processes saving one kernel at once (numba issues 4807, 10128): two
signatures compiled together may get one data file, and a later run the other's machine code. So
each load or compile of a kernel holds the digest folder's :data:`COMPILE_LOCK_FILE` (an ``flock``
via filelock: the system drops it with the process) from before numba reads the cache until it has
saved, as numba's documented ``numba:compiler_lock`` event spans both. A process that must wait says
so (:func:`announce_compiles`), then loads what the other saved. The lock is never held between calls.

Compile time follows from two habits of numba that the kernels work around: a kernel called with a
literal (``0``, ``True``, a module constant) compiles once for the literal and again for the type it
settles to, so kernels pass ``np.int64(0)`` or a run-time flag (``walker mcts`` once compiled
``step_command_inplace`` four times) and take no global arrays; and numba drops a branch on ``arg is
None`` before typing it, so a variant a run does not need is kept out by a ``None`` argument (sampled
children and chance nodes: ``gait_search.mcts.modes.general_loop``, ``children.sampling_children``).

>>> from walker import kernel_cache
>>> kernel_cache.cache_dir().name == "walker-" + kernel_cache.source_digest()
True
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import threading
from pathlib import Path

PACKAGES = ("walker", "gait_search")  # the packages whose kernels share the cache
KEEP = 4  # digest folders kept however old (the current one and the previous three)
IDLE_SECONDS = 3600  # an older digest folder is removed only once no run has used it for this long
PREFIX = "walker-"
DIGEST_LENGTH = 16  # hex digits in the folder name
_SCHEME = b"walker kernel cache 1\0"  # changes the digest if the rule for what it covers ever changes

# import statements, each at the start of a line (anchored on the newline before it, which is much faster
# to scan for than re.M's ^; the text is read with a newline in front)
_USES_NUMBA = re.compile(rb"\n[ \t]*(?:from|import)[ \t]+numba\b")
_IMPORT = re.compile(rb"\n[ \t]*(?:from[ \t]+([.\w]+)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)|import[ \t]+([^\n#;]+))")
_FOLDER = re.compile(re.escape(PREFIX) + f"[0-9a-f]{{{DIGEST_LENGTH}}}")

_configured: Path | None = None


def _read_sources(base: str) -> dict[str, tuple[bytes, bool]]:
    """Module name -> (source bytes after a newline, is a package) for every .py file of :data:`PACKAGES`
    under the folder ``base``."""
    sources = {}
    for package in PACKAGES:
        for folder, dirs, files in os.walk(os.path.join(base, package)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
            parts = os.path.relpath(folder, base).split(os.sep)
            for name in files:
                if name.endswith(".py"):
                    is_package = name == "__init__.py"
                    with open(os.path.join(folder, name), "rb") as f:
                        sources[".".join(parts if is_package else (*parts, name[:-3]))] = (b"\n" + f.read(),
                                                                                          is_package)
    return sources


def _imported_modules(module: str, is_package: bool, source: bytes) -> set[str]:
    """Every module name an import statement of ``module`` may load (relative imports resolved;
    for ``from X import a`` both ``X`` and ``X.a``, as ``a`` may be a submodule)."""
    package = module if is_package else module.rpartition(".")[0]
    names = set()
    for origin, imported, plain in _IMPORT.findall(source):
        if plain:
            names.update(part.split()[0] for part in plain.decode().split(",") if part.strip())
            continue
        origin = origin.decode()
        if origin.startswith("."):
            dots = len(origin) - len(origin.lstrip("."))
            anchor = package.split(".")[:len(package.split(".")) - (dots - 1)]
            origin = ".".join(anchor + ([origin.lstrip(".")] if origin.lstrip(".") else []))
        names.add(origin)
        for part in imported.decode().strip("()").replace("\n", ",").split(","):
            if part.strip() and part.strip() != "*":
                names.add(f"{origin}.{part.split()[0]}")
    return names


def kernel_modules(base: Path | None = None) -> dict[str, bytes]:
    """The sources the digest covers: module name -> source bytes (see the module docstring)."""
    sources = _read_sources(str(base) if base is not None else os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))))
    todo = [m for m, (text, _) in sources.items() if b"numba" in text and _USES_NUMBA.search(text)]
    reached = set()
    while todo:
        module = todo.pop()
        if module in reached:
            continue
        reached.add(module)
        parents = module.split(".")
        todo.extend(".".join(parents[:i]) for i in range(1, len(parents)))  # the __init__ files on the way
        text, is_package = sources[module]
        todo.extend(m for m in _imported_modules(module, is_package, text) if m in sources)
    return {module: sources[module][0] for module in sorted(reached)}


def source_digest(base: Path | None = None) -> str:
    """The hex digest (:data:`DIGEST_LENGTH` digits) of the kernel sources, independent of where they lie."""
    digest = hashlib.sha256(_SCHEME)
    for module, text in kernel_modules(base).items():
        digest.update(module.encode() + b"\0" + hashlib.sha256(text).digest())
    return digest.hexdigest()[:DIGEST_LENGTH]


def _user_cache_root() -> Path:
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local") / "walker" / "numba"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "walker" / "numba"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "walker" / "numba"


def cache_root() -> Path:
    """The folder that holds the digest folders: the user's numba cache folder if set, else the user cache."""
    numba = sys.modules.get("numba")
    user = (getattr(getattr(numba, "config", None), "CACHE_DIR", "") if numba else "") or \
        os.environ.get("NUMBA_CACHE_DIR", "")
    if user:
        user = Path(user)
        return user.parent if _FOLDER.fullmatch(user.name) else user  # a parent run's digest folder: its root
    return _user_cache_root()


def cache_dir() -> Path:
    """The cache folder of the current kernel sources (it need not exist yet)."""
    return _configured if _configured is not None else cache_root() / (PREFIX + source_digest())


def _prune(root: Path, current: Path) -> None:
    """Remove the digest folders beyond the newest :data:`KEEP` that no run used for :data:`IDLE_SECONDS`."""
    import shutil
    import time

    try:
        folders = [(entry.stat().st_mtime, Path(entry.path)) for entry in os.scandir(root)
                   if entry.is_dir() and _FOLDER.fullmatch(entry.name) and entry.path != str(current)]
    except OSError:
        return
    idle_since = time.time() - IDLE_SECONDS
    for used, folder in sorted(folders, reverse=True)[KEEP - 1:]:
        if used < idle_since:
            shutil.rmtree(folder, ignore_errors=True)  # another run may be removing it too


def _make(folder: Path) -> bool:
    """Create ``folder`` (and prune its siblings when it is new) or refresh its time; False if not writable."""
    try:
        if folder.is_dir():
            os.utime(folder)
        else:
            folder.mkdir(parents=True, exist_ok=True)
            _prune(folder.parent, folder)
        return os.access(folder, os.W_OK)
    except OSError:
        return False


def configure() -> Path:
    """Point numba's cache at :func:`cache_dir` (once per process; later calls return the same folder)."""
    global _configured
    if _configured is not None:
        return _configured
    name = PREFIX + source_digest()
    folder = cache_root() / name
    if not _make(folder):
        import tempfile

        folder = Path(tempfile.gettempdir()) / f"walker-numba-{os.getuid() if hasattr(os, 'getuid') else 0}" / name
        _make(folder)
    numba = sys.modules.get("numba")
    if numba is not None and hasattr(numba, "config"):
        numba.config.CACHE_DIR = str(folder)  # numba read the variable already; changing it would reload all
    else:
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    _configured = folder
    return folder


def is_warm() -> bool:
    """True once some run of these exact kernel sources has compiled kernels into the cache (numba keeps
    one ``.nbi`` index file per cached kernel): the next run loads them instead of compiling."""
    return any(name.endswith(".nbi") for _, _, files in os.walk(cache_dir()) for name in files)


# -- saying that the first run compiles --------------------------------------------------------------

COMPILE_SECONDS_FILE = "compile_seconds.txt"  # in a digest folder: "<command> <seconds>", how long each compiled
DEFAULT_COMPILE_SECONDS = 90  # the estimate before any run on this machine measured one (walker mcts: 70-100 s)
COMPILE_LOCK_FILE = "compile.lock"  # in a digest folder: held while a process loads or compiles a kernel
_notice = {"say": None, "done": False, "seconds": 0.0, "depth": 0, "started": 0.0, "watching": False,
           "wait": None, "waited": False, "key": ""}
_cache_lock = {"lock": None, "pid": 0, "depth": 0, "guard": threading.Lock()}  # lock None: not yet; False: read-only
QUIET_WAIT_S = 0.5  # a wait this short (another process loading a kernel) is not worth a line
SCIPY_BLAS = "scipy.linalg.cython_blas"  # what numba imports at its first kernel load, where SciPy is installed
NUMBA_BLAS_CHECK = "numba.np.arraymath"  # the numba module that imports it, once (numba's target set-up)
_blas = {"skip": False, "hidden": False}


def _compile_records(folder: Path) -> dict[str, float]:
    """A digest folder's :data:`COMPILE_SECONDS_FILE`: seconds by command (``""``: a record without one)."""
    records = {}
    for line in (folder / COMPILE_SECONDS_FILE).read_text().splitlines():
        *key, seconds = line.split()
        records[" ".join(key)] = float(seconds)
    return records


def compile_estimate(key: str = "") -> int:
    """Seconds the kernels took to compile on this machine for the command ``key``, as the newest
    digest folder of the cache root that recorded that command holds them; else the longest compile
    the newest record holds; else :data:`DEFAULT_COMPILE_SECONDS`."""
    try:
        folders = [Path(e.path) for e in os.scandir(cache_root())
                   if e.is_dir() and _FOLDER.fullmatch(e.name) and (Path(e.path) / COMPILE_SECONDS_FILE).is_file()]
        folders.sort(key=lambda f: (f / COMPILE_SECONDS_FILE).stat().st_mtime, reverse=True)
        records = [_compile_records(f) for f in folders]
        same = next((r[key] for r in records if key in r), None)
        seconds = same if same is not None else max(records[0].values()) if records and records[0] else None
        if seconds is not None:
            return max(1, round(seconds))
    except (OSError, ValueError):
        pass
    return DEFAULT_COMPILE_SECONDS


def mark_announced() -> None:
    """Another notice said it already: :func:`announce_compiles` stays quiet."""
    _notice["done"] = True


def announce_compiles(say, wait=None, key: str = "") -> None:
    """Call ``say(estimate_seconds)`` once, just before numba compiles the first kernel of this process
    (a cache miss: loading cached kernels says nothing), and record how long this process compiled
    under ``key`` (the command: each command's estimate is its own last compile, :func:`compile_estimate`);
    call ``wait()`` once, when this process first waits for another one's hold on the cache. The
    listeners that call them are in place once a kernel module is imported (:func:`watch_numba`); a
    command that never touches a kernel pays nothing for them.
    """
    _notice["say"], _notice["wait"], _notice["key"] = say, wait, " ".join(key.split())


def skip_scipy_blas() -> None:
    """Let numba's first kernel load go without SciPy's BLAS, which numba imports then (where SciPy is
    installed: 0.2 to 0.5 s) for ``np.dot`` and kin, called by no walker kernel. It is marked absent in
    ``sys.modules`` during that load only, so ``np.dot`` in a kernel compiled later still finds it (only
    ``np.convolve``/``np.correlate`` would take numba's own loop). For the ``walker`` command's process."""
    _blas["skip"] = True


def watch_numba() -> None:
    """Listen to numba's compiles (the cache lock, the compile notice), once per process; the modules
    that every kernel module imports call it (``import walker`` alone installs nothing)."""
    if _notice["watching"]:
        return
    _notice["watching"] = True
    import atexit
    import time

    from numba.core import event

    class FirstCompile(event.Listener):
        def on_start(self, e):
            if _notice["depth"] == 0:
                _notice["started"] = time.perf_counter()
                if not _notice["done"] and _notice["say"] is not None:
                    _notice["done"] = True
                    _notice["say"](compile_estimate(_notice["key"]))
            _notice["depth"] += 1

        def on_end(self, e):
            _notice["depth"] -= 1
            if _notice["depth"] == 0:
                _notice["seconds"] += time.perf_counter() - _notice["started"]

    class CacheLock(event.Listener):  # (module docstring) one count per process: a thread's start fires
        # before it waits for numba's lock, so the file lock spans every thread's work; the last out releases it
        def on_start(self, e):
            with _cache_lock["guard"]:
                if _cache_lock["depth"] == 0:
                    _hold_cache()  # (first: if a Ctrl-C ends the wait, no depth was counted)
                    # skip_scipy_blas: until numba's arraymath, which checks for BLAS on import, is loaded
                    if _blas["skip"] and NUMBA_BLAS_CHECK not in sys.modules and SCIPY_BLAS not in sys.modules:
                        _blas["hidden"] = True
                        sys.modules[SCIPY_BLAS] = None
                _cache_lock["depth"] += 1

        def on_end(self, e):
            with _cache_lock["guard"]:
                _cache_lock["depth"] -= 1
                if _cache_lock["depth"] == 0:
                    if _blas["hidden"] and sys.modules.get(SCIPY_BLAS, False) is None:
                        del sys.modules[SCIPY_BLAS]
                    _blas["hidden"] = False
                    if _cache_lock["lock"]:
                        _cache_lock["lock"].release()

    event.register("numba:compile", FirstCompile())
    event.register("numba:compiler_lock", CacheLock())
    atexit.register(_record_compile_seconds)


def _hold_cache() -> None:
    """Take :data:`COMPILE_LOCK_FILE`, waiting (saying so once) while another process holds it; no lock
    where the folder cannot be written (then no process saves to it)."""
    from filelock import FileLock, Timeout

    if _cache_lock["lock"] is False:  # a read-only cache folder
        return
    if _cache_lock["lock"] is None or _cache_lock["pid"] != os.getpid():  # a fork makes its own (filelock's rule)
        _cache_lock["lock"] = FileLock(str(cache_dir() / COMPILE_LOCK_FILE), thread_local=False)
        _cache_lock["pid"] = os.getpid()
    lock = _cache_lock["lock"]
    try:
        try:
            lock.acquire(timeout=QUIET_WAIT_S)
        except Timeout:
            if not _notice["waited"] and _notice["wait"] is not None:
                _notice["waited"] = True
                _notice["wait"]()
            lock.acquire()
    except OSError:
        _cache_lock["lock"] = False


def _record_compile_seconds() -> None:
    """Keep this process's compile time (a long one only: a kernel or two say little) for the next estimate."""
    if _notice["seconds"] >= 5.0:
        from walker.errors import WalkerFault
        from walker.io import write_text  # whole or not at all: another run may be reading it

        try:
            folder = cache_dir()
            records = _compile_records(folder) if (folder / COMPILE_SECONDS_FILE).is_file() else {}
            records[_notice["key"]] = _notice["seconds"]
            write_text(folder / COMPILE_SECONDS_FILE, "".join(f"{k} {v:.1f}\n".lstrip() for k, v in records.items()))
        except (OSError, ValueError, WalkerFault):
            pass
