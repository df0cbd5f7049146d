"""The masked Double DQN (gait_search.dqn) and ``walker train-dqn`` / ``play-dqn``: one training loop,
with the flat head at ``max_legs`` 1 and the branching head at 14 (the tests that hold for both run at
both; the head's own pieces are in test_branching_dqn.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import torch  # noqa: E402,F401  (the test command installs torch; never skip the DQN tests)

from gait_search.random_gait import random_plan  # noqa: E402
from gait_search.domain import Problem  # noqa: E402
from gait_search.dqn import (DQNConfig, load_checkpoint, load_model, masked_greedy, save_model,  # noqa: E402
                             start_training, td_targets, train_dqn)
from walker import commands  # noqa: E402
from walker.env import mask_of  # noqa: E402
from walker.errors import WalkerInputError  # noqa: E402
from walker.gait import GaitRules, encode  # noqa: E402
from walker.layout import OBS_MODES, OBS_PREVIOUS, obs_slice  # noqa: E402
import walker  # noqa: E402

from conftest import assert_one_line_error  # noqa: E402

TINY = DQNConfig(episodes=12, max_steps=40, n_envs=4, batch_size=32, buffer_size=2_000, learning_starts=100,
                 train_every=4, target_update=20, eval_every=4, eval_steps=30, checkpoint_every=4)


CAPS = [1, 14]  # one leg per command (flat head) and every leg (branching head)


def _problem(steps: int, max_legs: int = 1, **params) -> Problem:
    return Problem.make(steps, rules=GaitRules(max_legs=max_legs), params=walker.WalkerParams(**params))


def _weights(module) -> list[np.ndarray]:
    return [v.detach().numpy().copy() for v in module.state_dict().values()]


def _same_weights(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(_weights(a), _weights(b)))


# -- pieces ------------------------------------------------------------------------------------------------

def test_config_defaults_are_the_study_network_and_validate():
    cfg = DQNConfig()
    assert cfg.hidden == (128, 128) and cfg.episodes == 500 and cfg.double and cfg.masked
    assert cfg.epsilon(0) == 1.0 and cfg.epsilon(299) == pytest.approx(0.02) == cfg.epsilon(499)
    eps = [cfg.epsilon(e) for e in range(300)]
    assert np.allclose(np.diff(eps), eps[1] - eps[0])  # linear, then flat
    assert replace(cfg, epsilon_decay_episodes=None).epsilon(400) > 0.02
    for bad in ({"episodes": 0}, {"gamma": 1.5}, {"hidden": ()}, {"batch_size": 0}, {"learning_rate": 0},
                {"random_start": 2.0}):
        with pytest.raises(WalkerInputError):
            DQNConfig(**bad)
    assert DQNConfig.from_dict(cfg.to_dict()) == cfg


def test_config_errors_name_the_command_line_option():
    for bad, message in (({"learning_rate": 0}, "--lr must be > 0, not 0"),
                         ({"max_steps": 0}, "--max-steps must be >= 1, not 0"),
                         ({"gamma": 2.0}, "--gamma must lie in [0, 1], not 2.0"),
                         ({"hidden": (128, 0)}, "--hidden must list one or more positive layer sizes, not '128,0'")):
        with pytest.raises(WalkerInputError) as info:
            DQNConfig(**bad)
        assert str(info.value) == message


def test_learning_rate_decays_linearly_when_an_end_is_given():
    cfg = DQNConfig(episodes=11, learning_rate=1e-3, learning_rate_end=1e-4)
    assert [cfg.learning_rate_at(e) for e in (0, 5, 10, 20)] == pytest.approx([1e-3, 5.5e-4, 1e-4, 1e-4])
    assert DQNConfig(learning_rate=2e-3, learning_rate_end=None).learning_rate_at(400) == 2e-3
    for bad, message in (({"learning_rate_end": 0.0}, "--lr-end must be > 0, not 0.0"),
                         ({"tau": 0.0}, "--tau must be > 0, not 0.0"), ({"n_step": 0}, "--n-step must be >= 1, not 0")):
        with pytest.raises(WalkerInputError) as info:
            DQNConfig(**bad)
        assert str(info.value) == message


def test_td_targets_mask_both_selection_and_value():
    online = torch.tensor([[5.0, 1.0, 9.0], [0.0, 2.0, 1.0], [1.0, 1.0, 1.0]])
    target = torch.tensor([[10.0, 20.0, 30.0], [7.0, 8.0, 99.0], [4.0, 5.0, 6.0]])
    mask = torch.tensor([[True, True, False], [True, True, False], [False, False, False]])
    r = torch.tensor([1.0, 2.0, 3.0])
    term = torch.tensor([0.0, 1.0, 0.0])
    dbl = td_targets(online, target, r, term, mask, 0.5, reward_scale=10.0, double=True)
    # row 0: online argmax over allowed {0, 1} is 0 -> target value 10 (not the forbidden 30)
    # row 1: terminal; row 2: no allowed action -> value 0
    assert dbl.tolist() == [10.0 + 0.5 * 10.0, 20.0, 30.0]
    plain = td_targets(online, target, r, term, mask, 0.5, reward_scale=10.0, double=False)
    assert plain.tolist() == [10.0 + 0.5 * 20.0, 20.0, 30.0]


def test_masked_selection_never_picks_a_forbidden_action():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(500, 14))
    mask = rng.random((500, 14)) < 0.3
    mask[np.arange(500), rng.integers(0, 14, 500)] = True
    a = masked_greedy(q, mask)
    assert mask[np.arange(500), a].all()
    assert np.array_equal(a, np.where(mask, q, -np.inf).argmax(1))


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_exploration_and_training_obey_the_rules(max_legs):
    state = start_training(_problem(30, max_legs), replace(TINY, episodes=4), seed=1)
    train_dqn(state)
    buf = state.buffer
    n = len(buf)
    assert n == 4 * 40
    # replay the stored transitions: every command was legal in the state it was taken in
    obs, act = buf.obs[:n], buf.action[:n]
    n_cirri, rules = state.problem.n_cirri, state.problem.rules
    gait = mask_of(obs[:, obs_slice(OBS_MODES, n_cirri)] > 0.5)
    previous = mask_of(obs[:, obs_slice(OBS_PREVIOUS, n_cirri)] > 0.5)
    sent = state.head.commands(act)
    assert all(rules.is_legal(int(g), int(c), int(p), n_cirri) for g, c, p in zip(gait, sent, previous))
    assert (max(int(c).bit_count() for c in sent) > 1) == (max_legs > 1)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.lists(st.lists(st.integers(1, 9), min_size=4, max_size=4), min_size=1, max_size=6),
       st.integers(0, 40), st.integers(1, 5), st.floats(0.1, 1.0), st.integers(0, 2**32 - 1))
def test_n_step_returns_follow_each_episode_and_stop_at_its_end(n_walkers, round_lengths, extra_capacity, n, gamma,
                                                                 seed):
    """Walkers stored as the training loop stores them (the ring wrapping round); every stored
    transition's n-step return equals the discounted sum over its own episode, brute-forced."""
    from gait_search.dqn.buffer import ReplayBuffer

    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(2 * n_walkers + extra_capacity, 2, 3)
    episodes = []  # per episode: its rewards and whether it ended terminal
    for lengths in round_lengths:
        lengths = lengths[:n_walkers]
        uids = list(range(len(episodes), len(episodes) + n_walkers))
        episodes += [(rng.normal(size=length), bool(rng.random() < 0.5)) for length in lengths]
        last = np.full(n_walkers, -1)
        for t in range(max(lengths)):
            rows = np.array([b for b in range(n_walkers) if t < lengths[b]])
            rew = np.array([episodes[uids[b]][0][t] for b in rows], np.float32)
            end = np.array([t == lengths[b] - 1 for b in rows])
            term = np.array([e and episodes[uids[b]][1] for b, e in zip(rows, end)], np.float32)
            obs = np.array([[uids[b], t] for b in rows], np.float32)
            last[rows] = buf.add_batch(obs, np.zeros(len(rows), np.int64), rew, term, obs + [0, 1],
                                       np.ones((len(rows), 3), bool), last[rows])
    slots = np.arange(len(buf))
    obs, _, ret, term, nxt, _, discount = buf.n_step_batch(slots, n, gamma)
    for i in slots:
        (rewards, terminal), t = episodes[int(obs[i, 0])], int(obs[i, 1])
        m = min(n, len(rewards) - t)
        assert ret[i] == pytest.approx(sum(gamma ** k * rewards[t + k] for k in range(m)), rel=1e-5, abs=1e-5)
        assert discount[i] == pytest.approx(gamma ** m, rel=1e-5)
        assert nxt[i].tolist() == [obs[i, 0], t + m]
        assert term[i] == float(terminal and t + m == len(rewards))


