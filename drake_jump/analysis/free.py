"""What a free-form stimulation does that one switch does not: per-MTC features of its
STIM(t), and the figures of the free-stimulation study.

- :func:`stimulation_features`: per MTC, whether its free STIM up to take-off is one
  switch, or uses intermediate levels, dips (a drop and a rise again) or an early
  switch-off (a drop it does not recover from before take-off);
- :func:`stimulation_figure`: STIM(t) and the active state q(t) per MTC of a free
  optimum beside its one-switch (bang-bang) start;
- :func:`node_convergence_figure`: the apex of free optima against the nodes per MTC.

>>> stimulation_features(free_result)  # {"SOL": "one switch", "RF": "intermediate ...", ...}
>>> stimulation_figure(free_result, bang_bang_result, "free.png")
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_jump.control.free import FreeStimulationControl
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.sim.result import SimulationResult

DEFICIT = 0.01
"""A free STIM this far below the one-switch STIM differs from it."""
LOW = 0.5
"""A STIM below this at take-off is switched off."""


def stimulation_features(result: SimulationResult) -> dict[str, str]:
    """Per MTC, what its STIM does from its switch to take-off that the one-switch
    control of the same switch times and rate does not: ``one switch`` (nowhere more
    than :data:`DEFICIT` below it), else the features among ``intermediate levels``
    (how low), ``dips`` (a drop below the one-switch STIM that recovers before take-off)
    and ``early switch-off`` (below :data:`LOW` at take-off, and from when)."""
    control = result.control
    t = np.asarray(result.time, float)
    stim = np.asarray(result.stim, float)
    one = FreeStimulationControl.one_switch(control.switch_on_times, control.rise_rate)
    stim0 = result.initial_state.stim0
    expected = np.array([one.stimulation(x, stim0) for x in t])
    takeoff = float(result.summary["takeoff_time_s"])
    out = {}
    for i, name in enumerate(MUSCLE_NAMES):
        short = expected[:, i] - stim[:, i] > DEFICIT
        if not np.any(short):
            out[name] = "one switch"
            continue
        features = [f"intermediate levels (down to {stim[short, i].min():.2f})"]
        edges = np.diff(short.astype(int))
        dips = int(np.sum(edges == -1))
        if dips:
            features.append(f"{dips} dip{'s' if dips > 1 else ''}")
        if short[-1] and stim[-1, i] < LOW:
            k = len(short) - int(np.argmin(short[::-1]))
            features.append(f"early switch-off ({(takeoff - t[k]) * 1000:.0f} ms before take-off)")
        out[name] = ", ".join(features)
    return out


def stimulation_figure(
    free: SimulationResult,
    one_switch: SimulationResult,
    path: str | Path,
    labels: tuple[str, str] = ("free", "one switch"),
) -> Path:
    """STIM(t) (solid) and active state q(t) (dashed) per MTC of a free optimum and its
    one-switch start, from the first switch to take-off."""
    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey=True).ravel()
    for i, (ax, name) in enumerate(zip(axes, MUSCLE_NAMES, strict=True)):
        for result, label, color in ((one_switch, labels[1], "0.55"), (free, labels[0], "C3")):
            t = np.asarray(result.time) * 1000.0
            ax.plot(t, result.stim[:, i], color=color, lw=1.6, label=f"STIM, {label}")
            ax.plot(t, result.active_state[:, i], color=color, lw=1.0, ls="--",
                    label=f"active state, {label}")  # fmt: skip
            ax.axvline(result.summary["takeoff_time_s"] * 1000.0, color=color, lw=0.6, ls=":")
        ax.set_title(name)
        ax.set_ylim(-0.02, 1.05)
        ax.grid(alpha=0.3)
        if i >= 3:
            ax.set_xlabel("time (ms)")
        if i % 3 == 0:
            ax.set_ylabel("STIM, q")
    axes[0].legend(fontsize=7, loc="lower right")
    gain = (free.summary["apex_height_m"] - one_switch.summary["apex_height_m"]) * 1000.0
    fig.suptitle(
        f"{labels[0]} ({free.summary['apex_height_m']:.5f} m) and {labels[1]} "
        f"({one_switch.summary['apex_height_m']:.5f} m): {gain:+.2f} mm; dotted: take-off"
    )
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def node_convergence_figure(
    nodes: Sequence[int],
    gains_mm: Sequence[float],
    path: str | Path,
    title: str = "free stimulation minus one switch",
) -> Path:
    """The apex gain (mm) of free optima over their one-switch start against the nodes
    per MTC (a log axis)."""
    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.subplots()
    order = np.argsort(nodes)
    x = np.asarray(nodes, float)[order]
    y = np.asarray(gains_mm, float)[order]
    ax.plot(x, y, "o-", color="C3")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xscale("log", base=2)
    ax.set_xticks(x, [f"{int(v)}" for v in x])
    ax.set_xlabel("nodes per MTC")
    ax.set_ylabel("apex gain over one switch (mm)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
