"""The cell engine of sweeps and comparisons: one planner run per cell, in a pool of processes.

A *cell* is one planner run: a planner, its settings, a problem and a seed. :func:`run_cells` runs
a list of them in worker processes (``concurrent.futures.ProcessPoolExecutor`` on the
``forkserver`` context where the platform has it, else ``spawn``; ``workers`` defaults to
``os.cpu_count()``) and hands each result to a callback as it finishes. The numba kernels are
cached on disk, and each worker loads them once at start (a tiny warm-up plan per planner), so no
cell pays for compilation or cache loading and ``search_seconds`` measures the search alone.
``workers=1`` runs the cells in this process (no pool). Ctrl-C stops the pool at once; the cells
finished so far have been handed over.

With ``scheduler="tcp://HOST:PORT"`` the cells go to a running Dask cluster instead
(``distributed.Client``; ``pip install walker[cluster]``): each worker process warms the kernels
once, before its first cell is timed (:func:`_cluster_cell`), and Ctrl-C cancels the cells not yet
finished. Cells are pure functions of their settings and seed, so a cluster gives the very same
results as the local pool (only ``search_seconds`` differ).
"""

from __future__ import annotations

import os
import re
import signal

from walker.errors import WalkerInputError
from gait_search import registry

_WARM: set[str] = set()
WARM_UP_STEPS = 4  # horizon of the tiny plans that load a planner's kernels


def warm_up(names) -> None:
    """Load every numba kernel the planners use (from the on-disk cache) with tiny plans."""
    from gait_search.domain import Problem

    tiny = Problem.make(WARM_UP_STEPS)
    for name in names:
        planner = registry.get(name)
        if name in _WARM or not planner.command:  # the DQN loads a model, not kernels
            continue
        planner.plan(tiny, planner.make(**planner.warm_up), 0)
        _WARM.add(name)


class CellsLost(RuntimeError):
    """The cells could not all be run: the Dask scheduler went away, or the cluster's workers run
    other code; the message says which."""


def _die_with(parent: int) -> None:
    """End this worker process as soon as the process ``parent`` (the one that ran the cells) is
    gone, however it ended: a SIGKILLed ``walker sweep`` leaves no worker behind. A worker of the
    forkserver is the forkserver's child, so the kernel's parent-death signal (``PR_SET_PDEATHSIG``)
    would watch the wrong process; a thread waits on the parent's pidfd instead (Linux >= 5.3), or
    polls it once a second elsewhere."""
    import select
    import threading
    import time

    def watch():
        try:
            fd = os.pidfd_open(parent)
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            select.select([fd], [], [])  # readable once the process has ended
        else:
            while True:
                try:
                    os.kill(parent, 0)
                except ProcessLookupError:
                    break
                except PermissionError:  # pragma: no cover - alive, someone else's
                    pass
                time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="walker-parent-watch", daemon=True).start()