@pytest.mark.slow
def test_polyak_target_moves_tau_of_the_way_to_the_online_network():
    from gait_search.dqn.train import _gradient_step

    state = start_training(Problem.make(30), replace(TINY, episodes=1, tau=0.25, target_update=1), seed=0)
    train_dqn(state)  # fills the buffer (and has taken some steps)
    before = _weights(state.target)
    _gradient_step(state)
    for old, online, new in zip(before, _weights(state.online), _weights(state.target)):
        assert np.allclose(new, old + 0.25 * (online - old), atol=1e-6)
    assert not np.allclose(_weights(state.target)[0], _weights(state.online)[0])


# -- reproducibility ------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_same_seed_same_first_1000_transitions_and_same_weights(max_legs):
    cfg = replace(TINY, episodes=28, eval_every=14)
    a, b, c = (start_training(_problem(30, max_legs), cfg, seed=s) for s in (7, 7, 8))
    for t in (a, b, c):
        train_dqn(t)
    assert a.schedule.total_steps >= 1000
    for field in ("obs", "action", "reward", "next_obs", "next_mask"):
        assert np.array_equal(getattr(a.buffer, field)[:1000], getattr(b.buffer, field)[:1000])
    assert not np.array_equal(a.buffer.obs[:1000], c.buffer.obs[:1000])
    assert _same_weights(a.online, b.online) and _same_weights(a.target, b.target)
    assert not _same_weights(a.online, c.online)
    assert a.history == b.history


