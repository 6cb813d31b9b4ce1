"""Figures of the demonstration sweep: height and efficacy against wire length, and
stick diagrams of the push-off at chosen wire lengths (headless matplotlib)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from drake_jump.analysis.figures import condition_colors
from drake_jump.demo.jump import DemoJump, Sweep


def wire_label(jump: DemoJump) -> str:
    return "no wire" if math.isinf(jump.wire_length) else f"wire {jump.wire_length:.4f} m"


def sweep_figure(result: Sweep) -> Figure:
    """Apex height of the CM and efficacy ratio against wire length (jumps that left the
    floor; the model without a wire as dashed lines)."""
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.subplots()
    jumps = [j for j in result.jumps if j.took_off and not math.isinf(j.wire_length)]
    x = np.array([j.wire_length for j in jumps])
    apex = np.array([j.numbers["apex_height_m"] for j in jumps])
    eff = np.array([j.numbers["efficacy_ratio"] for j in jumps])
    ax.plot(x, apex, "-o", color="tab:blue", label="apex height of the CM")
    ax.set_xlabel("wire length (m)")
    ax.set_ylabel("apex height of the CM (m)", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(x, eff, "-s", color="tab:red", label="efficacy ratio")
    ax2.set_ylabel("efficacy ratio (effective energy gain / spring energy)", color="tab:red")
    for j in result.jumps:
        if math.isinf(j.wire_length):
            ax.axhline(j.numbers["apex_height_m"], color="tab:blue", ls="--", lw=0.8)
            ax2.axhline(j.numbers["efficacy_ratio"], color="tab:red", ls="--", lw=0.8)
    ax.axvline(result.initial_wire_distance, color="0.5", lw=0.8, ls=":")
    ax.set_title(
        "Demonstration model: jump height and efficacy against wire length\n"
        "(dashed: no wire; dotted: wire just taut at release)",
        fontsize=10,
    )
    return fig


def stick_figure(jumps: Sequence[DemoJump], interval: float = 0.05) -> Figure:
    """Stick diagrams of each push-off every ``interval`` s to take-off, one panel per
    jump, the wire drawn in black, the rail as a grey vertical line."""
    colors = condition_colors([wire_label(j) for j in jumps])
    fig = Figure(figsize=(4.0 * len(jumps), 4.2), layout="constrained")
    axes = fig.subplots(1, len(jumps), squeeze=False)[0]
    for ax, j in zip(axes, jumps, strict=True):
        t_to = float(j.time[-1])
        times = (t_to - interval * np.arange(int(t_to / interval + 1e-9) + 1))[::-1]
        color = colors[wire_label(j)]
        for k, t in enumerate(times):
            i = int(np.argmin(np.abs(j.time - t)))
            shift = 0.45 * k
            pts = j.points[i] + [shift, 0.0]
            ax.plot(pts[:, 0], pts[:, 1], "-o", color=color, lw=2.0, ms=2.5)
            if j.wire_force[i] > 0:
                w = j.wire_points[i] + [shift, 0.0]
                ax.plot(w[:, 0], w[:, 1], "-", color="k", lw=1.0)
            ax.plot(*(j.cm[i] + [shift, 0.0]), "o", ms=6, mfc="white", mec="k")
            ax.axvline(pts[3, 0], color="0.85", lw=0.8, zorder=0)
            ax.text(pts[0, 0], -0.06, f"{t - t_to:+.2f}", ha="center", va="top", fontsize=7)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_aspect("equal")
        ax.set_ylim(-0.15, 1.75)
        n = j.numbers
        ax.set_title(
            f"{wire_label(j)}: apex {n['apex_height_m']:.3f} m, efficacy {n['efficacy_ratio']:.2f}",
            fontsize=9,
        )
        ax.set_xlabel("x (m; sticks shifted, s to take-off below)")
    return fig
