"""The training log: ``training.csv`` (one row per episode) and, with ``--tensorboard DIR``, CleanRL's
TensorBoard scalars (:class:`TensorBoardLog`)."""

from __future__ import annotations

import math
from pathlib import Path

from walker import io as wio

CSV_NAME = "training.csv"
CSV_COLUMNS = ("episode", "return", "loss", "epsilon", "eval_distance")


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(float(v)) if isinstance(v, float) else str(v)


def write_training_csv(history: list[dict], path: str | Path) -> Path:
    return wio.write_text(path, wio.csv_text([CSV_COLUMNS] + [[_cell(row[c]) for c in CSV_COLUMNS] for row in history]))


class TensorBoardLog:
    """CleanRL's TensorBoard scalars of a run, against ``global_step`` (environment steps stored).

    ``charts/episodic_return`` (raw distance of each finished episode), ``charts/SPS`` (env steps
    per second of this session), ``losses/td_loss`` and ``losses/q_values`` (means over the
    gradient steps of a round) and ``eval/distance`` (each greedy evaluation). Made only for
    ``--tensorboard DIR``: tensorboard is imported here and nowhere else.
    """

    def __init__(self, log_dir: str | Path, config: dict, start_step: int):
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(log_dir), flush_secs=5)
        self.start_step = start_step
        if start_step == 0:  # CleanRL's hyperparameter table, once per run (not again on --resume)
            rows = "\n".join(f"|{k}|{v}|" for k, v in config.items())
            self.writer.add_text("hyperparameters", f"|param|value|\n|-|-|\n{rows}")

    def episode(self, episodic_return: float, global_step: int) -> None:
        self.writer.add_scalar("charts/episodic_return", episodic_return, global_step)

    def round(self, td_loss: float, q_values: float, global_step: int, seconds: float) -> None:
        if not math.isnan(td_loss):
            self.writer.add_scalar("losses/td_loss", td_loss, global_step)
            self.writer.add_scalar("losses/q_values", q_values, global_step)
        if seconds > 0:
            self.writer.add_scalar("charts/SPS", int((global_step - self.start_step) / seconds), global_step)

    def evaluation(self, distance: float, global_step: int) -> None:
        self.writer.add_scalar("eval/distance", distance, global_step)

    def close(self) -> None:
        self.writer.close()