def _interrupt_at(step_index):
    def on_step(state):
        on_step.calls += 1
        if on_step.calls == step_index:
            signal.raise_signal(signal.SIGINT)  # the real Ctrl-C path: a flag polled at step boundaries
    on_step.calls = 0
    return on_step


@pytest.mark.slow
@pytest.mark.parametrize("max_legs, stop_step", [(1, 57), (1, 80), (14, 57)])  # mid-round, and right at a round's end
def test_checkpoint_round_trip_resumes_to_identical_weights(tmp_path, max_legs, stop_step):
    problem = _problem(30, max_legs)
    straight = start_training(problem, TINY, seed=3)
    train_dqn(straight, tmp_path / "straight")
    part = start_training(problem, TINY, seed=3)
    res = train_dqn(part, tmp_path / "resumed", on_step=_interrupt_at(stop_step))
    assert res.interrupted and res.episodes_done < TINY.episodes
    assert (tmp_path / "resumed" / "checkpoint.pt").is_file() and (tmp_path / "resumed" / "model.pt").is_file()
    resumed = load_checkpoint(tmp_path / "resumed" / "checkpoint.pt")
    assert resumed.schedule.episode == res.episodes_done
    assert _same_weights(resumed.online, part.online)
    res2 = train_dqn(resumed, tmp_path / "resumed")
    assert not res2.interrupted and res2.episodes_done == TINY.episodes
    assert _same_weights(resumed.online, straight.online) and _same_weights(resumed.target, straight.target)
    sa, sb = straight.optimizer.state_dict()["state"], resumed.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    assert resumed.history == straight.history and resumed.schedule.updates == straight.schedule.updates
    assert (tmp_path / "straight" / "training.csv").read_text() == (tmp_path / "resumed" / "training.csv").read_text()
    assert resumed.visits.as_dict() == straight.visits.as_dict()


def test_load_checkpoint_rejects_garbage(tmp_path):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(WalkerInputError):
        load_checkpoint(bad)
    with pytest.raises(WalkerInputError):
        load_checkpoint(tmp_path / "missing.pt")


