"""The files of ``walker noisy --out DIR``: ``runs.csv`` (one row per run) and ``noisy.png``.

``runs.csv`` columns (lengths in layout units, the unit of the cirrus layout file):

- ``run``: 0-based run index (run ``i`` draws its switching after runs ``0..i-1``, from ``--seed``);
- ``dx``, ``dy``: displacement of the centre over the run;
- ``releases_spontaneous``: attached cirri that let go by chance (probability P01 per step);
- ``releases_pulled``: attached cirri pulled loose by a stretch beyond ``detachment_length``;
- ``mean_moving``: the mean number of moving (unattached) cirri per step;
- ``summed_displacement``: the path length of the centre, the sum of ``|step displacement|``.

Both files are written atomically (:mod:`walker.io`), the CSV first.
"""

from __future__ import annotations

from pathlib import Path

from walker import io

NOISY_CSV = "runs.csv"
NOISY_FIGURE = "noisy.png"
RUN_COLUMNS = ("dx", "dy", "releases_spontaneous", "releases_pulled", "mean_moving", "summed_displacement")


def runs_csv_text(runs) -> str:
    """One row per :class:`walker.model.NoisyRun`, full precision (``repr`` of each float)."""
    rows = [("run",) + RUN_COLUMNS]
    for i, r in enumerate(runs):
        s = r.summary()
        rows.append([str(i)] + [repr(s[k]) if isinstance(s[k], float) else str(s[k]) for k in RUN_COLUMNS])
    return io.csv_text(rows)


def write_noisy(runs, folder: str | Path, title: str) -> dict[str, Path]:
    """Write ``runs.csv`` and ``noisy.png`` (the paths, and the distribution of ``dx``)."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # not pyplot: a library must not switch the caller's backend

    from walker.render.style import UNIT

    folder = Path(folder)
    paths = {"csv": io.write_text(folder / NOISY_CSV, runs_csv_text(runs))}
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    paths_ax, hist_ax = fig.subplots(1, 2)
    for r in runs:
        paths_ax.plot(r.x - r.x[0], r.y - r.y[0], lw=0.8, alpha=0.7)
    paths_ax.plot([0], [0], "ko", ms=4, label="start")
    paths_ax.set_xlabel(f"x − x(0) ({UNIT})")
    paths_ax.set_ylabel(f"y − y(0) ({UNIT})")
    paths_ax.set_title(f"paths of the {len(runs)} runs (y axis stretched)")
    paths_ax.legend(loc="best", fontsize="small")
    dx = np.array([r.dx for r in runs])
    hist_ax.hist(dx, bins=max(5, min(30, len(dx) // 2)), color="#1f5fa8", edgecolor="white")
    hist_ax.axvline(float(dx.mean()), color="#c0142b", lw=1.2, label=f"mean {dx.mean():.3g}")
    hist_ax.set_xlabel(f"dx over the run ({UNIT})")
    hist_ax.set_ylabel("runs")
    hist_ax.yaxis.get_major_locator().set_params(integer=True)
    hist_ax.set_title("distribution of dx")
    hist_ax.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    paths["figure"] = io.save_figure(fig, folder / NOISY_FIGURE)
    return paths