def _init_worker(names, parent: int | None = None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's business
    if parent is not None:
        _die_with(parent)
    warm_up(names)


def run_cell(planner: str, settings: dict, problem, seed) -> dict:
    """One planner run: ``distance_x``, ``search_seconds``, ``legs`` and ``interrupted``."""
    plan = registry.get(planner).plan(problem, settings, seed)
    return {"distance_x": float(plan.distance_x), "search_seconds": float(plan.search_seconds),
            "legs": [int(v) for v in plan.legs], "interrupted": bool(plan.extras.get("interrupted", False))}


def run_cells_or_fault(tasks: list[tuple], workers: int | None, on_done, scheduler, kept) -> bool:
    """:func:`run_cells`, a lost cluster made a :class:`~walker.errors.WalkerFault` whose one line
    ends with ``kept()`` (what the caller has saved) and how to resume."""
    from walker.errors import WalkerFault

    try:
        return run_cells(tasks, workers, on_done, scheduler)
    except CellsLost as exc:
        raise WalkerFault(f"{exc}; {kept()}: run the same command again to resume") from None


def _context():
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # workers fork from a server that has numba and the planners imported already
        ctx.set_forkserver_preload(["gait_search.cells", "gait_search.mcts", "gait_search.beam",
                                    "gait_search.random_gait"])
        return ctx
    return mp.get_context("spawn")


def _main_importable() -> bool:
    """False when ``__main__`` names a file that does not exist (``python -`` reading stdin): the
    workers would fail to re-import it, so the cells run in this process instead."""
    import sys

    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    return main_file is None or os.path.exists(main_file)


def default_workers() -> int:
    return os.cpu_count() or 1


def check_workers(workers: int | None) -> int:
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise WalkerInputError(f"--workers must be >= 1, not {workers}")
    return workers


def run_cells(tasks: list[tuple], workers: int | None, on_done, scheduler=None) -> bool:
    """Run ``tasks`` = ``[(key, planner, settings, problem, seed), ...]``; ``on_done(key, result)`` each.

    ``scheduler``: ``None`` (the local pool of ``workers`` processes) or the address of a Dask
    scheduler (the cluster's workers run the cells; ``workers`` must then be ``None``).
    Returns ``True`` if interrupted (Ctrl-C): cells finished so far have been handed to
    ``on_done``, the others are dropped. A planner error stops the run and is raised.
    """
    if scheduler is not None:
        client = check_backend(workers, scheduler)
        return _run_on_cluster(client, tasks, on_done) if tasks else False
    if not tasks:
        return False
    workers = check_workers(workers)
    planners = sorted({t[1] for t in tasks})
    if workers == 1 or len(tasks) == 1 or not _main_importable():
        try:
            warm_up(planners)
            for key, planner, settings, problem, seed in tasks:
                res = run_cell(planner, settings, problem, seed)
                if res["interrupted"]:  # the planner caught Ctrl-C: its partial plan is no result
                    return True
                on_done(key, res)
        except KeyboardInterrupt:
            return True
        return False

    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(min(workers, len(tasks)), mp_context=_context(), initializer=_init_worker,
                               initargs=(planners, os.getpid()))
    interrupted = False
    try:
        pending = {pool.submit(run_cell, planner, settings, problem, seed): (i, key)
                   for i, (key, planner, settings, problem, seed) in enumerate(tasks)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: pending[f][0]):  # a fixed order within one wake-up
                _, key = pending.pop(fut)
                on_done(key, fut.result())
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        _terminate(pool)
        raise
    finally:
        if interrupted:
            _terminate(pool)
        pool.shutdown(wait=not interrupted, cancel_futures=True)
    return interrupted


def _terminate(pool) -> None:
    """Stop the workers now (they ignore SIGINT; a long cell would otherwise run on)."""
    for p in list(getattr(pool, "_processes", {}).values()):
        try:
            p.terminate()
        except Exception:  # pragma: no cover - already gone
            pass


CONNECT_TIMEOUT_S = 10  # how long to wait for a Dask scheduler to answer
_CLIENTS: dict = {}  # scheduler address -> its open distributed.Client (one per process)


def check_backend(workers: int | None, scheduler: str | None):
    """Refuse a bad ``workers``/``scheduler`` choice before any output exists; the Dask client or ``None``."""
    if scheduler is None:
        check_workers(workers)
        return None
    if workers is not None:
        raise WalkerInputError("--workers is for the local pool: with --scheduler the cluster's workers run the cells")
    return connect(scheduler)


def connect(address: str):
    """The ``distributed.Client`` of the scheduler at ``address``, opened once per process.

    A malformed or unreachable address, or a missing ``distributed``, is refused in one line
    (:class:`WalkerInputError`), so callers check it before they create any output.
    """
    address = str(address).strip()
    client = _CLIENTS.get(address)
    if client is not None and client.status == "running":
        return client
    try:
        import logging

        from distributed import Client
        from distributed.comm.addressing import parse_address
        from distributed.comm.registry import get_backend
    except ModuleNotFoundError:
        raise WalkerInputError("--scheduler needs dask.distributed: pip install 'walker[cluster]'") from None
    try:  # checked here: a Client made with a bad address fails noisily, at garbage collection too
        scheme, location = parse_address(address)  # HOST:PORT alone means tcp://, as in dask
        get_backend(scheme)
        if not re.fullmatch(r".+:\d+", location):
            raise ValueError
    except ValueError:
        raise WalkerInputError(f"--scheduler {address}: not a Dask scheduler address (expected tcp://HOST:PORT, "
                               "e.g. tcp://10.0.0.5:8786)") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)  # its connection retries are not our output
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError):
        raise WalkerInputError(f"--scheduler {address}: no Dask scheduler answered within {CONNECT_TIMEOUT_S} s "
                               "(is `dask scheduler` running there?)") from None
    try:
        check_cluster_code(client, address)
    except BaseException:
        client.close()
        raise
    _CLIENTS[address] = client
    return client


