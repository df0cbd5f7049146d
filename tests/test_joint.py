"""The gait rules (walker.rules) against a brute-force statement of them, and the planners' children
(gait_search.children) and plans at every cap on legs per command."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gait_search import children
from gait_search.random_gait import random_plan
from gait_search.beam import beam_search, greedy_plan
from gait_search.domain import Problem
from gait_search.rng import make_rng, uniform
from walker import layout, rules
from walker.commands import simulate_commands
from walker.gait import GaitRules, encode
from walker.geometry import grid_geometry
from walker.params import WalkerParams


# -- the rules, stated once more in plain Python (independent of walker.rules) ----------------------

def brute_legal(gait_state, command, previous, n, min_attached, no_repeat, max_legs, allow_empty) -> bool:
    """The rules as the README states them, on the sets of legs themselves."""
    legs = {i for i in range(n) if command >> (n - 1 - i) & 1}
    if len(legs) > max_legs or (not legs and not allow_empty):
        return False
    if no_repeat and command & previous:
        return False
    moving_after = {i for i in range(n) if (gait_state ^ command) >> (n - 1 - i) & 1}
    return n - len(moving_after) >= min_attached


def brute_order(n, commands):
    """The documented order: by size, then lexicographic in leg order (leg 1 first)."""
    return sorted(commands, key=lambda c: (bin(c).count("1"), [-(c >> (n - 1 - i) & 1) for i in range(n)]))


@st.composite
def rule_cases(draw):
    n = draw(st.integers(3, 10))
    return (n, draw(st.integers(0, (1 << n) - 1)), draw(st.integers(0, (1 << n) - 1)), draw(st.integers(0, n)),
            draw(st.booleans()), draw(st.integers(1, n)), draw(st.booleans()))


@settings(max_examples=300, deadline=None)
@given(rule_cases(), st.lists(st.floats(-5, 5, allow_nan=False), min_size=10, max_size=10))
def test_the_rule_kernels_agree_with_the_brute_force_rules(case, keys):
    n, g, previous, min_attached, no_repeat, max_legs, allow_empty = case
    args = (min_attached, no_repeat, max_legs, allow_empty)
    legal = [c for c in range(1 << n) if brute_legal(g, c, previous, n, *args)]
    out = np.empty(1 << n, np.int64)
    count = rules.legal_commands_into(g, n, previous, *args, out)
    assert out[:count].tolist() == brute_order(n, legal)
    assert rules.legal_count(g, n, previous, *args, rules.binomial_table(n)) == len(legal)
    mask = np.empty(n, np.bool_)
    singles = [brute_legal(g, 1 << (n - 1 - i), previous, n, *args) for i in range(n)]
    assert rules.one_leg_mask_into(g, n, previous, *args, mask) == sum(singles) and mask.tolist() == singles
    keys = np.array(keys[:n])
    best = rules.best_subset(g, keys, previous, *args)
    if not legal:
        assert best == rules.NO_LEGAL_COMMAND
    else:
        total = lambda c: sum(keys[i] for i in range(n) if c >> (n - 1 - i) & 1)  # noqa: E731
        assert best in legal and np.isclose(total(best), max(total(c) for c in legal), rtol=0, atol=1e-9)
    for c in legal[:5]:
        assert GaitRules(*args).is_legal(g, c, previous, n)


def test_best_subset_at_one_leg_is_the_legal_argmax():
    """With one leg per step the decoder's best_subset is the argmax of the keys over the legal legs
    (the one-leg CMA-ES decoding; ties are measure zero for Gaussian preferences)."""
    rng = np.random.default_rng(0)
    for _ in range(2000):
        n = int(rng.integers(3, 15))
        g, previous = int(rng.integers(0, 1 << n)), 1 << int(rng.integers(0, n))
        keys = rng.normal(size=n)
        legal = [i for i in range(n) if brute_legal(g, 1 << (n - 1 - i), previous, n, 3, True, 1, False)]
        best = rules.best_subset(g, keys, previous, 3, True, 1, False)
        if not legal:
            assert best == rules.NO_LEGAL_COMMAND
        else:
            assert best == 1 << (n - 1 - max(legal, key=lambda i: keys[i]))


def _sorted_best_subset(g, keys, previous, min_attached, no_repeat, max_legs, allow_empty):
    """best_subset as it was written before ranking only the best K: every key sorted (numpy's stable
    argsort of ``-key``, NaN last), prefix sums over the whole order. The oracle of the next test."""
    n = len(keys)
    allowed = rules.allowed_legs(n, previous, no_repeat)
    release, attach = [], []
    for i in range(n):
        b = 1 << (n - 1 - i)
        if allowed & b and keys[i] != -np.inf:
            (attach if g & b else release).append((keys[i], b))
    by_release = np.argsort(-np.array([k for k, _ in release] or [0.0]), kind="mergesort")[:len(release)]
    by_attach = np.argsort(-np.array([k for k, _ in attach] or [0.0]), kind="mergesort")[:len(attach)]
    attach_sum, positive = [0.0], 0
    for j in by_attach:
        attach_sum.append(attach_sum[-1] + attach[j][0])
        positive += attach[j][0] > 0
    attached, best, choice, release_sum = n - bin(g).count("1"), -np.inf, None, 0.0
    for r in range(min(len(release), max_legs) + 1):
        if r:
            release_sum += release[by_release[r - 1]][0]
        admitted = [a for a in range(min(len(attach), max_legs - r) + 1)
                    if rules.sizes_legal(r, a, attached, min_attached, max_legs, allow_empty)]
        if admitted:
            a = min(max(positive, admitted[0]), admitted[-1])
            if release_sum + attach_sum[a] > best:
                best, choice = release_sum + attach_sum[a], (r, a)
    if choice is None:
        return rules.NO_LEGAL_COMMAND
    return sum(release[j][1] for j in by_release[:choice[0]]) + sum(attach[j][1] for j in by_attach[:choice[1]])


@settings(max_examples=400, deadline=None)
@given(rule_cases(), st.lists(st.sampled_from([-1.0, -0.0, 0.0, 0.5, 1.0, 2.0, np.nan, -np.inf]) | st.floats(-2, 2),
                              min_size=14, max_size=14), st.integers(1, 15))
def test_best_subset_ranks_only_the_best_k_and_chooses_as_the_full_sort(case, keys, cap):
    """Ranking the K best of each kind (one pass at one leg) gives the full sort's command, bit for
    bit, with ties, signed zeros, NaN and forbidden (-inf) keys, at every cap and with scratch given."""
    n, g, previous, min_attached, no_repeat, _, allow_empty = case
    keys = np.array(keys[:n])
    expected = _sorted_best_subset(g, keys, previous, min_attached, no_repeat, cap, allow_empty)
    assert rules.best_subset(g, keys, previous, min_attached, no_repeat, cap, allow_empty) == expected
    assert rules.best_subset(g, keys, previous, min_attached, no_repeat, cap, allow_empty,
                             np.full((5, n + 1), np.nan)) == expected


# -- the children and the uniform legal command ----------------------------------------------------

@settings(max_examples=150, deadline=None)
@given(rule_cases(), st.integers(0, 2**32))
def test_a_uniform_legal_command_is_the_enumeration_at_one_uniform(case, seed):
    n, g, previous, *args = case
    binom, out = rules.binomial_table(n), np.empty(1 << n, np.int64)
    count = rules.legal_commands_into(g, n, previous, *args, out)
    drawn = children.random_legal_command(g, n, previous, *args, binom, make_rng(seed))
    # listing a small legal set and indexing it at the same rank draws the same command; a list too
    # short for the set falls back to unranking
    after_one_draw = make_rng(seed)
    if count:
        uniform(after_one_draw)
    for room in (1, 64, 1 << n):
        rng = make_rng(seed)
        assert children.random_legal_command(g, n, previous, *args, binom, rng, np.empty(room, np.int64)) == drawn
        assert rng[0] == after_one_draw[0]  # one uniform (none when nothing is legal), as unranking draws
    if count == 0:
        assert drawn == rules.NO_LEGAL_COMMAND
    else:
        assert drawn == out[int(uniform(make_rng(seed)) * count)]


def test_random_legal_command_is_uniform_over_the_legal_set():
    n, g, previous, args = 7, 0b0110010, 0b0000001, (3, True, 4, True)
    legal = [c for c in range(1 << n) if brute_legal(g, c, previous, n, *args)]
    rng, binom, draws = make_rng(5), rules.binomial_table(n), 40 * len(legal) * 25
    counts = Counter(int(children.random_legal_command(g, n, previous, *args, binom, rng)) for _ in range(draws))
    assert set(counts) == set(legal)
    expected = draws / len(legal)
    chi2 = sum((counts[c] - expected) ** 2 / expected for c in legal)
    assert chi2 < len(legal) + 6 * np.sqrt(2 * len(legal))  # mean dof, sd sqrt(2 dof): 6 sd


def test_children_are_bounded_without_a_table_over_the_commands():
    assert children.max_children(14, 1) == 14 + 1 and children.max_children(14, 14) == 1 << 14
    assert children.max_children(63, 63) == rules.ENUMERATE_MAX_COMMANDS
    assert children.max_children(63, 2) == 1 + 63 + comb(63, 2)


@pytest.mark.slow  # compiles the beam in an empty kernel cache (a warm one loads no inner kernel)
def test_a_small_layout_compiles_no_sampling_of_children(tmp_path):
    """Up to 16 cirri every legal set is listed, at any cap: ``children_into`` gets ``n_random=None``
    and numba leaves the sampling out of the compile (a first ``walker greedy`` took about 8 s less)."""
    assert children.sampling_children(14, 14) is None and children.sampling_children(16, 16) is None
    assert children.sampling_children(17, 17) == children.sampling_children(63, 63) == children.RANDOM_CHILDREN
    assert children.sampling_children(63, 2) is None  # 2,017 commands of at most two legs: all listed
    from conftest import run_python

    done = run_python("from gait_search import children; from gait_search.beam import beam_search; "
                      "from gait_search.domain import Problem; from walker.gait import GaitRules\n"
                      "for k in (1, 14):\n"
                      "    beam_search(Problem.make(3, rules=GaitRules(max_legs=k)), 4, 0)\n"
                      "print(len(children.children_into.signatures), len(children.sampled_commands_into.signatures))",
                      env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1", "0"]


SAMPLED_CHILDREN_RUN = """
import json
import numpy as np
from gait_search import children
from gait_search.domain import Problem
from gait_search.rng import make_rng
from walker import rules
from walker.gait import GaitRules
from walker.geometry import grid_geometry
from walker.params import WalkerParams
problem = Problem.make(3, grid_geometry(), WalkerParams(eta=90.0), GaitRules(max_legs=63))
s, n = problem.initial_state(), problem.n_cirri
size = 1 + 2 * n + children.RANDOM_CHILDREN
out, scores = np.empty(size, np.int64), np.empty(size)
count = children.sampled_commands_into(s, 0, *problem.rules.kernel_args, children.RANDOM_CHILDREN,
                                       rules.binomial_table(n), make_rng(1), problem.kernel_params(), 2,
                                       children.scratch_states(s.shape[0]), out, scores)
