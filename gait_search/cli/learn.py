"""Learning commands: ``walker train-dqn`` and ``walker play-dqn``.

Torch and the trainer load inside the commands only, so ``walker --help`` stays fast and torch-free.
"""

from pathlib import Path
from typing import Annotated, Optional

import typer

from gait_search.cli import app
from gait_search.cli.common import physics_options, rules_options
from gait_search.cli.search import summary, write_plan_folder

_L = "Learning"
_R = "Run"


def _check(cond: bool, message: str) -> None:
    from walker.errors import WalkerInputError

    if not cond:
        raise WalkerInputError(message)


def _hidden(text: str) -> tuple[int, ...]:
    from gait_search.cli.common import parse_int_list

    sizes = parse_int_list(text, "--hidden")
    _check(len(sizes) > 0 and all(s >= 1 for s in sizes), f"--hidden must list positive layer sizes, not {text!r}")
    return tuple(sizes)


def _write_rollout(model, out: Path, steps: int, seed, animation: bool, fps: int):
    """Greedy rollout of a loaded model -> the planner result folder."""
    from gait_search.dqn import dqn_plan

    plan = dqn_plan(model, steps, seed=model.meta.get("seed", 0) if seed is None else seed)
    write_plan_folder(plan, out, animation, fps)
    return plan


