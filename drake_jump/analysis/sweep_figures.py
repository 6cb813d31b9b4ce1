"""Figures of a sensitivity sweep (:mod:`drake_jump.studies.sweep`), from plain numbers.

- :func:`tornado_figure`: the apex change per +10 % of each property, re-optimised and
  with the reference's optimal control, sorted by the size of the re-optimised change;
- :func:`grid_figure`: heatmaps of the apex change over a grid of two properties (a
  third axis: one row of panels per factor), with contours and the optimum marked,
  re-optimised beside the reference's control;
- :func:`switch_time_figure`: how each MTC's optimal switch time (after the first
  switch) moves along a property, one panel per property.

Each file is written under a temporary name and renamed into place.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from drake_jump.analysis.figures import FIGURE_FORMATS, save_figure

REOPTIMISED_COLOR = "#1f77b4"
FIXED_COLOR = "#ff7f0e"


def _save(fig: Figure, stem: Path, formats: Sequence[str]) -> list[Path]:
    stem = Path(stem)
    tmp = stem.with_name(f".{stem.name}.{os.getpid()}.tmp")
    paths = []
    for written, fmt in zip(save_figure(fig, tmp, formats), formats, strict=True):
        final = stem.with_name(f"{stem.name}.{fmt}")
        os.replace(written, final)
        paths.append(final)
    return paths


def tornado_figure(
    entries: Sequence[Mapping[str, Any]], stem: str | Path, formats: Sequence[str] = FIGURE_FORMATS
) -> list[Path]:
    """Horizontal bars per entry (``label``, ``reoptimised_mm``, ``fixed_mm``: mm per
    +10 %), in the given order from the top."""
    n = max(len(entries), 1)
    fig = Figure(figsize=(7.5, 1.2 + 0.32 * n), layout="constrained")
    ax = fig.add_subplot()
    y = np.arange(len(entries))[::-1].astype(float)
    re = np.array([e["reoptimised_mm"] for e in entries], float)
    fx = np.array([e["fixed_mm"] for e in entries], float)
    h = 0.38
    ax.barh(y + h / 2, np.nan_to_num(re), h, color=REOPTIMISED_COLOR, label="re-optimised")
    ax.barh(y - h / 2, np.nan_to_num(fx), h, color=FIXED_COLOR, label="reference's control")
    ax.set_yticks(y, [e["label"] for e in entries])
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("apex change per +10 % (mm)")
    ax.set_title("Which property matters: apex change per 10 % increase")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, Path(stem), formats)


def grid_figure(
    labels: Sequence[str],
    factors: Sequence[np.ndarray],
    reoptimised_mm: np.ndarray,
    fixed_mm: np.ndarray,
    best: Sequence[float] | None,
    stem: str | Path,
    formats: Sequence[str] = FIGURE_FORMATS,
) -> list[Path]:
    """Heatmaps of the apex change (mm) over the first two axes (``labels``, ``factors``),
    re-optimised (left) and with the reference's control (right), with contours; the
    highest re-optimised point is marked. A third axis gives one row per factor."""
    z, zf = np.asarray(reoptimised_mm, float), np.asarray(fixed_mm, float)
    if z.ndim == 2:
        z, zf = z[:, :, None], zf[:, :, None]
        third = [None]
    else:
        third = list(factors[2])
    rows = len(third)
    fig = Figure(figsize=(10.0, 0.6 + 3.9 * rows), layout="constrained")
    x, y = np.asarray(factors[0], float), np.asarray(factors[1], float)
    finite = np.concatenate([z[np.isfinite(z)], zf[np.isfinite(zf)]])
    limit = float(np.max(np.abs(finite))) if finite.size else 1.0
    limit = limit or 1.0
    for r, f3 in enumerate(third):
        for c, (data, title) in enumerate(
            ((z[:, :, r], "re-optimised"), (zf[:, :, r], "reference's control"))
        ):
            ax = fig.add_subplot(rows, 2, 2 * r + c + 1)
            mesh = ax.pcolormesh(
                x, y, data.T, shading="nearest", cmap="RdBu_r", vmin=-limit, vmax=limit
            )
            if np.isfinite(data).sum() >= 4 and len(x) > 1 and len(y) > 1:
                levels = np.linspace(np.nanmin(data), np.nanmax(data), 8)
                if np.ptp(levels) > 0:
                    cs = ax.contour(x, y, data.T, levels=levels, colors="k", linewidths=0.6)
                    ax.clabel(cs, fmt="%.0f", fontsize=7)
            if c == 0 and best is not None and (f3 is None or best[2] == f3):
                ax.plot(best[0], best[1], marker="*", ms=14, color="gold", mec="k")
            elif c == 1 and np.isfinite(data).any():
                k = np.unravel_index(np.nanargmax(data), data.shape)
                ax.plot(x[k[0]], y[k[1]], marker="*", ms=12, color="white", mec="k")
            ax.plot(1.0, 1.0, marker="+", ms=10, color="k")
            ax.set_xlabel(f"{labels[0]} (factor)")
            ax.set_ylabel(f"{labels[1]} (factor)")
            suffix = "" if f3 is None else f", {labels[2]} x {f3:g}"
            ax.set_title(f"apex change (mm), {title}{suffix}", fontsize=9)
            fig.colorbar(mesh, ax=ax, shrink=0.85, label="mm")
    return _save(fig, Path(stem), formats)


def switch_time_figure(
    panels: Sequence[Mapping[str, Any]],
    muscles: Sequence[str],
    stem: str | Path,
    formats: Sequence[str] = FIGURE_FORMATS,
) -> list[Path]:
    """One panel per entry (``title``, ``x``: factors, ``times_ms``: (n, 6) switch times
    after the first switch, ``xlabel`` optional): a line per MTC."""
    n = max(len(panels), 1)
    cols = min(n, 6)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(2.6 * cols + 1.0, 2.3 * rows + 0.6), layout="constrained")
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
    axes = []
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(rows, cols, k + 1, sharey=axes[0] if axes else None)
        axes.append(ax)
        t = np.asarray(panel["times_ms"], float)
        for m, name in enumerate(muscles):
            ax.plot(panel["x"], t[:, m], marker="o", ms=3, color=colors[m % 6], label=name)
        ax.axvline(1.0, color="k", lw=0.5, alpha=0.4)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xlabel(panel.get("xlabel", "factor"), fontsize=8)
        ax.tick_params(labelsize=7)
        if k % cols == 0:
            ax.set_ylabel("switch after first (ms)", fontsize=8)
    if axes:
        axes[0].legend(fontsize=6, ncol=2)
    return _save(fig, Path(stem), formats)
