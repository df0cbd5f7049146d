"""Property-based fuzzing (issue 17): the layout parser, the ``--legs`` parser, ``--set``/``--vary``
values, the numeric options and the ``result.json`` loader. Whatever the input, the only outcome
besides success is :class:`WalkerInputError` (exit 2 and one line at the command line).

Each target runs a few hundred examples in the fast suite and 2,000 in the slow one; the counts
run are recorded (:func:`faultkit.record`).
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from faultkit import record
from walker.errors import WalkerInputError

SIZES = [pytest.param(300, id="fast"), pytest.param(2000, id="slow", marks=pytest.mark.slow)]


def fuzz(examples: int):
    return settings(max_examples=examples, deadline=None, database=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


def only_input_errors(call) -> bool:
    """Run ``call()``; True on success, False on WalkerInputError; anything else fails the test."""
    try:
        call()
        return True
    except WalkerInputError as exc:
        assert str(exc) and "\n" not in str(exc) and "Traceback" not in str(exc)
        return False


PUNCT = st.sampled_from(["{", "}", "[", "]", ",", " ", "\n", "%", "-", "+", ".", "e", "nan", "inf", "1e308"])
WELL_FORMED = st.lists(st.tuples(st.from_regex(r"[a-z]{1,3}", fullmatch=True), st.floats(-1e3, 1e3),
                                  st.floats(-1e3, 1e3)), min_size=3, max_size=63, unique_by=lambda c: c[0]).map(
    lambda cs: "".join(f"{{ {n} [{x!r}, {y!r}] }}\n" for n, x, y in cs))
LAYOUT_TEXT = st.one_of(
    WELL_FORMED,
    st.text(max_size=200),
    st.lists(st.one_of(PUNCT, st.from_regex(r"[a-z]{1,3}", fullmatch=True),
                       st.floats(allow_nan=True, allow_infinity=True).map(repr),
                       st.integers(-10**15, 10**15).map(str)), max_size=60).map("".join),
    st.lists(st.tuples(st.from_regex(r"[a-z]{1,3}", fullmatch=True),
                       st.one_of(st.floats(-1e3, 1e3), st.floats(-1e13, 1e13)),
                       st.one_of(st.floats(-1e3, 1e3), st.floats(-1e13, 1e13))),
             min_size=0, max_size=70, unique_by=lambda c: c[0]).map(
        lambda cs: "".join(f"{{ {n} [{x!r}, {y!r}] }}\n" for n, x, y in cs)),  # mostly well-formed layouts
)


@pytest.mark.parametrize("examples", SIZES)
def test_fuzz_layout_parser(examples):
    from walker.geometry import parse_geometry

    seen = {"n": 0, "ok": 0}

    @fuzz(examples)
    @given(LAYOUT_TEXT)
    def check(text):
        seen["n"] += 1

        def parse():
            g = parse_geometry(text, "fuzz.txt")
            assert 3 <= g.n_cirri <= 63 and math.isfinite(g.span) and g.bases.shape == (g.n_cirri, 2)

        seen["ok"] += only_input_errors(parse)

    check()
    record("fuzz: layout parser", seen["n"], f"only WalkerInputError ({seen['ok']} parsed)")


LEGS_TEXT = st.one_of(st.text(max_size=80),
                      st.lists(st.one_of(st.integers(-3, 70).map(str), st.sampled_from([",", "+", " ", "-", "0",
                                                                                           "none", ",,", "\t"])),
                               max_size=40).map("".join))


@pytest.mark.parametrize("examples", SIZES)
def test_fuzz_legs_parser(examples):
    from walker.commands import parse_commands

    seen = {"n": 0, "ok": 0}

    @fuzz(examples)
    @given(LEGS_TEXT, st.integers(3, 63))
    def check(text, n):
        seen["n"] += 1

        def parse():
            commands = parse_commands(text, n, "--legs")
            assert all(0 <= c < (1 << n) for c in commands)

        seen["ok"] += only_input_errors(parse)

    check()
    record("fuzz: --legs parser", seen["n"], f"only WalkerInputError ({seen['ok']} parsed)")


VALUE_TEXT = st.one_of(st.text(max_size=30), st.integers(-10**20, 10**20).map(str),
                       st.floats(allow_nan=True, allow_infinity=True).map(repr),
                       st.sampled_from(["true", "false", "none", "1-10", "3-1", "", "=", "1,2,,3", "0.5,1e400"]))


@pytest.mark.parametrize("examples", SIZES)
def test_fuzz_set_and_vary_values(examples):
    from gait_search import registry
    from gait_search.sweep import parse_assignment, parse_list, parse_seeds
    from gait_search.sweep.run import convert_value, sweep_variables

    seen = {"n": 0, "ok": 0}
    planners = registry.names(commands_only=True)

    @fuzz(examples)
    @given(st.sampled_from(planners), st.data(), VALUE_TEXT, VALUE_TEXT)
    def check(planner, data, value, seeds):
        seen["n"] += 1
        name = data.draw(st.sampled_from(sweep_variables(planner) + ["no_such", ""]))

        def convert():
            n, text = parse_assignment(f"{name}={value}", "--vary")
            for v in parse_list(text, "--vary"):
                convert_value(planner, n, v, "--vary")
            if n in registry.get(planner).settings():
                registry.get(planner).make(**{n: registry.get(planner).convert(n, value, "--set")})
            parse_seeds(seeds)

        seen["ok"] += only_input_errors(convert)

    check()
    record("fuzz: --set/--vary values", seen["n"], f"only WalkerInputError ({seen['ok']} accepted)")


NUMBER = st.one_of(st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True))


@pytest.mark.parametrize("examples", SIZES)
def test_fuzz_numeric_options(examples):
    """Every numeric option through the builder its command calls: the physics options (then one
    simulated step, which must stay finite), the run and rule options, the DQN settings."""
    from gait_search.cli.common import _PHYSICS, _RULES, _RUN, build_model, build_rules, build_run
    from gait_search.dqn.config import DQNConfig
    from walker.commands import simulate_commands

    seen = {"n": 0, "ok": 0}
    physics = ["eta", "spring_constant", "cirrus_force", "detachment_length", "p_switch"]
    dqn_fields = ["episodes", "max_steps", "gamma", "learning_rate", "batch_size", "buffer_size", "n_step", "tau",
                  "epsilon_start", "epsilon_end", "n_envs", "random_start", "eval_every", "threads", "reward_scale"]
    INT = st.integers(-10**20, 10**20)

    @fuzz(examples)
    @given(st.sampled_from(physics), NUMBER, st.sampled_from(["steps", "seed", "fps"]), INT,
           st.sampled_from(["min_attached", "max_legs"]), INT, st.sampled_from(dqn_fields), NUMBER)
    def check(option, value, run_option, run_value, rule, rule_value, field, dqn_value):
        seen["n"] += 1

        def build():
            values = {k: default for k, (_, default) in _PHYSICS.items()}
            values.update({option: value, "allow_unstable": True})
            model = build_model(values)
            states = simulate_commands([1, 0, 1], model["geometry"], model["params"])
            assert math.isfinite(float(states[-1, 0]))

        ok = only_input_errors(build)
        for builder, options, name, v in ((build_run, _RUN, run_option, run_value),
                                          (build_rules, _RULES, rule, rule_value)):
            values = {k: default for k, (_, default) in options.items()}
            values[name] = v
            ok &= only_input_errors(lambda: builder(values))
        ok &= only_input_errors(lambda: DQNConfig(**{field: dqn_value}))
        seen["ok"] += ok

    check()
    record("fuzz: numeric options", seen["n"], f"only WalkerInputError ({seen['ok']} accepted)")


@pytest.fixture(scope="module")
def a_result(tmp_path_factory):
    from gait_search.cli import main

    out = tmp_path_factory.mktemp("fuzz") / "r"
    assert main(["random", "--steps", "6", "--out", str(out), "--no-animation"]) == 0
    return json.loads((out / "result.json").read_text())


JSON = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=False),
                              st.text(max_size=8)),
                    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner,
                                                                                         max_size=4)), max_leaves=12)


@pytest.mark.parametrize("examples", SIZES)
def test_fuzz_result_json_loader(examples, a_result, tmp_path):
    from gait_search.results import replay_result

    seen = {"n": 0, "ok": 0}
    path = tmp_path / "result.json"

    @fuzz(examples)
    @given(st.lists(st.tuples(st.sampled_from(sorted(a_result)), st.one_of(st.just("drop"), JSON)), max_size=3),
           st.integers(0, 4))
    def check(edits, how):
        seen["n"] += 1
        record_ = json.loads(json.dumps(a_result))
        for key, value in edits:
            if value == "drop":
                record_.pop(key, None)
            else:
                record_[key] = value
        text = json.dumps(record_)
        if how == 1:
            text = text[: len(text) // 2]  # torn
        elif how == 2:
            text = text.replace("[", "{", 1)
        path.write_text(text)
        seen["ok"] += only_input_errors(lambda: replay_result(path))

    check()
    record("fuzz: result.json loader", seen["n"], f"only WalkerInputError ({seen['ok']} replayed)")