@app.command("train-dqn")
@physics_options
@rules_options
def train_dqn(
    episodes: Annotated[Optional[int], typer.Option(
        help="Training episodes (default 500; with --resume: the checkpoint's).", rich_help_panel=_R)] = None,
    max_steps: Annotated[int, typer.Option(help="Steps per training episode.", rich_help_panel=_R)] = 200,
    seed: Annotated[int, typer.Option(help="Seed of torch, the envs, exploration and replay (same seed, same "
                                           "model and files).", rich_help_panel=_R)] = 0,
    out: Annotated[Optional[Path], typer.Option(
        help="Result folder (default: a new folder under outputs/; with --resume: the resumed folder).",
        rich_help_panel=_R)] = None,
    resume: Annotated[Optional[Path], typer.Option(
        help="Continue the training saved in this folder from its checkpoint.pt; its settings are used "
             "(of the options here only --episodes, --out and the drawing options count).",
        rich_help_panel=_R)] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Allow --out to hold a previous run.",
                                            rich_help_panel=_R)] = False,
    eval_every: Annotated[int, typer.Option(help="Greedy evaluation every this many episodes.",
                                            rich_help_panel=_R)] = 10,
    eval_steps: Annotated[int, typer.Option(help="Steps of the greedy evaluation and of the final rollout.",
                                            rich_help_panel=_R)] = 100,
    checkpoint_every: Annotated[int, typer.Option(help="Checkpoint every this many episodes (and on Ctrl-C).",
                                                  rich_help_panel=_R)] = 50,
    no_animation: Annotated[bool, typer.Option("--no-animation", help="Skip animation.gif.",
                                               rich_help_panel=_R)] = False,
    fps: Annotated[int, typer.Option(help="Animation frames per second.", rich_help_panel=_R)] = 10,
    hidden: Annotated[str, typer.Option(help="Hidden layer sizes (ReLU).", rich_help_panel=_L)] = "128,128",
    gamma: Annotated[float, typer.Option(help="Discount.", rich_help_panel=_L)] = 0.7,
    lr: Annotated[float, typer.Option("--lr", help="Adam learning rate.", rich_help_panel=_L)] = 1e-3,
    batch_size: Annotated[int, typer.Option(help="Transitions per gradient step.", rich_help_panel=_L)] = 64,
    buffer_size: Annotated[int, typer.Option(help="Replay buffer capacity.", rich_help_panel=_L)] = 50_000,
    learning_starts: Annotated[int, typer.Option(help="Transitions stored before learning starts.",
                                                 rich_help_panel=_L)] = 1_000,
    train_every: Annotated[int, typer.Option(help="Environment steps per gradient step.", rich_help_panel=_L)] = 8,
    target_update: Annotated[int, typer.Option(help="Gradient steps between target-network copies.",
                                               rich_help_panel=_L)] = 250,
    double: Annotated[bool, typer.Option("--double/--no-double", help="Double DQN targets.",
                                         rich_help_panel=_L)] = True,
    reward_scale: Annotated[float, typer.Option(help="Reward multiplier for learning (reports stay raw).",
                                                rich_help_panel=_L)] = 10.0,
    epsilon_start: Annotated[float, typer.Option(help="Initial epsilon.", rich_help_panel=_L)] = 1.0,
    epsilon_end: Annotated[float, typer.Option(help="Final epsilon.", rich_help_panel=_L)] = 0.05,
    epsilon_decay_episodes: Annotated[Optional[int], typer.Option(
        help="Episodes of the linear epsilon decay (default: all).", rich_help_panel=_L)] = None,
    n_envs: Annotated[int, typer.Option(help="Walkers stepped together (batched env).", rich_help_panel=_L)] = 8,
    random_start: Annotated[float, typer.Option(help="Fraction of episodes from random modes.",
                                                rich_help_panel=_L)] = 0.5,
    random_heading: Annotated[float, typer.Option(help="Random episodes start at a heading in [-a, a] (rad).",
                                                  rich_help_panel=_L)] = 0.0,
    noop: Annotated[bool, typer.Option("--noop/--no-noop", help="Add the no-op action.", rich_help_panel=_L)] = False,
    masked: Annotated[bool, typer.Option("--masked/--unmasked", help="Gait rules as an action mask; --unmasked "
                                         "trains the study's way, with --penalty.", rich_help_panel=_L)] = True,
    penalty: Annotated[float, typer.Option(help="Penalty of a rule-breaking step when --unmasked (study: 5).",
                                           rich_help_panel=_L)] = 5.0,
    threads: Annotated[int, typer.Option(help="Torch CPU threads.", rich_help_panel=_L)] = 1,
    *, geometry, params, rules,
):
    """Train a masked Double DQN to walk; model.pt is the network of the best greedy evaluation.

    Writes model.pt, checkpoint.pt, training.csv, training.png and visited_states.png.

    For the greedy rollout of model.pt: result.json, sequence.txt, coordinates.csv and the pictures, as walker mcts.

    Ctrl-C checkpoints and writes everything so far; --resume DIR continues.
    """
    from walker.errors import WalkerInputError
    from gait_search.results import prepare_out_dir

    _check(episodes is None or episodes >= 1, f"--episodes must be >= 1, not {episodes}")
    for name, value in (("--max-steps", max_steps), ("--eval-every", eval_every), ("--eval-steps", eval_steps),
                        ("--checkpoint-every", checkpoint_every), ("--fps", fps), ("--batch-size", batch_size),
                        ("--buffer-size", buffer_size), ("--train-every", train_every),
                        ("--target-update", target_update), ("--n-envs", n_envs), ("--threads", threads)):
        _check(value >= 1, f"{name} must be >= 1, not {value}")
    _check(learning_starts >= 0, f"--learning-starts must be >= 0, not {learning_starts}")
    _check(0.0 <= gamma <= 1.0, f"--gamma must lie in [0, 1], not {gamma}")
    _check(0.0 <= random_start <= 1.0, f"--random-start must lie in [0, 1], not {random_start}")
    _check(lr > 0, f"--lr must be > 0, not {lr}")
    _check(epsilon_decay_episodes is None or epsilon_decay_episodes >= 1,
           f"--epsilon-decay-episodes must be >= 1, not {epsilon_decay_episodes}")

    if resume is not None:
        ckpt = Path(resume) / "checkpoint.pt"
        if not ckpt.is_file():
            raise WalkerInputError(f"--resume {resume}: no checkpoint.pt there")
        target = Path(out) if out is not None else Path(resume)
        same = target.resolve() == Path(resume).resolve()
        out_dir = prepare_out_dir(target, "", overwrite or same)
    else:
        label = f"dqn_episodes{episodes or 500}_seed{seed}"
        out_dir = prepare_out_dir(out, label, overwrite)

    from gait_search.domain import Problem
    from gait_search.dqn import DQNConfig, DQNTrainer, load_model, plot_visits
    from gait_search.cli.progress import progress_bar

    if resume is not None:
        trainer = DQNTrainer.load_checkpoint(ckpt, episodes)
    else:
        config = DQNConfig(
            episodes=episodes or 500, max_steps=max_steps, hidden=_hidden(hidden), gamma=gamma, learning_rate=lr,
            batch_size=batch_size, buffer_size=buffer_size, learning_starts=learning_starts, train_every=train_every,
            target_update=target_update, double=double, reward_scale=reward_scale, epsilon_start=epsilon_start,
            epsilon_end=epsilon_end, epsilon_decay_episodes=epsilon_decay_episodes, n_envs=n_envs,
            random_start=random_start, random_heading=random_heading, noop=noop, masked=masked, penalty=penalty,
            eval_every=eval_every, eval_steps=eval_steps, checkpoint_every=checkpoint_every, threads=threads)
        trainer = DQNTrainer(Problem.make(eval_steps, geometry, params, rules), config, seed)
    cfg = trainer.config
    with progress_bar("train-dqn", total=cfg.episodes) as update:
        update(trainer.episode, cfg.episodes, info="")
        result = trainer.train(out_dir, progress=lambda done, total, info: update(done, total, info=info))
    n = trainer.problem.n_cirri
    visits = result.visits
    plot_visits(visits, n, out_dir / "visited_states.png", min_attached=trainer.problem.rules.min_attached)
    plan = _write_rollout(load_model(out_dir / "model.pt"), out_dir, cfg.eval_steps, trainer.seed,
                          animation=not no_animation and not result.interrupted, fps=fps)
    best = (f"best eval {result.best_eval_distance:.4f} at episode {result.best_episode}"
            if result.best_eval_distance > float("-inf") else "no evaluation yet")
    print(f"dqn: {result.episodes_done}/{cfg.episodes} episodes in {result.seconds:.1f} s ({best}, "
          f"{len(visits)} of {1 << n} gait states visited); greedy rollout {summary(plan)} -> {out_dir}"
          + (f" [interrupted: checkpoint saved, continue with --resume {out_dir}]" if result.interrupted else ""))
    if result.interrupted:
        raise typer.Exit(130)


