"""``sweep.png``: distance against the swept setting (every seed, and mean ± sample sd), from 0, with
the best distance known (:mod:`gait_search.reference`) when the sweep is on the default problem, and
the search time in a panel of its own below."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from walker.errors import WalkerInputError
from gait_search.registry import HORIZON
from gait_search.sweep.values import format_value

if TYPE_CHECKING:
    from gait_search.sweep.run import SweepResult

# x-axis labels of swept model parameters (others: the name, underscores as spaces)
AXIS_LABELS = {"p_switch": "probability that a command succeeds (p_switch)"}


def best_known_line(result: "SweepResult") -> dict:
    """swept value (as text) -> the best distance known for its horizon, when every row of the sweep
    is on the default problem (Larson's layout, the study's parameters and rules); else empty."""
    from walker.gait import GaitRules
    from walker.geometry import default_geometry
    from walker.params import WalkerParams
    from gait_search.reference import BEST_KNOWN

    default = {"geometry_digest": default_geometry().digest}
    default.update({k: format_value(v) for k, v in WalkerParams().to_dict().items()})
    default.update({k: format_value(v) for k, v in GaitRules().to_dict().items()})
    if not result.rows or any(r.get(k, want) != want for r in result.rows for k, want in default.items()):
        return {}
    out = {}
    for s in result.summary():
        steps = s["value"] if result.variable == HORIZON else result.settings.get(HORIZON)
        if isinstance(steps, int) and steps in BEST_KNOWN:
            out[format_value(s["value"])] = BEST_KNOWN[steps]
    return out


def sweep_problem(result: "SweepResult") -> str:
    """The layout and the leg cap of a sweep in words (from its rows: every row records both)."""
    from gait_search.naming import problem_phrase

    row = result.rows[0] if result.rows else {}
    return problem_phrase(row.get("geometry", "larson14"), int(row.get("max_legs", 1)))


def sweep_figure(result: "SweepResult", path: str | Path) -> Path:
    """``sweep.png``: distance (every seed, mean +- sd, the best known) against the swept value, and
    below it, in a panel of its own with the same x axis, the search time, so the eye compares
    distances on the distance scale and times on theirs."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from walker.io import save_figure
    from walker.render.canvas import length_label

    summary = result.summary()
    if not summary:
        raise WalkerInputError("no finished cell to plot")
    fig = Figure(figsize=(7.5, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    ax, ax_time = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2.3, 1.0)})
    numeric = all(isinstance(s["value"], (int, float)) and not isinstance(s["value"], bool) for s in summary)
    xs = [float(s["value"]) for s in summary] if numeric else list(range(len(summary)))
    cells = result.cells()
    pos = {format_value(s["value"]): x for s, x in zip(summary, xs)}
    ax.plot([pos[format_value(c["value"])] for c in cells], [c["distance_x"] for c in cells], ls="", marker=".",
            ms=4, color="#9fb7d6", zorder=1, label="one seed")
    ax.errorbar(xs, [s["distance_mean"] for s in summary], yerr=[s["distance_sd"] for s in summary], color="#1f5fa8",
                marker="o", ms=5, lw=1.6, capsize=4, zorder=3, label="distance (mean ± sd)")
    best = best_known_line(result)
    if best:
        bx = [pos[v] for v in best]
        if len(best) == 1 or result.variable != HORIZON:
            ax.axhline(next(iter(best.values())), color="#333333", ls="--", lw=1.0, zorder=2,
                       label=f"best known ({next(iter(best.values())):.4f})")
        else:
            ax.plot(bx, list(best.values()), color="#333333", ls="--", lw=1.0, marker="_", zorder=2,
                    label="best known")
    top = max([c["distance_x"] for c in cells] + [s["distance_mean"] + s["distance_sd"] for s in summary]
              + list(best.values()))
    ax.set_ylim(min(0.0, min(c["distance_x"] for c in cells)) * 1.1, max(top, 1e-9) * 1.12)
    ax.set_ylabel(length_label("distance x(T) − x(0)"))
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    scale, unit = (1e3, "ms") if max(s["seconds_mean"] for s in summary) < 1.0 else (1.0, "s")
    ax_time.errorbar(xs, [scale * s["seconds_mean"] for s in summary],
                     yerr=[scale * s["seconds_sd"] for s in summary], color="#e8731a", marker="s", ms=4, lw=1.2,
                     capsize=3, label="search time (mean ± sd)")
    ax_time.set_ylabel(f"search time\nper run ({unit})")
    ax_time.set_ylim(bottom=0)
    ax_time.legend(loc="upper left", fontsize=8, framealpha=0.85)
    ax_time.set_xlabel(AXIS_LABELS.get(result.variable, result.variable.replace("_", " ")))
    if not numeric:
        ax_time.set_xticks(xs)
        ax_time.set_xticklabels([format_value(s["value"]) for s in summary])
    for a in (ax, ax_time):
        a.grid(True, lw=0.4, color="#dddddd")
    steps = result.settings.get(HORIZON)
    n_seeds = len(result.seeds)
    extra = ", ".join(f"{k}={format_value(result.settings[k])}" for k in ("simulations", "width")
                      if k in result.settings)
    title = f"{result.planner} on {sweep_problem(result)}: distance vs {result.variable}"
    sub = f"{steps} steps, {n_seeds} seeds" if steps is not None and result.variable != HORIZON else f"{n_seeds} seeds"
    ax.set_title(f"{title}\n{sub}{', ' + extra if extra else ''}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
