"""Learning commands: ``walker train-dqn`` and ``walker play-dqn``.

The options of ``train-dqn`` are the fields of :class:`gait_search.dqn.DQNConfig`: their defaults
and help text come from there, and so does their validation (building the config checks it).
Five settings have other defaults for the branching head, ``--max-legs K > 1`` (``HEAD_DEFAULTS``);
those options default to "not given", so an option given explicitly is always honoured.
Torch and the trainer load inside the commands only (``gait_search.dqn.config`` is torch-free), so
``walker --help`` stays fast and torch-free.
"""

from pathlib import Path
from typing import Annotated, Optional

import typer

from gait_search.cli import app
from gait_search.cli.common import physics_options, rules_options
from gait_search.cli.search import summary, write_plan_folder
from gait_search.dqn.config import BRANCHING_HEAD, HEAD_DEFAULTS, DQNConfig, head_name, option
from gait_search.setting_fields import help_of

_L = "Learning"
_R = "Run"
_DEFAULT = DQNConfig()


def _setting(name: str, panel: str = _L, *decls: str, note: str = ""):
    """The typer option of DQN setting ``name`` (its help text from :class:`DQNConfig`; a setting whose
    default depends on ``--max-legs`` states both defaults)."""
    if name in HEAD_DEFAULTS[BRANCHING_HEAD] and not note:
        note = f" \\[default: {_shown(getattr(_DEFAULT, name))}; with --max-legs > 1: " \
               f"{_shown(HEAD_DEFAULTS[BRANCHING_HEAD][name])}]"
    return typer.Option(*(decls or (option(name),)), help=help_of(DQNConfig, name) + note, rich_help_panel=panel)


def _shown(value) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


def _check(cond: bool, message: str) -> None:
    from walker.errors import WalkerInputError

    if not cond:
        raise WalkerInputError(message)


def _hidden(text: str) -> tuple[int, ...]:
    from gait_search.cli.common import parse_int_list

    return tuple(parse_int_list(text, "--hidden"))  # DQNConfig checks the sizes


def _tensorboard_dir(path: Path) -> Path:
    """``--tensorboard DIR`` checked before anything is written: tensorboard installed, DIR not a file."""
    import importlib.util

    _check(importlib.util.find_spec("tensorboard") is not None,
           "--tensorboard needs the tensorboard package (pip install tensorboard, or the walker[learn] extra)")
    _check(not path.exists() or path.is_dir(), f"--tensorboard {path}: is a file, not a folder")
    return path


def _write_rollout(model, out: Path, steps: int, seed, animation: bool, fps: int):
    """Greedy rollout of a loaded model -> the planner result folder."""
    from gait_search.dqn import dqn_plan

    plan = dqn_plan(model, steps, seed=model.meta.get("seed", 0) if seed is None else seed)
    write_plan_folder(plan, out, animation, fps)
    return plan


