"""Best distances known for the default problem: the yardstick for "fraction of the best".

The default problem is Larson's 14-cirrus layout, the study's parameters (p_switch = 1, release
rule ``commanded``) and the study's gait rules (at least 3 attached, no immediate repeat). The
values come from wide beam searches (``walker beam --width W``; widths in the table) and from the
project brief (15, 20 and 100 steps); each is the best distance x(T) - x(0) found for T commands.
"""

from __future__ import annotations

from gait_search.domain import Problem
from walker.gait import GaitRules
from walker.geometry import default_geometry
from walker.params import WalkerParams

# steps -> (best distance, how it was found)
BEST_KNOWN: dict[int, tuple[float, str]] = {}


def _is_default(problem: Problem) -> bool:
    return (problem.geometry.digest == default_geometry().digest and problem.params == WalkerParams()
            and problem.rules == GaitRules())


def best_known(problem: Problem) -> tuple[float, str] | None:
    """``(distance, source)`` for this problem's horizon, or ``None`` when nothing is known."""
    if not _is_default(problem):
        return None
    return BEST_KNOWN.get(problem.steps)


def reference_record(problem: Problem, distance: float, beam_best: float | None = None) -> dict | None:
    """What result files say about optimality: the best known (or a given beam result) and the fraction."""
    known = best_known(problem)
    if beam_best is not None and (known is None or beam_best > known[0]):
        known = (beam_best, "beam search in this run")
    if known is None or known[0] <= 0:
        return None
    return {"best_known": known[0], "source": known[1], "fraction_of_best": distance / known[0]}
