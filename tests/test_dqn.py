"""The masked Double DQN (gait_search.dqn) and ``walker train-dqn`` / ``play-dqn``."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import torch  # noqa: E402,F401  (the test command installs torch; never skip the DQN tests)

from gait_search.baselines import random_plan  # noqa: E402
from gait_search.domain import Problem  # noqa: E402
from gait_search.dqn import (DQNConfig, DQNTrainer, load_model, masked_greedy, td_targets)  # noqa: E402
from walker.errors import WalkerInputError  # noqa: E402
from walker.gait import GaitRules, encode  # noqa: E402
import walker  # noqa: E402

from conftest import assert_one_line_error  # noqa: E402

TINY = DQNConfig(episodes=12, max_steps=40, n_envs=4, batch_size=32, buffer_size=2_000, learning_starts=100,
                 train_every=4, target_update=20, eval_every=4, eval_steps=30, checkpoint_every=4)


def _weights(module) -> list[np.ndarray]:
    return [v.detach().numpy().copy() for v in module.state_dict().values()]


def _same_weights(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(_weights(a), _weights(b)))


# -- pieces ------------------------------------------------------------------------------------------------

def test_config_defaults_are_the_study_network_and_validate():
    cfg = DQNConfig()
    assert cfg.hidden == (128, 128) and cfg.episodes == 500 and cfg.double and cfg.masked
    assert cfg.epsilon(0) == 1.0 and cfg.epsilon(499) == pytest.approx(0.05)
    eps = [cfg.epsilon(e) for e in range(500)]
    assert np.allclose(np.diff(eps), eps[1] - eps[0])  # linear
    assert replace(cfg, epsilon_decay_episodes=100).epsilon(200) == pytest.approx(0.05)
    for bad in ({"episodes": 0}, {"gamma": 1.5}, {"hidden": ()}, {"batch_size": 0}, {"learning_rate": 0},
                {"random_start": 2.0}):
        with pytest.raises(WalkerInputError):
            DQNConfig(**bad)
    assert DQNConfig.from_dict(cfg.to_dict()) == cfg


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


def test_exploration_and_training_obey_the_mask():
    trainer = DQNTrainer(Problem.make(30), replace(TINY, episodes=4), seed=1)
    trainer.train()
    buf = trainer.buffer
    n = len(buf)
    assert n == 4 * 40
    # replay the stored transitions: every action was legal in the state it was taken in
    obs, act = buf.obs[:n], buf.action[:n]
    modes = obs[:, :14].astype(int)
    prev = obs[:, 44:58].argmax(1)
    had_prev = obs[:, 44:58].any(1)
    for m, a, p, hp in zip(modes, act, prev, had_prev):
        assert GaitRules().is_legal(encode(m), int(p) + 1 if hp else None, int(a) + 1, 14)


# -- reproducibility ------------------------------------------------------------------------------------------

def test_same_seed_same_first_1000_transitions_and_same_weights():
    cfg = replace(TINY, episodes=28, eval_every=14)
    a, b, c = (DQNTrainer(Problem.make(30), cfg, seed=s) for s in (7, 7, 8))
    for t in (a, b, c):
        t.train()
    assert a.total_steps >= 1000
    for field in ("obs", "action", "reward", "next_obs", "next_mask"):
        assert np.array_equal(getattr(a.buffer, field)[:1000], getattr(b.buffer, field)[:1000])
    assert not np.array_equal(a.buffer.obs[:1000], c.buffer.obs[:1000])
    assert _same_weights(a.online, b.online) and _same_weights(a.target, b.target)
    assert not _same_weights(a.online, c.online)
    assert a.history == b.history


def _interrupt_at(step_index):
    def on_step(trainer):
        on_step.calls += 1
        if on_step.calls == step_index:
            signal.raise_signal(signal.SIGINT)  # the real Ctrl-C path: a flag polled at step boundaries
    on_step.calls = 0
    return on_step


@pytest.mark.parametrize("stop_step", [57, 80])  # mid-round, and right at the end of a round (2 x 40 steps)
def test_checkpoint_round_trip_resumes_to_identical_weights(tmp_path, stop_step):
    problem = Problem.make(30)
    straight = DQNTrainer(problem, TINY, seed=3)
    straight.train(tmp_path / "straight")
    part = DQNTrainer(problem, TINY, seed=3)
    res = part.train(tmp_path / "resumed", on_step=_interrupt_at(stop_step))
    assert res.interrupted and res.episodes_done < TINY.episodes
    assert (tmp_path / "resumed" / "checkpoint.pt").is_file() and (tmp_path / "resumed" / "model.pt").is_file()
    resumed = DQNTrainer.load_checkpoint(tmp_path / "resumed" / "checkpoint.pt")
    assert resumed.episode == res.episodes_done
    assert _same_weights(resumed.online, part.online)
    res2 = resumed.train(tmp_path / "resumed")
    assert not res2.interrupted and res2.episodes_done == TINY.episodes
    assert _same_weights(resumed.online, straight.online) and _same_weights(resumed.target, straight.target)
    sa, sb = straight.optimizer.state_dict()["state"], resumed.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    assert resumed.history == straight.history and resumed.updates == straight.updates
    assert (tmp_path / "straight" / "training.csv").read_text() == (tmp_path / "resumed" / "training.csv").read_text()
    assert resumed.visits() == straight.visits()


def test_load_checkpoint_rejects_garbage(tmp_path):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(WalkerInputError):
        DQNTrainer.load_checkpoint(bad)
    with pytest.raises(WalkerInputError):
        DQNTrainer.load_checkpoint(tmp_path / "missing.pt")


# -- learning -------------------------------------------------------------------------------------------------

def test_short_training_walks_farther_than_random(tmp_path):
    random_mean = float(np.mean([random_plan(Problem.make(100), seed=s).distance_x for s in range(20)]))
    assert 3.0 < random_mean < 6.0  # about 4.35
    trainer = DQNTrainer(Problem.make(100), DQNConfig(episodes=32, eval_every=8), seed=0)
    result = trainer.train()
    assert result.best_eval_distance > 2 * random_mean
    model = load_model(trainer.save_model(tmp_path / "model.pt"))
    # the entry point of `walker compare --dqn`: same rollout; a model is tied to its problem
    from gait_search.dqn import play
    assert play(tmp_path / "model.pt", Problem.make(100), 0).distance_x == pytest.approx(result.best_eval_distance,
                                                                                           abs=1e-12)
    with pytest.raises(WalkerInputError, match="another layout"):
        play(tmp_path / "model.pt", Problem.make(100, rules=GaitRules(4, True)), 0)
    legs, distance, breaks = model.rollout(100)
    assert distance == pytest.approx(result.best_eval_distance, abs=1e-12) and breaks == 0
    traj = walker.simulate(legs)
    assert traj.distance_x == pytest.approx(distance, abs=1e-12)
    prev = None
    for t, leg in enumerate(legs):  # masks on: never a rule-breaking command
        assert GaitRules().is_legal(traj.gait_states[t], prev, leg, 14)
        prev = leg


def test_tensorboard_scalars_when_available(tmp_path, monkeypatch):
    import gait_search.dqn as dqn

    logged = []

    class Writer:
        def add_scalar(self, tag, value, step):
            logged.append((tag, step))

        def close(self):
            logged.append(("closed", None))

    monkeypatch.setattr(dqn, "_tensorboard", lambda out: Writer())
    DQNTrainer(Problem.make(30), replace(TINY, episodes=8), seed=0).train(tmp_path)
    tags = {tag for tag, _ in logged}
    assert {"train/return", "train/loss", "train/epsilon", "eval/distance", "closed"} <= tags
    assert sorted(step for tag, step in logged if tag == "eval/distance") == [4, 8]


def test_study_penalty_mode_trains_unmasked():
    trainer = DQNTrainer(Problem.make(30), replace(TINY, episodes=4, masked=False, penalty=5.0), seed=0)
    trainer.train()
    assert trainer.env.core.penalty == 5.0
    assert (trainer.buffer.reward[:len(trainer.buffer)] < -4).any()  # random play broke rules and paid


# -- CLI ---------------------------------------------------------------------------------------------------------

SMALL = ["--episodes", "8", "--max-steps", "40", "--n-envs", "4", "--eval-every", "4", "--eval-steps", "20",
         "--learning-starts", "100", "--batch-size", "32", "--train-every", "4", "--checkpoint-every", "4"]


def _result(path: Path) -> dict:
    data = json.loads((path / "result.json").read_text())
    data.pop("search_seconds")
    return data


def test_train_dqn_writes_everything_and_play_dqn_reproduces_it(cli, tmp_path):
    out = tmp_path / "run"
    rc, stdout, err = cli("train-dqn", *SMALL, "--seed", "2", "--out", out)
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

    # same seed, same model and files
    again = tmp_path / "again"
    assert cli("train-dqn", *SMALL, "--seed", "2", "--out", again, "--no-animation")[0] == 0
    assert _result(again) == result
    assert (again / "training.csv").read_bytes() == (out / "training.csv").read_bytes()
    assert _same_weights(load_model(again / "model.pt").net, load_model(out / "model.pt").net)


def test_ctrl_c_checkpoints_and_resume_continues_identically(cli, tmp_path, monkeypatch):
    straight = tmp_path / "straight"
    assert cli("train-dqn", *SMALL, "--out", straight, "--no-animation")[0] == 0

    original = DQNTrainer.train

    def interrupted_train(self, out_dir=None, progress=None, on_step=None):
        return original(self, out_dir, progress, on_step=_interrupt_at(50))

    monkeypatch.setattr(DQNTrainer, "train", interrupted_train)
    part = tmp_path / "part"
    rc, stdout, err = cli("train-dqn", *SMALL, "--out", part, "--no-animation")
    assert rc == 130 and "interrupted" in stdout
    for name in ("checkpoint.pt", "model.pt", "training.csv", "training.png", "result.json"):
        assert (part / name).is_file(), name
    monkeypatch.setattr(DQNTrainer, "train", original)
    rc, stdout, err = cli("train-dqn", "--resume", part, "--no-animation")
    assert rc == 0, err
    assert (part / "training.csv").read_bytes() == (straight / "training.csv").read_bytes()
    assert _same_weights(load_model(part / "model.pt").net, load_model(straight / "model.pt").net)
    assert _result(part) == _result(straight)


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


def test_torch_is_imported_only_by_the_dqn_module():
    code = ("import sys, walker, gait_search.cli, walker.env, gait_search.domain, gait_search.results, "
            "gait_search.replay, gait_search.plan; "
            "bad = [m for m in ('torch', 'gait_search.dqn') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert proc.returncode == 0, proc.stdout + proc.stderr