@app.command("play-dqn")
def play_dqn(
    model: Annotated[Path, typer.Argument(help="A model.pt written by walker train-dqn.")],
    steps: Annotated[int, typer.Option(help="Steps of the greedy rollout.")] = 100,
    seed: Annotated[Optional[int], typer.Option(
        help="Seed of failed toggles when p_switch < 1 (default: the model's training seed).")] = None,
    out: Annotated[Optional[Path], typer.Option(help="Result folder (default: a new folder under outputs/).")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Allow --out to hold a previous run.")] = False,
    no_animation: Annotated[bool, typer.Option("--no-animation", help="Skip animation.gif.")] = False,
    fps: Annotated[int, typer.Option(help="Animation frames per second.")] = 10,
):
    """Roll out a trained DQN greedily (gait rules on) and write its result folder."""
    from gait_search.results import prepare_out_dir

    _check(steps >= 1, f"--steps must be >= 1, not {steps}")
    _check(fps >= 1, f"--fps must be >= 1, not {fps}")
    from gait_search.dqn import load_model

    loaded = load_model(model)  # a bad file fails before any folder is made
    out_dir = prepare_out_dir(out, f"dqn_play_{Path(model).parent.name or 'model'}_steps{steps}", overwrite)
    plan = _write_rollout(loaded, out_dir, steps, seed, animation=not no_animation, fps=fps)
    print(f"dqn: {summary(plan)} -> {out_dir}")
