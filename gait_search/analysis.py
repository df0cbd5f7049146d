"""Gait analysis: steady-state period, duty factors, steady speed and the front-to-back index.

``analyze(legs, trajectory, geometry)`` reads a finished gait (the 1-based commanded legs and the
trajectory the simulator produced from them) and returns a JSON-serialisable dict; the planners
write it as ``analysis.json`` beside ``result.json`` (through :func:`analyze_plan`). The result is
a pure function of its inputs (no timing, no randomness): the same gait gives the same bytes.

Definitions
-----------
*Command lag.* A command changes the modes at once but moves the cell only two steps later
(part 5 of [one step](../model.md#one-step) of the model). So the last two commands of any
finite-horizon plan cannot change its distance, and planners leave them arbitrary; and the
displacement of step ``t`` is set by the commands up to ``t - 2``. ``LAG = 2`` below is that delay.

*Steps and commands.* Every step takes one command (one leg, several legs, or none), so a count
of commands is a count of steps, whatever the leg cap: ``period``, ``cycle`` and the windows
below are all in steps.

*Command period.* ``period`` is the smallest ``p`` for which the tail of the command sequence is
``p``-periodic: there is a window ``[start, end)`` of commands with ``commands[t] == commands[t - p]``
(the same set of legs) for every ``t`` in ``[start + p, end)``, that holds at least ``MIN_CYCLES``
(3) full periods, and that ends no earlier than ``LAG`` commands before the horizon (the free
final commands may break the pattern). Any non-periodic prefix (the transient: cirri being
released or parked before the rhythm starts) is tolerated; ``transient_steps = start``.
``periodic_fraction = (end - start) / T`` is the share of the whole sequence the periodic window
explains. A random gait has no such tail: ``period`` is then ``None`` (and so are the values below
that need a cycle).

*Gait cycle.* A command toggles its cirri, so if a leg is commanded an odd number of times per
command period, the stance pattern (the modes) repeats only every ``2 p`` steps: the commands
``10, 9`` repeated detach 10 and 9, then re-attach them. ``cycle`` is the smallest multiple of
``p`` after which the modes repeat inside the window (``p`` or ``2 p`` when every toggle
succeeds): the gait's period, after which commands and modes both repeat. ``cycle_legs`` (and, for
joint commands, ``cycle_commands``) list the ``cycle`` commands of one cycle, and ``walker
analyze`` prints both numbers in steps. Per-cycle quantities use the *last* cycle of the window:
commands ``[end - cycle, end)`` and the states ``end - cycle + 1 .. end`` they produce.

*Steady speed.* Distance per step over whole cycles of the periodic part, shifted by the lag:
``(x[b] - x[a]) / (b - a)`` with ``b = min(end + LAG, T)`` and ``a = b - k * cycle`` as early as
possible but not before ``start + LAG + cycle`` (one cycle of settling, so cirri attached before
the window have been re-attached; if that leaves no whole cycle, not before ``start + LAG``).

*Duty factor.* Fraction of the states after each step (``1..T``) in which a cirrus is attached
(mode 0); ``steady_duty_factor`` is the same over the last cycle.

*Front-to-back index.* The cell axis is the heading at ``theta = 0``, i.e. ``+x``: "front" means
a larger ``x`` of the cirrus base in the *initial layout* (for ``larson14``, cirrus ``a`` at
``x = 384`` is the front, ``m`` at ``x = 0`` the back). A release is a change of a cirrus from
attached (0) to moving (1) between two consecutive states (by command, or by a stretch release).
The index is the Spearman rank correlation between the time of each release in the last cycle and
``-x`` of the released cirrus: +1 = strictly front to back, -1 = strictly back to front.

- *Every release event counts.* A cirrus released twice per cycle appears twice (its position
  then carries tied ranks); nothing is averaged away. ``release_order`` lists the events.
- *The cycle is a loop, so its starting point is free.* The index is taken at the rotation of
  the cycle (starting at one of its release events) where the order is most nearly monotone along
  the axis, i.e. the largest ``|rho|``: a perfect wave scores +-1 whichever step the window happens
  to start on. ``release_order`` (cirrus names) and ``release_offsets`` (steps after the first
  release) give the events in that rotation. If rotations tie at ``+r`` and ``-r``, the
  direction is undetermined and the index is 0 (always the case with two released cirri).
  This choice favours large ``|rho|``: with few released cirri even a random order scores high,
  so read the index together with ``n_releases`` and ``release_order``.
- *Only exactly periodic tails have a cycle.* A gait without one (MCTS's rolling-horizon gaits,
  for instance, reorder their cirri from cycle to cycle) gets ``None``, not a guess.
- Fewer than two release events, or all at one position: ``None``.

*Joint commands.* A command may hold several legs (or none: :mod:`walker.commands`). The period is
then found on the sequence of commands (two steps are equal when they command the same set), and a
cirrus's ``commands`` count every command that holds it. ``legs_per_command`` gives the mean
number of legs per command and its ``histogram`` (entry k: commands of k legs). ``release_groups``
lists, over the whole gait, each set of cirri released in the same step (by command or by a
stretch) and how many steps released exactly that set, most frequent first; a one-leg gait has
groups of one cirrus, unless stretch releases join them.
"""