# -- learning -------------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_short_training_walks_farther_than_random(tmp_path):
    random_mean = float(np.mean([random_plan(Problem.make(100), seed=s).distance_x for s in range(20)]))
    assert 3.0 < random_mean < 6.0  # about 4.35
    state = start_training(Problem.make(100), DQNConfig(episodes=32, eval_every=8), seed=0)
    result = train_dqn(state)
    assert result.best_eval_distance > 2 * random_mean
    model = load_model(save_model(state, tmp_path / "model.pt"))
    # the entry point of `walker compare --dqn`: same rollout; a model is tied to its problem
    from gait_search.dqn import play
    assert play(tmp_path / "model.pt", Problem.make(100), 0).distance_x == pytest.approx(result.best_eval_distance,
                                                                                           abs=1e-12)
    with pytest.raises(WalkerInputError, match="another layout"):
        play(tmp_path / "model.pt", Problem.make(100, rules=GaitRules(4, True)), 0)
    sent, distance, breaks = model.rollout(100)
    assert distance == pytest.approx(result.best_eval_distance, abs=1e-12) and breaks == 0
    traj = walker.simulate(commands.step_legs(sent, 14))
    assert traj.distance_x == pytest.approx(distance, abs=1e-12)
    prev = 0
    for t, command in enumerate(sent):  # masks on: never a rule-breaking command
        assert GaitRules().is_legal(traj.gait_states[t], command, prev, 14)
        prev = command


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_greedy_rollouts_replay_through_simulate_at_p_switch_0_8(tmp_path, max_legs):
    """Both heads' evaluation and play draw as walker simulate --seed does: the plan replays exactly."""
    from gait_search.dqn import dqn_plan

    problem = _problem(30, max_legs, p_switch=0.8)
    state = start_training(problem, replace(TINY, episodes=8), seed=2)
    result = train_dqn(state, tmp_path)
    model = load_model(tmp_path / "model.pt")
    assert model.head.name == ("flat" if max_legs == 1 else "branching")
    for seed in (2, 5):
        sent, distance, _ = model.rollout(30, seed=seed)
        states = commands.simulate_commands(sent, params=problem.params, seed=seed)
        assert distance == states[-1, 0] - states[0, 0]
        plan = dqn_plan(model, 30, seed=seed)
        assert plan.distance_x == distance and plan.commands.tolist() == sent
    assert model.rollout(30, seed=2)[1] == result.best_eval_distance  # the training's evaluation seed


TENSORBOARD_TAGS = ("charts/episodic_return", "charts/SPS", "losses/td_loss", "losses/q_values", "eval/distance")


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_tensorboard_flag_writes_cleanrl_tags_read_back_by_tensorboard(cli, tmp_path, max_legs):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, board = tmp_path / "run", tmp_path / "board"
    assert cli("train-dqn", *SMALL, "--max-legs", max_legs, "--out", out, "--no-animation", "--tensorboard",
               board)[0] == 0
    assert not any(p.name.startswith("events.out.tfevents") for p in out.rglob("*"))  # only under DIR
    events = EventAccumulator(str(board)).Reload()
    assert set(TENSORBOARD_TAGS) <= set(events.Tags()["scalars"])
    total_steps = 8 * 40  # 8 episodes of 40 steps (no dead end in 40 steps from these starts)
    for tag in TENSORBOARD_TAGS:
        steps = [e.step for e in events.Scalars(tag)]
        assert steps and steps == sorted(steps) and 0 < steps[-1] <= total_steps, tag
    assert len(returns := events.Scalars("charts/episodic_return")) == 8  # one per episode
    rows = [line.split(",") for line in (out / "training.csv").read_text().splitlines()[1:]]
    assert sorted(e.value for e in returns) == pytest.approx(sorted(float(r[1]) for r in rows), abs=1e-5)
    evals = events.Scalars("eval/distance")
    assert [e.value for e in evals] == pytest.approx([float(r[-1]) for r in rows if r[-1]], abs=1e-5)
    assert [e.step for e in evals] == [160, 320] and all(e.value > 0 for e in events.Scalars("charts/SPS"))


@pytest.mark.slow
def test_without_the_flag_tensorboard_is_neither_imported_nor_written(tmp_path):
    code = ("import sys; from dataclasses import replace; from gait_search.domain import Problem; "
            "from gait_search.dqn import DQNConfig, start_training, train_dqn; "
            f"cfg = DQNConfig(episodes=4, max_steps=20, n_envs=4, learning_starts=40, batch_size=16, eval_every=4); "
            f"train_dqn(start_training(Problem.make(20), cfg, seed=0), {str(tmp_path / 'run')!r}); "
            "bad = [m for m in sys.modules if m.startswith('tensorboard') or m == 'torch.utils.tensorboard']; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["checkpoint.pt", "model.pt", "run", "training.csv",
                                                           "training.png"]


