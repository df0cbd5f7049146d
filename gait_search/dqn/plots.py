"""The training pictures: ``training.png`` (return, loss and greedy evaluation against episodes) and
``visited_states.png`` (the gait states the training walkers reached). Matplotlib loads inside the
functions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from walker import io as wio
from walker.render.canvas import length_label

TRAINING_PNG = "training.png"
VISITS_PNG = "visited_states.png"


def plot_training(history: list[dict], path: str | Path, best_known: float | None = None) -> Path:
    """``training.png``: episode return, loss and greedy evaluation distance against episodes."""
    from matplotlib.figure import Figure

    ep = np.array([r["episode"] for r in history], dtype=float)
    ret = np.array([r["return"] for r in history], dtype=float)
    loss = np.array([np.nan if r["loss"] is None else r["loss"] for r in history], dtype=float)
    ev = [(r["episode"], r["eval_distance"]) for r in history if r["eval_distance"] is not None]
    fig = Figure(figsize=(7.5, 7.5), dpi=100)
    axes = fig.subplots(3, 1, sharex=True)
    ax = axes[0]
    ax.plot(ep, ret, lw=0.6, color="#9ab", label="episode")
    if len(ret) >= 5:
        k = max(5, len(ret) // 25)
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax.plot(ep[k - 1:], smooth, color="#1f5fa8", lw=1.4, label=f"mean of {k}")
    ax.set_ylabel(length_label("return\n(distance of the episode)"))
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, lw=0.4, color="#ddd")
    ax = axes[1]
    ax.plot(ep, loss, color="#c0142b", lw=0.8)
    if np.isfinite(loss).any() and np.nanmin(loss) > 0:
        ax.set_yscale("log")
    ax.set_ylabel("TD loss (Huber)")
    ax.grid(True, lw=0.4, color="#ddd")
    ax = axes[2]
    if ev:
        e, d = zip(*ev)
        ax.plot(e, d, marker="o", ms=3, color="#2a7a3a", label="greedy policy, evaluation episode")
    if best_known is not None:
        ax.axhline(best_known, color="#555", ls="--", lw=1, label=f"best known {best_known:.3f}")
    ax.set_ylabel(length_label("evaluation distance"))
    ax.set_xlabel("episode")
    ax.grid(True, lw=0.4, color="#ddd")
    ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("DQN training: return, loss and greedy evaluation against episodes")
    fig.tight_layout()
    return wio.save_figure(fig, path)


def plot_visits(visits: dict[int, int], n_cirri: int, path: str | Path, min_attached: int = 0,
                title: str | None = None, names=None) -> Path:
    """``visited_states.png``: how often the training walkers were in each gait state.

    Left (for N <= 16): the 2^N gait states as a grid: a row for each combination of modes of the
    first ceil(N/2) cirri (legs 1..ceil(N/2), ``names`` a-g for Larson's layout), a column for each
    of the other cirri's, coloured by log visit count, never-visited states white. Right: for
    each number of moving cirri, how many of the gait states with that count were reached, against
    how many exist (states left of the dashed line break the min-attached rule).
    """
    from math import comb

    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    n = int(n_cirri)
    total = 1 << n
    reached = len(visits)
    grid = n <= 16
    fig = Figure(figsize=(11 if grid else 6.5, 5), dpi=100)
    axes = fig.subplots(1, 2 if grid else 1, squeeze=False)[0]
    if grid:
        hi_bits = (n + 1) // 2
        lo_bits = n - hi_bits
        img = np.zeros((1 << hi_bits, 1 << lo_bits))
        for g, c in visits.items():
            img[g >> lo_bits, g & ((1 << lo_bits) - 1)] = c
        ax = axes[0]
        masked = np.ma.masked_equal(img, 0)
        vmax = max(float(img.max()), 1.0)
        cmap = _visit_cmap()
        im = ax.imshow(masked, cmap=cmap, norm=LogNorm(vmin=1, vmax=max(vmax, 1.0 + 1e-9)), interpolation="nearest",
                       aspect="auto")
        ax.set_facecolor("white")
        ax.set_xlabel(f"modes of cirri {_cirri(names, hi_bits, n)}\n(as a binary number, "
                      f"{_cirri(names, hi_bits, hi_bits + 1)} the high bit; 0 = attached, 1 = moving)")
        ax.set_ylabel(f"modes of cirri {_cirri(names, 0, hi_bits)}\n(as a binary number, "
                      f"{_cirri(names, 0, 1)} the high bit)")
        fig.colorbar(im, ax=ax, label="steps spent (log)")
        ax.set_title("visits per gait state (white: never)", fontsize=10)
    ax = axes[-1]
    ks = np.arange(n + 1)
    possible = np.array([comb(n, int(k)) for k in ks], dtype=float)
    got = np.zeros(n + 1)
    for g in visits:
        got[int(g).bit_count()] += 1
    ax.bar(ks, possible, color="#dddddd", label="gait states that exist")
    ax.bar(ks, got, color="#1f5fa8", width=0.6, label="reached in training")
    ax.set_yscale("log")
    ax.set_xlabel("number of moving cirri")
    ax.set_ylabel("number of gait states")
    if min_attached > 0 and n - min_attached < n:
        ax.axvline(n - min_attached + 0.5, color="#c0142b", ls="--", lw=1, label=f"{min_attached} attached")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", lw=0.4, color="#ddd")
    allowed = sum(comb(n, k) for k in range(0, n - min_attached + 1)) if min_attached <= n else 0
    fig.suptitle(title or (f"gait states visited in training: {reached} of 2^{n} = {total} ({reached / total:.1%}); "
                           f"{allowed} keep >= {min_attached} attached"), fontsize=10)
    fig.tight_layout()
    return wio.save_figure(fig, path)


def _cirri(names, start: int, stop: int) -> str:
    """Cirri ``start..stop-1`` (0-based) by name (``a–g``) or by leg (``legs 1–7``)."""
    if names is not None and len(names) >= stop:
        return names[start] if stop - start == 1 else f"{names[start]}–{names[stop - 1]}"
    return f"leg {start + 1}" if stop - start == 1 else f"legs {start + 1}–{stop}"


def _visit_cmap():
    from matplotlib import colormaps

    return colormaps["viridis"].with_extremes(bad="white")