from __future__ import annotations

import math

import numpy as np

from walker.errors import WalkerInputError
from walker.geometry import Geometry, default_geometry
from walker.layout import LAG  # the last LAG commands of a gait move nothing

MIN_CYCLES = 3
# A tail of free commands at the very end (the last LAG commands move nothing, so a planner may end
# with anything, e.g. several empty joint commands) can look periodic with a tiny period. The
# period is the smallest one whose periodic window covers nearly as much of the gait as the best.
PERIOD_COVER = 0.9
MAX_CYCLE_MULTIPLE = 4
_DIGITS = 12  # correlations are rounded so that 0.9999999999999998 reads as 1.0


# -- the period -----------------------------------------------------------------------------------

def find_period(legs, end_slack: int = LAG, min_cycles: int = MIN_CYCLES) -> dict | None:
    """The smallest period of the tail of ``legs`` (see the module docstring), or ``None``.

    Returns ``{"period", "start", "end"}``: commands ``[start, end)`` are ``period``-periodic,
    ``end >= len(legs) - end_slack`` and ``end - start >= min_cycles * period``. For each ``p`` the
    longest such window is taken (the later one on a tie).
    """
    seq = [int(v) for v in np.asarray(legs).reshape(-1)]
    T = len(seq)
    if min_cycles < 2:
        raise WalkerInputError(f"min_cycles must be >= 2, not {min_cycles}")
    windows = {}
    for p in range(1, T // min_cycles + 1):
        best = None
        for end in range(T, max(T - end_slack, p) - 1, -1):
            u = end - 1
            while u - p >= 0 and seq[u] == seq[u - p]:
                u -= 1
            start = max(u + 1 - p, 0)
            length = end - start
            if length >= min_cycles * p and (best is None or length > best[1] - best[0]):
                best = (start, end)
        if best is not None:
            windows[p] = best
    if not windows:
        return None
    longest = max(end - start for start, end in windows.values())
    p = min(q for q, (start, end) in windows.items() if end - start >= PERIOD_COVER * longest)
    return {"period": p, "start": windows[p][0], "end": windows[p][1]}


def _cycle_length(modes: np.ndarray, period: int, start: int, end: int) -> int | None:
    """Smallest ``k * period`` after which the modes repeat on the states the window determines."""
    for k in range(1, MAX_CYCLE_MULTIPLE + 1):
        c = k * period
        if end - start < c + 1:
            break
        if np.array_equal(modes[start + c:end + 1], modes[start:end + 1 - c]):
            return c
    return None


# -- rank correlation -------------------------------------------------------------------------------

def _average_ranks(values) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(v, kind="mergesort")
    ranks = np.empty(len(v))
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def spearman(a, b) -> float | None:
    """Spearman's rank correlation (average ranks for ties); ``None`` if either side is constant."""
    ra, rb = _average_ranks(a), _average_ranks(b)
    if len(ra) < 2:
        return None
    ra -= ra.mean()
    rb -= rb.mean()
    den = math.sqrt(float(ra @ ra) * float(rb @ rb))
    if den == 0.0:
        return None
    return round(float(ra @ rb) / den, _DIGITS) + 0.0  # + 0.0 turns -0.0 into 0.0


def front_to_back_index(phases, positions, cycle: int) -> dict:
    """The front-to-back index of release events at ``phases`` (0..cycle) of cirri at axis ``positions``.

    Returns ``{"index", "rotation", "direction"}``: ``rotation`` is the event the best-aligned
    rotation starts at (an index into the events sorted by phase), ``direction`` one of
    ``front-to-back``, ``back-to-front``, ``undetermined`` (or ``None`` when there is no index).
    """
    phases = np.asarray(phases, dtype=np.int64)
    front = -np.asarray(positions, dtype=np.float64)  # earlier release, larger x -> positive
    m = len(phases)
    none = {"index": None, "rotation": None, "direction": None}
    if m < 2:
        return none
    rhos = []
    for r in range(m):
        shifted = np.mod(phases - phases[r], cycle)
        rho = spearman(shifted, front)
        if rho is None:
            return none
        rhos.append(rho)
    top = max(abs(r) for r in rhos)
    best = [i for i, r in enumerate(rhos) if abs(r) == top]
    signs = {math.copysign(1.0, rhos[i]) for i in best if rhos[i] != 0.0}
    if len(signs) > 1 or top == 0.0:
        return {"index": 0.0, "rotation": best[0], "direction": "undetermined"}
    r = best[0]
    return {"index": rhos[r], "rotation": r, "direction": "front-to-back" if rhos[r] > 0 else "back-to-front"}


# -- the analysis -----------------------------------------------------------------------------------

def _trajectory_arrays(legs: np.ndarray, trajectory, geometry: Geometry):
    if trajectory is None:
        from walker.model import simulate
        trajectory = simulate(legs, geometry)
    x = np.asarray(trajectory.x, dtype=np.float64)
    modes = np.asarray(trajectory.modes, dtype=np.int64)
    T = len(legs)
    if x.shape != (T + 1,) or modes.shape != (T + 1, geometry.n_cirri):
        raise WalkerInputError(f"trajectory does not match the gait: {T} legs need {T + 1} states of "
                               f"{geometry.n_cirri} cirri, got x {x.shape} and modes {modes.shape}")
    return x, modes


def command_statistics(commands, modes: np.ndarray, geometry: Geometry) -> dict:
    """``legs_per_command`` and ``release_groups`` (module docstring) of command bitmasks and the
    (T+1, N) modes they produced."""
    from collections import Counter

    sizes = [int(c).bit_count() for c in commands]
    histogram = np.bincount(sizes, minlength=1).tolist() if sizes else [0]
    released = (modes[:-1] == 0) & (modes[1:] == 1)
    groups = Counter(tuple(int(i) + 1 for i in np.flatnonzero(row)) for row in released if row.any())
    ordered = sorted(groups.items(), key=lambda kv: (-kv[1], -len(kv[0]), kv[0]))
    return {
        "legs_per_command": {"mean": float(np.mean(sizes)) if sizes else None, "histogram": histogram,
                             "max": max(sizes, default=0),
                             "joint_commands": sum(1 for k in sizes if k > 1)},
        "release_groups": [{"legs": list(legs), "cirri": [geometry.names[k - 1] for k in legs], "count": int(count)}
                           for legs, count in ordered],
    }


def analyze(legs, trajectory=None, geometry: Geometry | None = None, commands=None) -> dict:
    """Analyse a gait: period, per-cirrus duty factors and commands, steady speed, front-to-back index.

    Args:
        legs: (T,) 1-based commanded legs (0 = no command, or a step that is not one leg).
        trajectory: the :class:`walker.model.Trajectory` the legs produced (``x`` and ``modes`` are
            read); ``None`` simulates the legs with the default parameters.
        geometry: the layout (default: Larson's 14 cirri); only the names and the initial base
            positions are used ("front" = larger initial ``x``).
        commands: (T,) joint command bitmasks (:mod:`walker.commands`); ``None`` = the one-leg
            commands of ``legs``.

    Returns a JSON-serialisable dict; see the module docstring for every definition.
    """
    geometry = geometry or default_geometry()
    legs = np.asarray(legs, dtype=np.int64).reshape(-1)
    n = geometry.n_cirri
    if legs.size and (legs.min() < 0 or legs.max() > n):
        raise WalkerInputError(f"legs must lie in 0..{n}")
    from walker.commands import commands_as_lists, commands_from_legs

    masks = commands_from_legs(legs, n) if commands is None else [int(c) for c in commands]
    if len(masks) != len(legs):
        raise WalkerInputError(f"{len(masks)} commands for {len(legs)} legs")
    if trajectory is None and commands is not None:
        raise WalkerInputError("joint commands need their trajectory")
    x, modes = _trajectory_arrays(legs, trajectory, geometry)
    T = int(len(legs))
    distance = float(x[-1] - x[0])
    bits = np.array([[c >> (n - 1 - i) & 1 for i in range(n)] for c in masks], dtype=np.int64).reshape(T, n)
    counts = bits.sum(axis=0)
    attached = (modes[1:] == 0).mean(axis=0) if T else np.full(n, np.nan)

    found = find_period(masks)
    out: dict = {
        "steps": T,
        "n_cirri": n,
        "distance_x": distance,
        "mean_speed": distance / T if T else None,
        "period": None,
        "cycle": None,
        "periodic_start": None,
        "periodic_end": None,
        "transient_steps": None,
        "periodic_fraction": None,
        "cycle_legs": None,
        "steady_speed": None,
        "steady_window": None,
        "cycle_distance": None,
    }
    steady_duty = [None] * n
    per_cycle = [None] * n
    releases_per_cycle = [None] * n
    release_phases: list[list[int] | None] = [None] * n
    ftb = {"index": None, "rotation": None, "direction": None, "n_releases": 0, "release_order": [],
           "release_offsets": [], "axis": "+x (heading at theta = 0); front = larger initial x"}
    if found is not None:
        p, start, end = found["period"], found["start"], found["end"]
        out.update(period=p, periodic_start=start, periodic_end=end, transient_steps=start,
                   periodic_fraction=(end - start) / T)
        cycle = _cycle_length(modes, p, start, end)
        if cycle is not None:
            out["cycle"] = cycle
            c0 = end - cycle  # last cycle: commands [c0, end), states c0+1 .. end
            out["cycle_legs"] = [int(v) for v in legs[c0:end]]
            if commands is not None:
                out["cycle_commands"] = commands_as_lists(masks[c0:end], n)
            b = min(end + LAG, T)
            lo = start + LAG + cycle
            if b - lo < cycle:
                lo = start + LAG
            k = (b - lo) // cycle
            if k >= 1:
                a = b - k * cycle
                out["steady_speed"] = float(x[b] - x[a]) / (b - a)
                out["steady_window"] = [int(a), int(b)]
                out["cycle_distance"] = out["steady_speed"] * cycle
            window = modes[c0:end + 1]
            steady_duty = [float(v) for v in (window[1:] == 0).mean(axis=0)]
            cyc_counts = bits[c0:end].sum(axis=0)
            per_cycle = [int(v) for v in cyc_counts]
            events = []  # (phase, 0-based cirrus), in time order
            for t in range(1, cycle + 1):
                rel = np.flatnonzero((window[t - 1] == 0) & (window[t] == 1))
                events += [(t, int(i)) for i in rel]
            release_phases = [[t for t, j in events if j == i] for i in range(n)]
            releases_per_cycle = [len(v) for v in release_phases]
            phases = [t for t, _ in events]
            pos = [float(geometry.bases[i, 0]) for _, i in events]
            res = front_to_back_index(phases, pos, cycle)
            rot = res["rotation"] or 0
            ordered = events[rot:] + events[:rot]
            ftb.update(index=res["index"], rotation=None if res["rotation"] is None else int(res["rotation"]),
                       direction=res["direction"], n_releases=len(events),
                       release_order=[geometry.names[i] for _, i in ordered],
                       release_offsets=[int((t - ordered[0][0]) % cycle) for t, _ in ordered] if ordered else [])
    out["front_to_back"] = ftb
    out.update(command_statistics(masks, modes, geometry))
    out["cirri"] = [{
        "leg": i + 1,
        "name": geometry.names[i],
        "x": float(geometry.bases[i, 0]),
        "y": float(geometry.bases[i, 1]),
        "commands": int(counts[i]),
        "duty_factor": None if not T else float(attached[i]),
        "commands_per_cycle": per_cycle[i],
        "releases_per_cycle": releases_per_cycle[i],
        "release_phases": release_phases[i],
        "steady_duty_factor": steady_duty[i],
    } for i in range(n)]
    return out


def analyze_plan(plan) -> dict:
    """:func:`analyze` of a :class:`gait_search.plan.Plan` (what ``analysis.json`` holds). A gait of
    one leg per step is analysed as legs (its file has no ``cycle_commands``), as result.json has ``legs``."""
    from walker.commands import one_leg_view

    one_leg = one_leg_view(plan.commands, plan.problem.n_cirri) is not None
    out = analyze(plan.legs, plan.trajectory, plan.problem.geometry, None if one_leg else plan.commands)
    out["planner"] = plan.planner
    return out


def tail_speed(trajectory, steps: int) -> float:
    """Distance per step over the last ``steps`` steps of a trajectory (a yardstick for steady speed)."""
    x = np.asarray(trajectory.x, dtype=np.float64)
    steps = min(int(steps), len(x) - 1)
    if steps < 1:
        raise WalkerInputError("tail_speed needs at least one step")
    return float(x[-1] - x[-1 - steps]) / steps