def test_tensorboard_into_a_file_is_refused_before_any_output(cli, tmp_path):
    (a_file := tmp_path / "board").write_text("")
    line = assert_one_line_error(*cli("train-dqn", *SMALL, "--out", tmp_path / "o", "--tensorboard", a_file))
    assert "--tensorboard" in line and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_compile_notice_only_when_numba_has_no_cached_kernels(tmp_path):
    check = "from walker import kernel_cache; print(not kernel_cache.is_warm())  # train-dqn's compile_notice"
    cold = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})  # an empty numba cache
    assert cold.stdout.strip() == "True", cold.stderr
    # once the env has stepped (compiling and caching the kernels if need be) the cache is warm
    step = "import numpy as np, walker.env; e = walker.env.EuplotesVectorEnv(2); e.reset(seed=0); e.step([0, 0])"
    warm = subprocess.run([sys.executable, "-c", f"{step}; {check}"], capture_output=True, text=True)
    assert warm.stdout.strip() == "False", warm.stderr


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_study_penalty_mode_trains_unmasked(max_legs):
    state = start_training(_problem(30, max_legs), replace(TINY, episodes=4, masked=False, penalty=5.0), seed=0)
    train_dqn(state)
    assert state.env.core.penalty == 5.0
    assert (state.buffer.reward[:len(state.buffer)] < -4).any()  # random play broke rules and paid


# -- CLI ---------------------------------------------------------------------------------------------------------

SMALL = ["--episodes", "8", "--max-steps", "40", "--n-envs", "4", "--eval-every", "4", "--eval-steps", "20",
         "--learning-starts", "100", "--batch-size", "32", "--train-every", "4", "--checkpoint-every", "4"]


def _result(path: Path) -> dict:
    return {k: v for k, v in json.loads((path / "result.json").read_text()).items() if k != "search_seconds"}


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_train_dqn_writes_everything_and_play_dqn_reproduces_it(cli, tmp_path, max_legs):
    """What --help promises is written, for both heads; play-dqn and compare --dqn read the model."""
    out = tmp_path / "run"
    rc, stdout, err = cli("train-dqn", *SMALL, "--max-legs", max_legs, "--seed", "2", "--out", out)
    assert rc == 0, err
    assert "dqn: 8/8 episodes" in stdout and "distance_x" in stdout
    for name in ("model.pt", "checkpoint.pt", "training.csv", "training.png", "visited_states.png", "result.json",
                 "sequence.txt", "coordinates.csv", "animation.gif"):
        assert (out / name).is_file(), name
    rows = (out / "training.csv").read_text().splitlines()
    assert rows[0] == "episode,return,loss,epsilon,eval_distance" and len(rows) == 9
    assert rows[4].split(",")[-1] != "" and rows[3].split(",")[-1] == ""
    result = _result(out)
    assert result["planner"] == "dqn" and result["steps"] == 20 and result["extras"]["rule_breaks"] == 0
    assert result["distance_x"] == pytest.approx(load_model(out / "model.pt").meta["best_eval_distance"])

    play = tmp_path / "play"
    rc, stdout, err = cli("play-dqn", out / "model.pt", "--steps", "20", "--out", play, "--no-animation")
    assert rc == 0, err
    assert _result(play) == result
    for name in ("sequence.txt", "coordinates.csv"):
        assert (play / name).read_bytes() == (out / name).read_bytes()
    assert not (play / "animation.gif").exists()

    from gait_search.dqn import play
    assert play(out / "model.pt", _problem(20, max_legs), 2).distance_x == result["distance_x"]  # compare --dqn

    # same seed, same model and files
    again = tmp_path / "again"
    assert cli("train-dqn", *SMALL, "--max-legs", max_legs, "--seed", "2", "--out", again, "--no-animation")[0] == 0
    assert _result(again) == result
    assert (again / "training.csv").read_bytes() == (out / "training.csv").read_bytes()
    assert _same_weights(load_model(again / "model.pt").net, load_model(out / "model.pt").net)


