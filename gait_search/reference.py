"""Best distances known for the default problem: the yardstick for "fraction of the best".

The default problem is Larson's 14-cirrus layout, the study's parameters (p_switch = 1, release
rule ``commanded``) and the study's gait rules (at least 3 attached, no immediate repeat). The
values come from wide beam searches (``walker beam --width W``; widths 3000 and 10000 found the same
gait at every horizon) and agree with the best gaits known before this project (1.6552, 2.6454 and
20.097 for 15, 20 and 100 steps); each is the best distance x(T) - x(0) found for T commands.
One entry is better than any beam found: at 20 steps, MCTS with plan completion (the default
``walker mcts``, seed 8, ``--candidates 3``) found the legal gait of :data:`BEST_GAITS` [20], which
walks 2.64789 against the beams' 2.64536. A test replays every gait listed there.
"""

from __future__ import annotations

from gait_search.domain import Problem
from walker.gait import GaitRules
from walker.geometry import default_geometry
from walker.params import WalkerParams

SOURCE = "wide beam search (widths 3000 and 10000 agree)"
SOURCES = {20: "MCTS with plan completion (seed 8, 3 candidates); wide beams reach 2.64536"}

# steps -> a gait that reaches the entry, where it did not come from the beams
BEST_GAITS: dict[int, tuple[int, ...]] = {
    20: (10, 9, 11, 12, 6, 13, 7, 8, 3, 5, 14, 5, 4, 14, 1, 4, 2, 1, 6, 11),
}

# steps -> best distance
BEST_KNOWN: dict[int, float] = {
    5: 0.14339708171658572,
    10: 0.6138668139302581,
    15: 1.655180814595667,
    20: 2.647886924963018,
    25: 3.8161322100186226,
    30: 4.8195193684951505,
    40: 7.0003145012708785,
    50: 9.182170866374946,
    60: 11.364581066959914,
    80: 15.730589263992442,
    100: 20.09688847354164,
    150: 31.013242610339745,
    200: 41.92919255653476,
}


def _is_default(problem: Problem) -> bool:
    return (problem.geometry.digest == default_geometry().digest and problem.params == WalkerParams()
            and problem.rules == GaitRules())


def best_known(problem: Problem) -> tuple[float, str] | None:
    """``(distance, source)`` for this problem's horizon, or ``None`` when nothing is known."""
    if not _is_default(problem):
        return None
    value = BEST_KNOWN.get(problem.steps)
    return None if value is None else (value, SOURCES.get(problem.steps, SOURCE))


def best_reference(problem: Problem, beam_best: float | None = None) -> tuple[float, str] | None:
    """The larger of the best known distance and a beam result of this run (``beam_best``)."""
    known = best_known(problem)
    if beam_best is not None and (known is None or beam_best > known[0]):
        known = (beam_best, "beam search in this run")
    return known if known is not None and known[0] > 0 else None


def reference_record(problem: Problem, distance: float, beam_best: float | None = None) -> dict | None:
    """What result files say about optimality: the best reference and the fraction of it reached."""
    ref = best_reference(problem, beam_best)
    if ref is None:
        return None
    return {"best_known": ref[0], "source": ref[1], "fraction_of_best": distance / ref[0]}
