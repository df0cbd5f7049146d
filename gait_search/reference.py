"""Best distances known for the default problem: the yardstick for "fraction of the best".

The default problem is Larson's 14-cirrus layout, the study's parameters (p_switch = 1, release
rule ``commanded``) and the study's gait rules (at least 3 attached, no immediate repeat). Each
entry is the best distance x(T) - x(0) found for T commands, by the better of two searches,
``python benchmarks/bench_reference.py`` reruns both:

* wide beam search (``walker beam --width 3000``; width 10000 found the same gaits), which gave the
  best gaits known before this project (1.6552, 2.6454 and 20.097 for 15, 20 and 100 steps);
* the default ``walker mcts`` (plan completion), seeds 0-4, which beats the beams at most horizons
  (by 0.002-0.1%); its gaits are listed in :data:`BEST_GAITS`, and a test replays every one of them
  and checks that it is legal and walks exactly its entry. The 20-step gait came from seed 8 with
  ``--candidates 3``.
"""

from __future__ import annotations

from gait_search.domain import Problem
from walker.gait import GaitRules
from walker.geometry import default_geometry
from walker.params import WalkerParams

SOURCE = "wide beam search (widths 3000 and 10000 agree)"
MCTS_SOURCE = "MCTS with plan completion (reference.BEST_GAITS), better than wide beams"

# steps -> a gait that reaches the entry, where it did not come from the beams
BEST_GAITS: dict[int, tuple[int, ...]] = {
    15: (10, 9, 11, 12, 6, 13, 7, 8, 3, 14, 4, 14, 5, 13, 12),
    20: (10, 9, 11, 12, 6, 13, 7, 8, 3, 5, 14, 5, 4, 14, 1, 4, 2, 1, 6, 11),
    30: (10, 9, 11, 12, 13, 6, 7, 14, 8, 3, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 6,
         10),
    40: (10, 9, 11, 12, 13, 6, 7, 14, 8, 3, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 14,
         2, 1, 14, 4, 1, 5, 4, 2, 5, 6, 10),
    50: (10, 9, 11, 12, 6, 13, 7, 14, 8, 3, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 14,
         2, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 8, 2),
    60: (10, 9, 11, 12, 6, 13, 7, 14, 8, 3, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 14,
         2, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 14, 2, 1, 14, 4, 1, 5, 4, 2, 5, 8, 2),
    80: (10, 9, 11, 12, 6, 13, 7, 8, 1, 3, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 2, 5),
    100: (10, 9, 11, 12, 6, 13, 7, 8, 1, 3, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 2, 5),
    150: (10, 9, 11, 12, 6, 13, 7, 8, 1, 3, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 2, 5),
    200: (10, 9, 11, 12, 6, 13, 7, 1, 8, 3, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 1, 2,
         4, 1, 5, 4, 14, 5, 2, 14, 1, 2, 4, 1, 5, 4, 14, 5, 2, 14, 5, 3),
}

# steps -> best distance
BEST_KNOWN: dict[int, float] = {
    5: 0.14339708171658572,
    10: 0.6138668139302581,
    15: 1.6561702711401267,
    20: 2.647886924963018,
    25: 3.8161322100186226,
    30: 4.820616914854639,
    40: 7.002871851062025,
    50: 9.186305252548664,
    60: 11.369753743717212,
    80: 15.730621895089627,
    100: 20.097306364107766,
    150: 31.01501642611757,
    200: 41.930352985333855,
}


def _is_default(problem: Problem) -> bool:
    return (problem.geometry.digest == default_geometry().digest and problem.params == WalkerParams()
            and problem.rules == GaitRules())


def best_known(problem: Problem) -> tuple[float, str] | None:
    """``(distance, source)`` for this problem's horizon, or ``None`` when nothing is known."""
    if not _is_default(problem):
        return None
    value = BEST_KNOWN.get(problem.steps)
    return None if value is None else (value, MCTS_SOURCE if problem.steps in BEST_GAITS else SOURCE)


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