@pytest.mark.slow
@pytest.mark.parametrize("max_legs", CAPS)
def test_ctrl_c_checkpoints_and_resume_continues_identically(cli, tmp_path, monkeypatch, max_legs):
    straight = tmp_path / "straight"
    assert cli("train-dqn", *SMALL, "--max-legs", max_legs, "--out", straight, "--no-animation")[0] == 0

    import gait_search.dqn as dqn

    def interrupted_train(state, out_dir=None, progress=None, on_step=None, tensorboard=None):
        return train_dqn(state, out_dir, progress, on_step=_interrupt_at(50), tensorboard=tensorboard)

    monkeypatch.setattr(dqn, "train_dqn", interrupted_train)
    part = tmp_path / "part"
    rc, stdout, err = cli("train-dqn", *SMALL, "--max-legs", max_legs, "--out", part, "--no-animation")
    assert rc == 130 and "interrupted" in stdout
    for name in ("checkpoint.pt", "model.pt", "training.csv", "training.png", "result.json"):
        assert (part / name).is_file(), name
    monkeypatch.setattr(dqn, "train_dqn", train_dqn)
    rc, stdout, err = cli("train-dqn", "--resume", part, "--no-animation")
    assert rc == 0, err
    assert (part / "training.csv").read_bytes() == (straight / "training.csv").read_bytes()
    assert _same_weights(load_model(part / "model.pt").net, load_model(straight / "model.pt").net)
    assert _result(part) == _result(straight)


@pytest.mark.slow
def test_every_option_is_honoured_at_every_cap_and_the_folder_names_the_real_episodes(cli, tmp_path, monkeypatch):
    """The defaults of five settings differ with --max-legs > 1; options given (even at the one-leg
    default) are kept, and the default folder name counts the episodes really trained."""
    monkeypatch.chdir(tmp_path)
    fast = ["--max-steps", "2", "--eval-steps", "3", "--no-animation", "--max-legs", "14"]
    assert cli("train-dqn", *fast, "--hidden", "128,128", "--eval-every", "10")[0] == 0
    (run,) = (tmp_path / "outputs").iterdir()
    assert run.name == "dqn_larson14_k14_episodes200_seed0"  # the several-legs default, trained in full
    meta = load_model(run / "model.pt").meta
    assert meta["config"]["hidden"] == [128, 128] and meta["config"]["eval_every"] == 10
    assert meta["config"]["max_steps"] == 2 and meta["episodes_done"] == 200
    assert (run / "training.csv").read_text().count("\n") == 201
    from gait_search.dqn.config import head_name

    branching, flat = head_name(14, GaitRules(max_legs=14)), head_name(14, GaitRules())
    assert (flat, branching) == ("flat", "branching")
    assert DQNConfig.for_head(branching).hidden == (256, 256) and DQNConfig.for_head(flat) == DQNConfig()
    assert DQNConfig.for_head(branching, episodes=500, hidden=(128, 128)).episodes == 500


@pytest.mark.parametrize("argv", [
    ["train-dqn", "--episodes", "0"],
    ["train-dqn", "--max-steps", "0"],
    ["train-dqn", "--gamma", "2"],
    ["train-dqn", "--hidden", "128,x"],
    ["train-dqn", "--resume", "/nonexistent/run"],
    ["play-dqn", "/nonexistent/model.pt"],
    ["play-dqn", "GARBAGE"],
    ["play-dqn", "DIR"],
    ["play-dqn", "GARBAGE", "--steps", "0"],
])
def test_bad_options_exit_2_with_one_line(cli, tmp_path, argv):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00\x01 definitely not torch")
    argv = [str(garbage) if a == "GARBAGE" else str(tmp_path) if a == "DIR" else a for a in argv]
    if argv[0] == "train-dqn":
        argv += ["--out", str(tmp_path / "o")]
    assert_one_line_error(*cli(*argv))


def test_torch_is_imported_only_by_the_dqn_package():
    # the CLI reads the torch-free gait_search.dqn.config for its options; nothing of torch may load
    code = ("import sys, walker, gait_search.cli, walker.env, gait_search.domain, gait_search.results, "
            "gait_search.dqn, gait_search.dqn.buffer, gait_search.plan; "
            "bad = [m for m in sys.modules if m == 'torch' or m.startswith('torch.') or "
            "m.startswith('gait_search.dqn.') and m not in ('gait_search.dqn.config', 'gait_search.dqn.buffer')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert proc.returncode == 0, proc.stdout + proc.stderr
