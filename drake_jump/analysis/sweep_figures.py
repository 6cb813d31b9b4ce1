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
from matplotlib.patches import Patch

from drake_jump.analysis.figures import FIGURE_FORMATS, save_figure

REOPTIMISED_COLOR = "#1f5fa0"
REOPTIMISED_LIGHT = "#8fb8e0"
FIXED_COLOR = "#d9640a"
FIXED_LIGHT = "#f5b887"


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
    """A tornado chart, the entries in the given order from the top: per entry the apex
    change (mm) for -10 % and +10 % of the property (``low_mm``, ``high_mm``)
    re-optimised, and below it with the reference's control (``fixed_low_mm``,
    ``fixed_high_mm``). Bars beyond the axis limits are clipped and labelled."""
    n = max(len(entries), 1)
    fig = Figure(figsize=(8.0, 1.4 + 0.42 * n), layout="constrained")
    ax = fig.add_subplot()
    y = np.arange(len(entries))[::-1].astype(float)
    h = 0.36

    def column(key: str) -> np.ndarray:
        return np.array([e[key] for e in entries], float)

    reopt = np.concatenate([column("low_mm"), column("high_mm")]) if entries else np.zeros(1)
    reopt = np.append(reopt, 0.0)
    finite = np.abs(reopt[np.isfinite(reopt)])
    limit = 1.6 * float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    groups = (
        (+h / 2, (("low_mm", REOPTIMISED_LIGHT), ("high_mm", REOPTIMISED_COLOR))),
        (-h / 2, (("fixed_low_mm", FIXED_LIGHT), ("fixed_high_mm", FIXED_COLOR))),
    )
    for row, e in zip(y, entries, strict=True):
        for dy, pair in groups:
            # the longer bar first, so that a shorter one on the same side stays visible
            ordered = sorted(pair, key=lambda kc: -abs(np.nan_to_num(float(e[kc[0]]))))
            clipped = []
            for key, color in ordered:
                v = float(e[key])
                if not math.isfinite(v):
                    continue
                shown = min(max(v, -limit), limit)
                ax.barh(row + dy, shown, h, color=color, edgecolor="white", linewidth=0.3)
                if abs(v) > limit:
                    clipped.append((v, "-10 %" if "low" in key else "+10 %"))
            if clipped:  # one label per bar group: the values beyond the axis
                v = clipped[0][0]
                text = ", ".join(f"{c:.0f} mm at {side}" for c, side in clipped)
                ax.text(
                    math.copysign(limit, v),
                    row + dy,
                    f" {text} ",
                    va="center",
                    fontsize=6,
                    ha="left" if v < 0 else "right",
                )
    handles = [
        Patch(color=REOPTIMISED_LIGHT, label="re-optimised, -10 %"),
        Patch(color=REOPTIMISED_COLOR, label="re-optimised, +10 %"),
        Patch(color=FIXED_LIGHT, label="reference's control, -10 %"),
        Patch(color=FIXED_COLOR, label="reference's control, +10 %"),
    ]
    ax.set_yticks(y, [e["label"] for e in entries])
    ax.set_xlim(-limit, limit)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("apex change for a 10 % change of the property (mm)")
    ax.set_title(
        "Which property matters: re-optimised (upper bars), the reference's control (lower)",
        fontsize=10,
    )
    ax.legend(handles=handles, loc="lower right", fontsize=7)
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
    re-optimised (left) and with the reference's control (right), each on its own colour
    scale symmetric about 0, with contours; the highest point of each is marked (a star;
    the reference: a cross). A third axis gives one row per factor."""
    z, zf = np.asarray(reoptimised_mm, float), np.asarray(fixed_mm, float)
    if z.ndim == 2:
        z, zf = z[:, :, None], zf[:, :, None]
        third = [None]
    else:
        third = list(factors[2])
    rows = len(third)
    fig = Figure(figsize=(10.0, 0.6 + 3.9 * rows), layout="constrained")
    x, y = np.asarray(factors[0], float), np.asarray(factors[1], float)

    def symmetric_limit(values: np.ndarray) -> float:
        finite = np.abs(values[np.isfinite(values)])
        return float(finite.max()) if finite.size and finite.max() > 0 else 1.0

    for r, f3 in enumerate(third):
        for c, (data, title) in enumerate(
            ((z[:, :, r], "re-optimised"), (zf[:, :, r], "reference's control"))
        ):
            ax = fig.add_subplot(rows, 2, 2 * r + c + 1)
            limit = symmetric_limit(z if c == 0 else zf)  # each panel its own scale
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
            elif c == 1 and np.isfinite(zf).any():  # the highest with the reference's control
                k = np.unravel_index(np.nanargmax(zf), zf.shape)
                if k[2] == r:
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