@app.command("train-dqn")
@physics_options
@rules_options
def train_dqn_command(
    episodes: Annotated[Optional[int], _setting(
        "episodes", _R, note=f" \\[default: {_DEFAULT.episodes}; with --max-legs > 1: "
                             f"{HEAD_DEFAULTS[BRANCHING_HEAD]['episodes']}; with --resume: the checkpoint's]")] = None,
    max_steps: Annotated[Optional[int], _setting("max_steps", _R)] = None,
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
    eval_every: Annotated[Optional[int], _setting("eval_every", _R)] = None,
    eval_steps: Annotated[int, _setting("eval_steps", _R)] = _DEFAULT.eval_steps,
    checkpoint_every: Annotated[int, _setting("checkpoint_every", _R)] = _DEFAULT.checkpoint_every,
    no_animation: Annotated[bool, typer.Option("--no-animation", help="Skip animation.gif.",
                                               rich_help_panel=_R)] = False,
    fps: Annotated[int, typer.Option(help="Animation frames per second.", rich_help_panel=_R)] = 10,
    hidden: Annotated[Optional[str], _setting("hidden")] = None,
    gamma: Annotated[float, _setting("gamma")] = _DEFAULT.gamma,
    lr: Annotated[float, _setting("learning_rate")] = _DEFAULT.learning_rate,
    lr_end: Annotated[Optional[float], _setting("learning_rate_end")] = _DEFAULT.learning_rate_end,
    batch_size: Annotated[int, _setting("batch_size")] = _DEFAULT.batch_size,
    buffer_size: Annotated[int, _setting("buffer_size")] = _DEFAULT.buffer_size,
    learning_starts: Annotated[int, _setting("learning_starts")] = _DEFAULT.learning_starts,
    train_every: Annotated[int, _setting("train_every")] = _DEFAULT.train_every,
    n_step: Annotated[int, _setting("n_step")] = _DEFAULT.n_step,
    target_update: Annotated[int, _setting("target_update")] = _DEFAULT.target_update,
    tau: Annotated[float, _setting("tau")] = _DEFAULT.tau,
    double: Annotated[bool, _setting("double", _L, "--double/--no-double")] = _DEFAULT.double,
    reward_scale: Annotated[float, _setting("reward_scale")] = _DEFAULT.reward_scale,
    epsilon_start: Annotated[float, _setting("epsilon_start")] = _DEFAULT.epsilon_start,
    epsilon_end: Annotated[float, _setting("epsilon_end")] = _DEFAULT.epsilon_end,
    epsilon_decay_episodes: Annotated[Optional[int], _setting("epsilon_decay_episodes")] = None,
    n_envs: Annotated[int, _setting("n_envs")] = _DEFAULT.n_envs,
    random_start: Annotated[float, _setting("random_start")] = _DEFAULT.random_start,
    random_heading: Annotated[float, _setting("random_heading")] = _DEFAULT.random_heading,
    noop: Annotated[bool, _setting("noop", _L, "--noop/--no-noop")] = _DEFAULT.noop,
    masked: Annotated[bool, _setting("masked", _L, "--masked/--unmasked")] = _DEFAULT.masked,
    penalty: Annotated[float, _setting("penalty")] = _DEFAULT.penalty,
    threads: Annotated[int, _setting("threads")] = _DEFAULT.threads,
    tensorboard: Annotated[Optional[Path], typer.Option(
        help="Write TensorBoard scalars (CleanRL's tags, against env steps) to this folder; "
             "watch with: tensorboard --logdir DIR. Default: none written.", rich_help_panel=_R)] = None,
    *, geometry, params, rules,
):
    """Train a masked Double DQN to walk; model.pt is the network of the best greedy evaluation.

    One leg per command (the default): one Q-value per leg. With --max-legs K > 1: an
    action-branching network (one two-output branch per leg) that decodes legal commands of up to
    K legs. Both write model.pt, checkpoint.pt, training.csv, training.png and visited_states.png.

    For the greedy rollout of model.pt: result.json, sequence.txt, coordinates.csv and the pictures, as walker mcts.

    Ctrl-C checkpoints and writes everything so far; --resume DIR continues. --tensorboard DIR logs
    charts/episodic_return, charts/SPS, losses/td_loss, losses/q_values and eval/distance.
    """
    from gait_search.cli.common import check_seed
    from gait_search.results import prepare_out_dir

    _check(fps >= 1, f"--fps must be >= 1, not {fps}")
    check_seed(seed)
    given = {"episodes": episodes, "max_steps": max_steps, "eval_every": eval_every,
             "hidden": None if hidden is None else _hidden(hidden), "epsilon_decay_episodes": epsilon_decay_episodes}
    config = DQNConfig.for_head(  # checks every option, also with --resume (where the checkpoint's are used)
        head_name(geometry.n_cirri, rules), **{k: v for k, v in given.items() if v is not None}, gamma=gamma,
        learning_rate=lr, learning_rate_end=lr_end, batch_size=batch_size, buffer_size=buffer_size,
        learning_starts=learning_starts, train_every=train_every, n_step=n_step, target_update=target_update,
        tau=tau, double=double, reward_scale=reward_scale, epsilon_start=epsilon_start, epsilon_end=epsilon_end,
        n_envs=n_envs, random_start=random_start, random_heading=random_heading, noop=noop, masked=masked,
        penalty=penalty, eval_steps=eval_steps, checkpoint_every=checkpoint_every, threads=threads)

    board_dir = _tensorboard_dir(Path(tensorboard)) if tensorboard is not None else None
    if resume is not None:
        ckpt = Path(resume) / "checkpoint.pt"
        _check(ckpt.is_file(), f"--resume {resume}: no checkpoint.pt there")
        target = Path(out) if out is not None else Path(resume)
        same = target.resolve() == Path(resume).resolve()
        out_dir = prepare_out_dir(target, "", overwrite or same)
    else:
        from gait_search.naming import folder_name

        out_dir = prepare_out_dir(out, folder_name("dqn", geometry, rules, f"episodes{config.episodes}", f"seed{seed}"),
                                  overwrite)

    from walker import folders
    from walker.io import remove_temporaries
    from gait_search.domain import Problem
    from gait_search.dqn import (MODEL_NAME, VISITS_PNG, load_checkpoint, load_model, plot_visits, start_training,
                                 train_dqn)
    from gait_search.results import replaces, write_beside
    from gait_search.cli.progress import compile_notice, progress_bar
    from gait_search.cli.search import interrupted

    # a new training over a previous run fills the hidden sibling, which replaces the folder at the end
    # (the previous run stays whole until then); otherwise it trains in place, resumable after a kill
    work = folders.partial_of(out_dir) if replaces(out_dir) and resume is None else out_dir
    write_beside(out_dir)
    try:
        compile_notice()  # the first reset compiles the env kernels if no run of these sources did yet
        if resume is not None:
            state = load_checkpoint(ckpt, episodes)
        else:
            state = start_training(Problem.make(eval_steps, geometry, params, rules), config, seed)
    except KeyboardInterrupt:
        raise interrupted("before training started: nothing was saved") from None
    cfg = state.config
    if work != out_dir:
        folders.remove(work)
    remove_temporaries(work)  # what a killed run's unfinished writes left (a resumed folder)
    with progress_bar("train-dqn episodes", total=cfg.episodes) as update:
        update(state.schedule.episode, cfg.episodes, info="")
        result = train_dqn(state, work, progress=lambda done, total, info: update(done, total, info=info),
                           tensorboard=board_dir)
    n = state.problem.n_cirri
    visits = result.visits
    plot_visits(visits, n, work / VISITS_PNG, min_attached=state.problem.rules.min_attached,
                names=state.problem.geometry.names)
    plan = _write_rollout(load_model(work / MODEL_NAME), work, cfg.eval_steps, state.seed,
                          animation=not no_animation and not result.interrupted, fps=fps)
    if work != out_dir:
        folders.commit(work, out_dir, replace=True)
    best = (f"best eval {result.best_eval_distance:.4f} at episode {result.best_episode}"
            if result.best_eval_distance > float("-inf") else "no evaluation yet")
    head = "" if state.head.name == "flat" else f"{state.head.name} head, at most {state.problem.rules.max_legs} legs, "
    if result.checkpoint_current:
        kept = f"checkpoint saved, continue with --resume {out_dir}"
    elif (out_dir / "checkpoint.pt").exists():
        kept = f"stopped mid-update: checkpoint.pt is the last periodic one; continue with --resume {out_dir}"
    else:
        kept = "stopped mid-update before any checkpoint: no checkpoint.pt, the run cannot be resumed"
    print(f"dqn: {result.episodes_done}/{cfg.episodes} episodes in {result.seconds:.1f} s ({head}{best}, "
          f"{len(visits)} of {1 << n} gait states visited); greedy rollout {summary(plan)} -> {out_dir}"
          + (f" [interrupted: {kept}]" if result.interrupted else ""))
    if result.interrupted:
        raise typer.Exit(130)


@app.command("play-dqn")
def play_dqn_command(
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
    from gait_search.cli.common import check_seed
    from gait_search.results import prepare_out_dir

    _check(steps >= 1, f"--steps must be >= 1, not {steps}")
    _check(fps >= 1, f"--fps must be >= 1, not {fps}")
    check_seed(seed)
    from gait_search.dqn import load_model

    loaded = load_model(model)  # a bad file fails before any folder is made
    from gait_search.naming import folder_name, layout_tag

    trained = loaded.problem
    out_dir = prepare_out_dir(out, folder_name("dqn_play", trained.geometry, trained.rules, f"steps{steps}",
                                               f"from-{layout_tag(Path(model).parent.name or 'model')}"), overwrite)
    plan = _write_rollout(loaded, out_dir, steps, seed, animation=not no_animation, fps=fps)
    print(f"dqn: {summary(plan)} -> {out_dir}")
