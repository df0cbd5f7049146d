"""CMA-ES from pycma: legal plans, reproducible from the seed, a best-so-far that never worsens."""

from __future__ import annotations

import json

import numpy as np
import pytest

from walker.gait import GaitRules
from walker.model import simulate
from gait_search import planners as registry
from gait_search.cmaes import cma_seed, cmaes_plan, decode_batch
from gait_search.configs import CMAESConfig
from gait_search.domain import NO_LEG, Problem
from gait_search.rng import make_rng

SMALL = CMAESConfig(population=20, evaluations=600)


def _obeys_rules(legs, problem: Problem) -> bool:
    """Replay 1-based ``legs`` and check the study's rules after every command."""
    traj = simulate(legs, problem.geometry, problem.params, seed=0)
    modes = np.asarray(traj.modes)
    attached_after = (modes[1:] == 0).sum(axis=1)
    no_repeat = all(a != b for a, b in zip(legs[:-1], legs[1:]))
    return bool((attached_after >= problem.rules.min_attached).all() and no_repeat)


def test_plan_obeys_the_gait_rules_and_replays_exactly():
    problem = Problem.make(20)
    plan = cmaes_plan(problem, SMALL, seed=3)
    assert len(plan.legs) == 20 and plan.legs.min() >= 1 and plan.legs.max() <= problem.n_cirri
    assert _obeys_rules(plan.legs, problem)
    assert simulate(plan.legs, problem.geometry, problem.params).distance_x == plan.distance_x
    assert plan.distance_x == plan.extras["best_evaluated"]  # p_switch = 1: the world is the model
    assert plan.distance_x > 1.5  # random legal gaits walk 0.97 on average


def test_same_seed_same_legs_other_seed_other_legs():
    problem = Problem.make(12)
    a, b, c = (cmaes_plan(problem, SMALL, seed=s) for s in (5, 5, 6))
    assert a.legs.tolist() == b.legs.tolist() and a.distance_x == b.distance_x
    assert a.extras["best_by_generation"] == b.extras["best_by_generation"]
    assert a.extras["best_by_generation"] != c.extras["best_by_generation"]


def test_numpy_global_state_is_left_alone():
    np.random.seed(123)
    expected = np.random.rand()
    np.random.seed(123)
    cmaes_plan(Problem.make(6), CMAESConfig(population=4, evaluations=40), seed=0)
    assert np.random.rand() == expected


def test_more_evaluations_never_give_a_worse_best():
    problem = Problem.make(20)
    plan = cmaes_plan(problem, CMAESConfig(population=20, evaluations=2000), seed=1)
    history = plan.extras["best_by_generation"]
    assert len(history) == plan.extras["generations"] == 100
    assert all(later >= earlier for earlier, later in zip(history, history[1:]))
    assert history[-1] > history[0]  # and the evolution does improve on its first generation
    assert plan.extras["evaluations"] == 2000
    shorter = cmaes_plan(problem, CMAESConfig(population=20, evaluations=600), seed=1)
    assert shorter.extras["best_by_generation"] == history[:30]  # the same run, stopped earlier
    assert shorter.distance_x <= plan.distance_x


def test_decoding_is_the_legal_argmax():
    problem = Problem.make(6, rules=GaitRules(min_attached=3, no_repeat=True))
    prefs = np.tile(np.arange(problem.n_cirri, dtype=float), (1, 6, 1))  # always prefers the last leg
    legs, gains = np.empty((1, 6), np.int64), np.empty(1)
    rules = problem.rules
    decode_batch(prefs, problem.initial_state(), problem.kernel_params(), rules.min_attached, rules.no_repeat,
                 make_rng(0), False, np.zeros(6), legs, gains)
    n = problem.n_cirri - 1
    assert legs[0].tolist() == [n, n - 1, n, n - 1, n, n - 1]  # no repeat: the second best every other step
    assert gains[0] == simulate(legs[0] + 1, problem.geometry, problem.params).distance_x
    assert NO_LEG not in legs[0]


@pytest.mark.parametrize("seed, expected", [(0, 1), (41, 42), (2**32 - 2, 2**32 - 1), (2**32 - 1, 1)])
def test_cma_seed_is_nonzero_and_in_range(seed, expected):
    assert cma_seed(seed) == expected


def test_settings_are_checked():
    from walker.errors import WalkerInputError

    with pytest.raises(WalkerInputError, match="population must be >= 2"):
        registry.get("cmaes").make(population="1")
    with pytest.raises(WalkerInputError, match="covariance must be one of"):
        CMAESConfig(covariance="dense")


def test_full_covariance_runs_too():
    plan = cmaes_plan(Problem.make(6), CMAESConfig(population=8, evaluations=80, covariance="full"), seed=0)
    assert len(plan.legs) == 6 and plan.extras["evaluations"] == 80


def test_cli_command_writes_a_result_folder(cli, tmp_path):
    out = tmp_path / "run"
    rc, stdout, err = cli("cmaes", "--steps", "10", "--population", "10", "--evaluations", "200", "--no-animation",
                          "--out", out)
    assert rc == 0, err
    assert stdout.startswith("cmaes: 10 steps, distance_x ")
    record = json.loads((out / "result.json").read_text())
    assert record["planner"] == "cmaes" and len(record["legs"]) == 10
    assert {"sequence.txt", "coordinates.csv", "analysis.json"} <= {p.name for p in out.iterdir()}
    rc, sim_out, err = cli("simulate", "--legs", ",".join(map(str, record["legs"])), "--format", "json")
    assert rc == 0, err
    assert json.loads(sim_out)["distance_x"] == record["distance_x"]


def test_compare_and_sweep_take_cmaes(cli, tmp_path):
    rc, out, err = cli("compare", "--steps", "8", "--seeds", "2", "--planners", "greedy,cmaes", "--workers", "1",
                       "--set", "cmaes.evaluations=100", "--set", "cmaes.population=10", "--out", tmp_path / "cmp")
    assert rc == 0, err
    rows = (tmp_path / "cmp" / "compare.csv").read_text().splitlines()
    assert sum(r.startswith("cmaes,") for r in rows) == 2
    rc, out, err = cli("sweep", "--planner", "cmaes", "--vary", "evaluations=40,200", "--set", "population=10",
                       "--steps", "8", "--seeds", "2", "--workers", "1", "--out", tmp_path / "sw")
    assert rc == 0, err
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert rows[0].startswith("evaluations,seed,distance_x") and len(rows) == 5