print(json.dumps([n, out[:count].tolist()]))
"""


def test_sampled_children_are_legal_unique_and_hold_every_single_leg(tmp_path):
    # In a process and kernel cache of its own: this script, compiled alone, is also how
    # test_kernel_cache caches the parallel callee (score_children) apart from the beam (numba #8578).
    from conftest import run_python

    done = run_python(SAMPLED_CHILDREN_RUN, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    assert done.returncode == 0, done.stderr
    n, got = json.loads(done.stdout)
    problem = Problem.make(3, grid_geometry(), WalkerParams(eta=90.0), GaitRules(max_legs=63))
    assert n == problem.n_cirri
    assert len(set(got)) == len(got) and len(got) > n
    assert all(problem.rules.is_legal(0, c, 0, n) for c in got)
    assert {1 << (n - 1 - i) for i in range(n)} <= set(got)


# -- plans at every cap ------------------------------------------------------------------------------

def assert_legal_and_replays(plan):
    """Every command obeys the rules in the state the walker really was in, and ``simulate_commands``
    with the plan's seed reproduces the trajectory bit for bit."""
    n, gait_rules = plan.problem.n_cirri, plan.problem.rules
    assert len(plan.commands) == plan.problem.steps
    previous = 0
    for t, command in enumerate(plan.commands):
        assert gait_rules.is_legal(encode(plan.trajectory.modes[t]), int(command), previous, n), t
        previous = int(command)
    states = simulate_commands(plan.commands, plan.problem.geometry, plan.problem.params, seed=plan.seed)
    np.testing.assert_array_equal(states[:, layout.CX], plan.trajectory.x)
    np.testing.assert_array_equal(layout.block(states, layout.MODE, n), plan.trajectory.modes)