_IDENTITY: tuple[str, str] | None = None
SCHEDULER_LOST_S = 10.0  # how long the scheduler may be unreachable mid-sweep before the sweep stops
POLL_S = 0.5  # how often the client looks at its connection while it waits for cells


def code_identity() -> tuple[str, str]:
    """``(walker version, kernel source digest)`` of this process: two processes that agree run the
    same model code (:func:`walker.kernel_cache.source_digest`), so their cells may share a CSV."""
    global _IDENTITY
    if _IDENTITY is None:
        import walker
        from walker.kernel_cache import source_digest

        _IDENTITY = (walker.__version__, source_digest())
    return _IDENTITY


def check_cluster_code(client, address: str) -> None:
    """Refuse a cluster whose workers run another walker version or other kernel sources."""
    mine = code_identity()
    theirs = client.run(code_identity)
    for worker, identity in sorted(theirs.items()):
        if tuple(identity) != mine:
            raise WalkerInputError(f"--scheduler {address}: worker {worker} runs walker {identity[0]} with kernel "
                                   f"digest {identity[1]}, this client walker {mine[0]} with {mine[1]}; its cells "
                                   "would mix two codes in one file (install the same walker on every worker)")


def _cluster_cell(planner: str, settings: dict, problem, seed, planners) -> dict:
    """A cell on a Dask worker: the kernels are warmed once per worker process, untimed; the result
    says which code made it (a worker that joined after the check may run another)."""
    warm_up(planners)
    return dict(run_cell(planner, settings, problem, seed), code=code_identity())


def _run_on_cluster(client, tasks: list[tuple], on_done) -> bool:
    """Run the cells on the cluster; a worker that dies is replaced by Dask (its cells run again,
    each handed over once), a scheduler unreachable for :data:`SCHEDULER_LOST_S` stops the run
    (:class:`CellsLost`), having handed over every cell that finished."""
    import time
    from concurrent.futures import CancelledError

    from distributed import wait

    planners = sorted({t[1] for t in tasks})
    address = client.scheduler.address if client.scheduler is not None else "?"
    mine = code_identity()
    pending = {client.submit(_cluster_cell, planner, settings, problem, seed, planners, pure=False): (i, key)
               for i, (key, planner, settings, problem, seed) in enumerate(tasks)}
    futures = list(pending)
    lost_since = None
    try:
        while pending:
            try:
                with client.as_current():  # distributed.wait finds its client as the current one
                    done, _ = wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            except CancelledError:  # Dask cancels every future when the client loses its scheduler
                raise CellsLost(f"the Dask scheduler {address} stopped answering (the client lost its connection)") \
                    from None
            for fut in sorted(done, key=lambda f: pending[f][0]):  # a fixed order within one wake-up
                if fut.status == "error":
                    fut.result()  # the planner's own error: raised here
                if fut.status != "finished":
                    continue  # lost with the scheduler: counted below
                try:
                    res = fut.result()  # fetched through the scheduler
                except OSError as exc:  # distributed's CommClosedError: the scheduler went away meanwhile
                    raise CellsLost(f"the Dask scheduler {address} stopped answering ({exc})") from None
                _, key = pending.pop(fut)
                code = tuple(res.pop("code"))
                if code != mine:
                    raise CellsLost(f"a Dask worker of {address} runs walker {code[0]} with kernel digest {code[1]}, "
                                    f"this client {mine[0]} with {mine[1]}; stopped rather than mix two codes")
                on_done(key, res)
            if client.status == "running" and not any(f.status in ("lost", "cancelled") for f in pending):
                lost_since = None
            elif lost_since is None:
                lost_since = time.monotonic()
            elif time.monotonic() - lost_since > SCHEDULER_LOST_S:
                raise CellsLost(f"the Dask scheduler {address} stopped answering ({SCHEDULER_LOST_S:g} s)")
    except KeyboardInterrupt:
        _cancel(client, futures)
        return True
    except BaseException:
        _cancel(client, futures)
        raise
    return False


def _cancel(client, futures) -> None:
    try:
        client.cancel(futures)
    except Exception:  # the scheduler is gone already: nothing runs there to cancel
        pass