@pytest.mark.parametrize("p_switch", [1.0, 0.7])
@pytest.mark.parametrize("make", [lambda p, s: beam_search(p, 5, s), lambda p, s: greedy_plan(p, seed=s),
                                  lambda p, s: random_plan(p, seed=s)], ids=["beam", "greedy", "random"])
def test_plans_obey_the_rules_and_replay_at_every_cap(make, p_switch):
    for max_legs in (1, 2, 14):
        problem = Problem.make(12, params=WalkerParams(p_switch=p_switch), rules=GaitRules(max_legs=max_legs))
        plan = make(problem, 3)
        assert_legal_and_replays(plan)
        assert max(bin(int(c)).count("1") for c in plan.commands) <= max_legs
        if max_legs == 1:
            assert plan.legs.min() >= 1 and all(bin(int(c)).count("1") == 1 for c in plan.commands)
        if p_switch < 1 and plan.planner != "random":
            assert plan.extras["replans"] >= 1


@pytest.mark.parametrize("make", [lambda p: beam_search(p, 3, 0), lambda p: greedy_plan(p, seed=0),
                                  lambda p: random_plan(p, seed=0)], ids=["beam", "greedy", "random"])
def test_planners_run_on_63_cirri(make):
    problem = Problem.make(4, grid_geometry(7, 9), WalkerParams(eta=90.0), GaitRules(max_legs=63))
    plan = make(problem)
    assert_legal_and_replays(plan)
    assert plan.distance_x > 0


_THREADS_RUN = ("import json, numba; from gait_search.beam import beam_search; from gait_search.domain import Problem; "
                "from walker.gait import GaitRules; p = beam_search(Problem.make(6, rules=GaitRules(max_legs=14)), 4, 2); "
                "print(json.dumps([numba.get_num_threads(), p.commands.tolist(), p.distance_x]))")


@pytest.mark.slow
def test_beam_plans_do_not_depend_on_the_thread_count():
    """The same beam in two processes, on 1 and on 2 numba threads (thousands of children per state,
    so the scoring really runs in parallel in the second): the same commands and distance."""
    runs = []
    for threads in (1, 2):
        env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
        done = subprocess.run([sys.executable, "-c", _THREADS_RUN], env=env, capture_output=True, text=True,
                              check=True)
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert [r[0] for r in runs] == [1, 2]
    assert runs[0][1:] == runs[1][1:]


def test_joint_beam_reaches_the_best_known_20_step_gait():
    plan = beam_search(Problem.make(20, rules=GaitRules(max_legs=14)), 10, 0)
    assert plan.distance_x >= 7.1198  # best known 7.1233 (issue 9); one leg at a time: 2.6454
