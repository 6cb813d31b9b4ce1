"""The figures of the analysis framework (docs/model.md section 4), headless.

Every function takes the conditions to compare as a mapping ``{name: SimulationResult}``
(a single result is shown as one condition) and returns a matplotlib
:class:`~matplotlib.figure.Figure` made without pyplot, so nothing depends on a
display or on the backend; :func:`save_figure` writes it as PNG and SVG. Each
condition keeps one colour in every figure (:func:`condition_colors`). Time is shown
relative to take-off (t - t_TO, s), so conditions with different push-off durations
line up at the instant that decides the jump.

- :func:`stick_figure`: stick diagrams of the push-off at fixed intervals, with the
  ground reaction force from the toe (the centre of pressure), gravity from the CM and
  the CM marked; one panel per condition.
- :func:`muscle_figure`: per MTC, active state, CE velocity, CE force (with the
  isometric force-length parabola at maximal active state) and cumulative CE work
  against CE length, with arrows in the direction of time; conditions overlaid.
- :func:`time_series_figure`: STIM, active state, MTC force, joint angles and ground
  reaction force against time, aligned at take-off.
- :func:`work_figure`: work per MTC (CE and SE parts) per condition, and the totals.
- :func:`energy_figure`: the energy decomposition over time, per condition.
- :func:`write_animation`: a GIF of the push-off (static background drawn once).
- :func:`write_replay`: a self-contained 3-D replay (Meshcat static HTML) of the plant,
  through the flight to the apex; :func:`replay_meshcat` the quiet, local Meshcat it uses.
"""

from __future__ import annotations

import html
import io
import logging
import math
import zlib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch
from matplotlib.ticker import AutoLocator, Locator
from PIL import Image
from PIL.PngImagePlugin import PngInfo
from pydrake.geometry import Box, Meshcat, MeshcatParams, MeshcatVisualizerParams, Rgba
from pydrake.math import RigidTransform

from drake_jump.analysis.bookkeeping import (
    ENERGY_COMPONENTS,
    SegmentKinematics,
    energy_bookkeeping,
    ground_reaction,
    model_for,
    segment_kinematics,
)
from drake_jump.model import physics
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.diagram import build_replay_diagram
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.util.errors import InputError

FIGURE_FORMATS: tuple[str, ...] = ("png", "svg")
FIGURE_DPI = 110

GRF_COLOR = "tab:red"
GRAVITY_COLOR = "tab:green"

STICK_INTERVAL = 0.05
"""s between the stick figures of :func:`stick_figure`."""
MIN_STICK_INTERVAL = 0.001
"""s, the shortest interval between stick figures: 1 ms is the integrator's step and
draws about 400 sticks of a push-off (a nanosecond would draw hundreds of millions)."""
ARROW_LENGTH_PER_BODY_WEIGHT = 0.25
"""m of arrow per body weight (M g) in the stick figures and the animation."""

REPLAY_SLOW_MOTION = 10.0
"""The 3-D replay runs this many times slower than real time."""
REPLAY_REPETITIONS = 10_000
"""The 3-D replay plays this many times over (hours): it loops like an animated figure, so
a page opened late, or on a slow machine, still shows the jump moving."""

MUSCLE_ROWS: tuple[str, ...] = ("active_state", "ce_velocity", "ce_force", "ce_work")
"""Rows of :func:`muscle_figure`, each plotted against CE length."""

_ROW_LABELS = {
    "active_state": "active state q",
    "ce_velocity": "CE velocity (m/s, + lengthening)",
    "ce_force": "CE force (N)",
    "ce_work": "cumulative CE work (J)",
}

_ENERGY_LABELS = {
    "effective": "effective (PE + vertical CM KE)",
    "cm_horizontal_kinetic": "horizontal CM KE",
    "rotational": "segment rotation",
    "relative_motion": "segment motion relative to CM",
}

Conditions = Mapping[str, SimulationResult] | SimulationResult
Models = Mapping[str, Model] | None


# ----------------------------------------------------------------------------- helpers


def conditions(results: Conditions) -> dict[str, SimulationResult]:
    """The conditions as an ordered ``{name: result}``; a bare result becomes one."""
    if isinstance(results, SimulationResult):
        return {results.model: results}
    if not isinstance(results, Mapping) or not results:
        raise InputError("figures need at least one condition: a mapping {name: SimulationResult}")
    for name, r in results.items():
        if not isinstance(r, SimulationResult):
            raise InputError(
                f"condition {name!r}: expected a SimulationResult, got {type(r).__name__}"
            )
    return dict(results)


def condition_colors(names: Sequence[str]) -> dict[str, tuple]:
    """One colour per condition, in order (matplotlib's tab10 cycle)."""
    palette = colormaps["tab10"].colors
    return {name: palette[i % len(palette)] for i, name in enumerate(names)}


def _model(models: Models, name: str, result: SimulationResult) -> Model:
    return model_for(result, None if models is None else models.get(name))


def save_figure(
    fig: Figure, stem: str | Path, formats: Sequence[str] = FIGURE_FORMATS
) -> list[Path]:
    """Write ``fig`` to ``stem.png``, ``stem.svg`` (or the given formats); the paths.

    The layout computed for the first format is kept for the others (the figure's
    layout engine is switched off after the first file), which saves one layout pass
    per format. The figure is drawn with :func:`_fewer_ticks`: the same picture.
    """
    stem = Path(stem)
    paths = []
    with _fewer_ticks(fig):
        for fmt in formats:
            path = stem.with_name(f"{stem.name}.{fmt}")
            if fmt == "png":
                _save_png(fig, path, FIGURE_DPI)
            else:
                fig.savefig(path, format=fmt, dpi=FIGURE_DPI)
            fig.set_layout_engine("none")
            paths.append(path)
    return paths


def _save_png(fig: Figure, path: Path, dpi: float) -> None:
    """``fig`` drawn by matplotlib as in its PNG files, written as RGB if it is opaque (its
    alpha channel all 255) and compressed with zlib's run-length strategy, which suits a
    plot's flat areas: the same pixels and a file of about the same size, in about 40 %
    less encoding time than matplotlib's RGBA PNG."""
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=dpi)
    shown = fig.dpi
    fig.dpi = dpi  # as savefig does while it draws: the size of its canvas in pixels
    size = fig.canvas.get_width_height(physical=True)
    fig.dpi = shown
    if len(raw.getbuffer()) != 4 * size[0] * size[1]:  # not an RGBA canvas of that size
        fig.savefig(path, format="png", dpi=dpi)
        return
    image = Image.frombuffer("RGBA", size, raw.getbuffer(), "raw", "RGBA", 0, 1)
    if image.getextrema()[3][0] == 255:
        image = image.convert("RGB")
    info = PngInfo()
    info.add_text(
        "Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    )
    image.save(path, format="png", dpi=(dpi, dpi), pnginfo=info, compress_type=zlib.Z_RLE)


class _InView(Locator):
    """The ticks of ``locator`` (matplotlib's default, :class:`AutoLocator`) inside the
    view: those matplotlib draws. It creates, places and labels a tick for every
    location its locator gives, about a third of them outside the view and not drawn."""

    def __init__(self, locator: Locator) -> None:
        self.locator = locator

    def __call__(self):
        vmin, vmax = self.axis.get_view_interval()
        ticks = np.asarray(self.locator.tick_values(vmin, vmax))
        low, high = min(vmin, vmax), max(vmin, vmax)
        slack = 1e-10 * (high - low)  # matplotlib's test of a tick inside the view
        inside = ticks[(ticks >= low - slack) & (ticks <= high + slack)]
        # the labels' format depends on the locations only through their spacing,
        # unless fewer than two are left
        return inside if len(inside) >= 2 else ticks

    def tick_values(self, vmin, vmax):
        return self.locator.tick_values(vmin, vmax)

    def view_limits(self, vmin, vmax):
        return self.locator.view_limits(vmin, vmax)

    def nonsingular(self, v0, v1):
        return self.locator.nonsingular(v0, v1)


@contextmanager
def _fewer_ticks(fig: Figure) -> Iterator[None]:
    """While drawing ``fig``: no ticks outside the view (:class:`_InView` for every axis
    with matplotlib's default locator), and no placing of empty axis labels (which costs
    the axis a second pass over its tick labels). The same picture; the figure is left
    as it was."""
    undo = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            locator = axis.get_major_locator()
            if type(locator) is AutoLocator:  # shared axes share it: replaced once
                default = axis.isDefault_majloc
                axis.set_major_locator(_InView(locator))
                undo.append((axis, locator, locator.axis, default))
            if axis._autolabelpos and not axis.label.get_text():
                axis._autolabelpos = False
                undo.append((axis, None, None, None))
    try:
        yield
    finally:
        for axis, locator, owner, default in reversed(undo):
            if locator is None:
                axis._autolabelpos = True
            else:
                axis.set_major_locator(locator)
                locator.set_axis(owner)
                axis.isDefault_majloc = default


def _relative_time(result: SimulationResult) -> np.ndarray:
    return result.time - result.time[-1]


def _time_arrows(ax: Axes, x: np.ndarray, y: np.ndarray, color, fractions=(0.2, 0.5, 0.8)) -> None:
    """Arrowheads along the curve (x, y) pointing in the direction of time.

    Placed at the given fractions of the curve's length measured in units of the
    curve's own x and y ranges, so that they fall on the parts where it moves.
    """
    xr = float(np.ptp(x)) or 1.0
    yr = float(np.ptp(y)) or 1.0
    step = np.hypot(np.diff(x) / xr, np.diff(y) / yr)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    if arc[-1] <= 0:
        return
    for f in fractions:
        i = int(np.searchsorted(arc, f * arc[-1]))
        j = int(np.searchsorted(arc, arc[i] + 0.02 * arc[-1]))
        i, j = min(i, len(x) - 2), min(max(j, i + 1), len(x) - 1)
        ax.annotate(
            "",
            xy=(x[j], y[j]),
            xytext=(x[i], y[i]),
            arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.0, "mutation_scale": 11},
        )


def _arrow(ax: Axes, tail, tip, color) -> FancyArrowPatch:
    patch = FancyArrowPatch(
        tuple(tail),
        tuple(tip),
        arrowstyle="-|>",
        mutation_scale=10,
        color=color,
        lw=1.4,
        shrinkA=0,
        shrinkB=0,
        zorder=4,
    )
    ax.add_patch(patch)
    return patch


def _stick_legend_handles() -> list:
    return [
        Line2D(
            [],
            [],
            color=GRF_COLOR,
            lw=1.4,
            label=f"ground reaction force, from the toe (centre of pressure); "
            f"{ARROW_LENGTH_PER_BODY_WEIGHT} m = body weight",
        ),
        Line2D([], [], color=GRAVITY_COLOR, lw=1.4, label="gravity M g, from the CM"),
        Line2D([], [], ls="", marker="o", mfc="white", mec="k", label="whole-body CM"),
    ]


# ----------------------------------------------------------------------------- sticks


@dataclass(frozen=True)
class _StickFrames:
    """What the stick figures and the animation draw at chosen instants."""

    kinematics: SegmentKinematics
    grf: np.ndarray
    """Ground reaction force (x, z), N, (m, 2)."""
    cop: np.ndarray
    """Its centre of pressure (x, z), m, (m, 2): the toe unless there is a heel contact."""
    weight: float
    """Body weight M g, N."""

    @property
    def grf_tips(self) -> np.ndarray:
        """Tips of the force arrows drawn from the centre of pressure, m, (m, 2)."""
        return self.cop + self.grf / self.weight * ARROW_LENGTH_PER_BODY_WEIGHT


def _stick_frames(result: SimulationResult, model: Model, times: np.ndarray) -> _StickFrames:
    kin = segment_kinematics(result, model, times)
    grf, cop = ground_reaction(result, model, times)
    return _StickFrames(kin, grf, cop, float(kin.masses.sum() * GRAVITY))


def _draw_stick(ax: Axes, frames: _StickFrames, j: int, color, dx: float = 0.0) -> None:
    """Stick figure ``j`` of ``frames`` shifted by ``dx`` (m) along x, with its CM and
    the arrows of the ground reaction force and of gravity."""
    shift = np.array([dx, 0.0])
    pts = frames.kinematics.joint_positions[j] + shift
    c = frames.kinematics.whole_body_cm_position[j] + shift
    ax.plot(pts[:, 0], pts[:, 1], "-o", color=color, lw=2.0, ms=2.5, zorder=3)
    ax.plot(*c, ls="", marker="o", ms=6, color="k", mfc="white", mec="k", zorder=5)
    _arrow(ax, frames.cop[j] + shift, frames.grf_tips[j] + shift, GRF_COLOR)
    _arrow(ax, c, c - np.array([0.0, ARROW_LENGTH_PER_BODY_WEIGHT]), GRAVITY_COLOR)


def _frame_points(frames: _StickFrames, j: int) -> np.ndarray:
    """Every point stick ``j`` draws (joints, CM, arrow ends), m, (k, 2)."""
    cm = frames.kinematics.whole_body_cm_position[j]
    return np.vstack(
        [
            frames.kinematics.joint_positions[j],
            cm,
            cm - [0.0, ARROW_LENGTH_PER_BODY_WEIGHT],
            frames.cop[j],
            frames.grf_tips[j],
        ]
    )


def _set_limits(ax: Axes, drawn: np.ndarray, margin: float = 0.08) -> None:
    """Axis limits around the points ``drawn`` (k, 2), m, with the floor in view."""
    lo, hi = drawn.min(axis=0), drawn.max(axis=0)
    ax.set_xlim(lo[0] - margin, hi[0] + margin)
    ax.set_ylim(min(lo[1], 0.0) - 2 * margin, hi[1] + margin)


def stick_figure(
    results: Conditions, models: Models = None, interval: float = STICK_INTERVAL
) -> Figure:
    """Stick diagrams of each condition's push-off every ``interval`` s before take-off.

    One panel per condition, all at the same scale; the sticks run left to right in
    time (each drawn with its toe shifted along x), labelled with t - t_TO. Arrows: the
    ground reaction force from the toe, which is the centre of pressure, and gravity
    M g from the whole-body CM (white dot), both at :data:`ARROW_LENGTH_PER_BODY_WEIGHT`
    m per body weight.
    """
    runs = conditions(results)
    if not (isinstance(interval, (int, float)) and MIN_STICK_INTERVAL <= interval < math.inf):
        raise InputError(
            f"interval: must be a number of seconds >= {MIN_STICK_INTERVAL:g}, got {interval!r}"
        )
    colors = condition_colors(list(runs))
    panels = []
    for name, r in runs.items():
        t_to = float(r.time[-1])
        count = int(np.floor(t_to / interval + 1e-9)) + 1
        times = (t_to - interval * np.arange(count))[::-1]
        frames = _stick_frames(r, _model(models, name, r), times)
        toe = frames.kinematics.joint_positions[:, :1, :]
        spacing = float(np.ptp((frames.kinematics.joint_positions - toe)[..., 0])) + 0.12
        shifts = spacing * np.arange(count) - toe[:, 0, 0]
        extent = np.vstack([_frame_points(frames, j) + [shifts[j], 0.0] for j in range(count)])
        panels.append((name, t_to, times, frames, spacing, shifts, extent))
    # one scale for all panels: widths proportional to their x ranges, one z range
    margin = 0.08
    x_ranges = [float(np.ptp(p[-1][:, 0])) + 2 * margin for p in panels]
    z_low = min(0.0, *(float(p[-1][:, 1].min()) for p in panels)) - 2 * margin
    z_high = max(float(p[-1][:, 1].max()) for p in panels) + margin
    inch_per_m = 2.0
    fig = Figure(
        figsize=(inch_per_m * sum(x_ranges) + 0.8 * len(runs), inch_per_m * (z_high - z_low) + 1.6),
        layout="constrained",
    )
    axes = fig.subplots(1, len(runs), squeeze=False, width_ratios=x_ranges)[0]
    for ax, (name, t_to, times, frames, spacing, shifts, extent) in zip(axes, panels, strict=True):
        for j, t in enumerate(times):
            _draw_stick(ax, frames, j, colors[name], shifts[j])
            ax.text(j * spacing, -0.05, f"{t - t_to:+.2f} s", ha="center", va="top", fontsize=7)
        ax.axhline(0.0, color="0.5", lw=0.8, zorder=1)
        ax.set_xlim(extent[:, 0].min() - margin, extent[:, 0].max() + margin)
        ax.set_ylim(z_low, z_high)
        ax.set_aspect("equal")
        ax.set_title(f"{name}: every {interval * 1000:.0f} ms to take-off", fontsize=10)
        ax.set_xlabel("x (m; each stick shifted)")
        ax.set_ylabel("z (m)")
    fig.legend(handles=_stick_legend_handles(), loc="outside lower center", ncols=3, fontsize=8)
    return fig


# ----------------------------------------------------------------------------- muscles


def muscle_figure(results: Conditions, models: Models = None) -> Figure:
    """Per MTC (columns), active state, CE velocity, CE force and cumulative CE work
    (rows, :data:`MUSCLE_ROWS`) against CE length (m); conditions overlaid.

    A circle marks the start, arrowheads the direction of time. The CE-force panels
    show each condition's isometric force-length parabola at maximal active state
    (F_isom(l_CE) F_max, dashed): how far below it the CE force runs is the cost of
    shortening velocity and submaximal activation.
    """
    runs = conditions(results)
    colors = condition_colors(list(runs))
    # a fixed layout: constrained layout costs seconds with 24 panels
    fig = Figure(figsize=(19, 11))
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.09, top=0.97, wspace=0.3, hspace=0.12)
    axes = fig.subplots(len(MUSCLE_ROWS), len(MUSCLE_NAMES), sharex="col", squeeze=False)
    for name, r in runs.items():
        params = _model(models, name, r).parameters
        color = colors[name]
        for i, muscle in enumerate(MUSCLE_NAMES):
            x = r.ce_length[:, i]
            series = {
                "active_state": r.active_state[:, i],
                "ce_velocity": r.ce_velocity[:, i],
                "ce_force": r.ce_force[:, i],
                "ce_work": r.ce_work[:, i],
            }
            for row, key in enumerate(MUSCLE_ROWS):
                ax = axes[row, i]
                y = series[key]
                ax.plot(x, y, color=color, lw=1.4)
                ax.plot(x[0], y[0], ls="", marker="o", ms=4, color=color)
                _time_arrows(ax, x, y, color)
            m = params.muscle(muscle)
            pad = 0.1 * (float(np.ptp(x)) or m.optimal_ce_length)
            lengths = np.linspace(x.min() - pad, x.max() + pad, 120)
            isometric = (
                physics.force_length_v(
                    lengths / m.optimal_ce_length,
                    m.force_length_width,
                    params.contractile.min_isometric_force,
                )
                * m.max_isometric_force
            )
            axes[MUSCLE_ROWS.index("ce_force"), i].plot(
                lengths, isometric, "--", color=color, lw=0.9
            )
    for i, muscle in enumerate(MUSCLE_NAMES):
        axes[0, i].set_title(muscle)
        axes[-1, i].set_xlabel("CE length (m)")
    for row, key in enumerate(MUSCLE_ROWS):
        axes[row, 0].set_ylabel(_ROW_LABELS[key])
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=colors[n], lw=1.4, label=n) for n in runs]
    handles.append(
        Line2D(
            [],
            [],
            color="0.3",
            ls="--",
            lw=0.9,
            label="isometric force-length, maximal active state",
        )
    )
    handles.append(Line2D([], [], color="0.3", ls="", marker="o", ms=4, label="start"))
    fig.legend(handles=handles, loc="lower center", ncols=len(handles), fontsize=9)
    return fig


# ----------------------------------------------------------------------------- time series


def time_series_figure(results: Conditions, models: Models = None) -> Figure:
    """STIM, active state and MTC force per MTC; joint angles; ground reaction force.

    Against t - t_TO (s). Rows: STIM (6 panels), active state (6), MTC force F_SE (6),
    anatomical joint angles ankle, knee, hip (3, deg) and ground reaction force
    horizontal and vertical (2, N): 23 panels.
    """
    runs = conditions(results)
    colors = condition_colors(list(runs))
    fig = Figure(figsize=(19, 13))  # a fixed layout, as in muscle_figure
    grid = fig.add_gridspec(
        5, 6, left=0.05, right=0.99, bottom=0.08, top=0.97, wspace=0.3, hspace=0.35
    )
    muscle_rows = (
        ("stim", "STIM"),
        ("active_state", "active state q"),
        ("se_force", "MTC force (N)"),
    )
    first = None
    muscle_axes = {}
    for row, (key, label) in enumerate(muscle_rows):
        for i, muscle in enumerate(MUSCLE_NAMES):
            ax = fig.add_subplot(grid[row, i], sharex=first)
            first = first or ax
            muscle_axes[key, i] = ax
            if row == 0:
                ax.set_title(muscle)
            if i == 0:
                ax.set_ylabel(label)
    joint_axes = [fig.add_subplot(grid[3, 2 * j : 2 * j + 2], sharex=first) for j in range(3)]
    grf_axes = [fig.add_subplot(grid[4, 3 * j : 3 * j + 3], sharex=first) for j in range(2)]
    for name, r in runs.items():
        t = _relative_time(r)
        color = colors[name]
        for (key, i), ax in muscle_axes.items():
            ax.plot(t, getattr(r, key)[:, i], color=color, lw=1.2)
        for j, ax in enumerate(joint_axes):
            ax.plot(t, np.degrees(r.joint_angles[:, j]), color=color, lw=1.2)
        grf, _ = ground_reaction(r, _model(models, name, r))
        for j, ax in enumerate(grf_axes):
            ax.plot(t, grf[:, j], color=color, lw=1.2)
    for j, ax in enumerate(joint_axes):
        ax.set_title(f"{JOINT_NAMES[j]} angle")
        ax.set_ylabel("deg (180 = extended)")
    grf_axes[0].set_title("horizontal ground reaction force")
    grf_axes[1].set_title("vertical ground reaction force")
    for ax in grf_axes:
        ax.set_ylabel("N")
        ax.set_xlabel("t - t_take-off (s)")
    for ax in fig.axes:
        ax.axvline(0.0, color="0.4", lw=0.7, ls=":")
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=colors[n], lw=1.2, label=n) for n in runs]
    fig.legend(handles=handles, loc="lower center", ncols=len(handles), fontsize=9)
    return fig


# ----------------------------------------------------------------------------- work, energy


def work_figure(results: Conditions, models: Models = None) -> Figure:
    """Work per MTC per condition at take-off (CE solid, SE hatched on top: together the
    MTC work), and per condition the total MTC work beside the effective energy gain,
    labelled with the efficacy ratio. Two panels."""
    runs = conditions(results)
    colors = condition_colors(list(runs))
    fig = Figure(figsize=(12, 4.6), layout="constrained")
    ax, ax_total = fig.subplots(1, 2, width_ratios=(3, 1.3))
    width = 0.8 / len(runs)
    x = np.arange(len(MUSCLE_NAMES))
    for c, (name, r) in enumerate(runs.items()):
        ce, se = r.ce_work[-1], r.se_work[-1]
        pos = x - 0.4 + width * (c + 0.5)
        ax.bar(pos, ce, width, color=colors[name], edgecolor="k", lw=0.5)
        ax.bar(
            pos,
            se,
            width,
            bottom=ce,
            color=colors[name],
            edgecolor="k",
            lw=0.5,
            hatch="///",
            alpha=0.6,
        )
        for xi, total in zip(pos, r.mtc_work[-1], strict=True):
            ax.text(xi, total, f"{total:.0f}", ha="center", va="bottom", fontsize=7)
        energy = energy_bookkeeping(r, _model(models, name, r))
        work = float(r.mtc_work[-1].sum())
        gain = float(energy.effective[-1] - energy.effective[0])
        ax_total.bar(c - 0.2, work, 0.4, color=colors[name], edgecolor="k", lw=0.5)
        ax_total.bar(c + 0.2, gain, 0.4, color=colors[name], edgecolor="k", lw=0.5, alpha=0.45)
        ax_total.text(c, work, f"{energy.efficacy_ratio:.1%}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, MUSCLE_NAMES)
    ax.set_ylabel("work at take-off (J)")
    ax.set_title("work per MTC: CE (solid) + SE (hatched) = MTC")
    ax.axhline(0.0, color="k", lw=0.6)
    ax_total.set_xticks(np.arange(len(runs)), list(runs), rotation=20)
    ax_total.set_ylabel("J")
    ax_total.set_title("total MTC work | effective energy gain\n(label: efficacy)", fontsize=9)
    handles = [Patch(color=colors[n], label=n) for n in runs]
    handles += [Patch(facecolor="white", edgecolor="k", hatch="///", label="SE part")]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    return fig


def energy_figure(results: Conditions, models: Models = None) -> Figure:
    """Energy decomposition over the push-off, one panel per condition (J, from the start).

    The changes of effective energy, horizontal CM kinetic energy, rotational energy and
    energy of segment motion relative to the CM, stacked; the cumulative total MTC work
    as a dashed line, which the stack's top follows (energy balance).
    """
    runs = conditions(results)
    fig = Figure(figsize=(5.2 * len(runs), 4.2), layout="constrained")
    axes = fig.subplots(1, len(runs), sharey=True, squeeze=False)[0]
    palette = colormaps["Set2"].colors
    for ax, (name, r) in zip(axes, runs.items(), strict=True):
        e = energy_bookkeeping(r, _model(models, name, r))
        t = _relative_time(r)
        parts = [e.component(k) - e.component(k)[0] for k in ENERGY_COMPONENTS]
        ax.stackplot(
            t,
            parts,
            labels=[_ENERGY_LABELS[k] for k in ENERGY_COMPONENTS],
            colors=palette[: len(parts)],
            alpha=0.85,
        )
        ax.plot(t, e.total_mtc_work, "k--", lw=1.2, label="total MTC work")
        ax.set_title(f"{name}: efficacy {e.efficacy_ratio:.1%}")
        ax.set_xlabel("t - t_take-off (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("energy change from the start (J)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8)
    return fig


# ----------------------------------------------------------------------------- animation


def write_animation(
    results: Conditions,
    path: str | Path,
    models: Models = None,
    frame_step: float = 0.01,
    fps: float = 10.0,
    dpi: float = 90.0,
) -> Path:
    """A GIF of the push-off of every condition side by side, aligned at take-off.

    One frame every ``frame_step`` s of model time, played at ``fps`` frames per
    second (by default 10 times slower than real time); a condition whose push-off
    starts later than the longest one waits in its start posture.
    """
    runs = conditions(results)
    if not (frame_step > 0 and fps > 0):
        raise InputError("frame_step and fps must be > 0")
    colors = condition_colors(list(runs))
    longest = max(float(r.time[-1]) for r in runs.values())
    count = int(np.ceil(longest / frame_step - 1e-9)) + 1
    tau = np.linspace(-longest, 0.0, count)
    fig = Figure(figsize=(2.8 * len(runs), 4.2))  # the default subplot parameters
    axes = fig.subplots(1, len(runs), squeeze=False)[0]
    frames = []
    for ax, (name, r) in zip(axes, runs.items(), strict=True):
        t_to = float(r.time[-1])
        times = np.clip(t_to + tau, 0.0, t_to)
        sticks = _stick_frames(r, _model(models, name, r), times)
        (stick,) = ax.plot([], [], "-o", color=colors[name], lw=2.5, ms=3, zorder=3)
        (cm_dot,) = ax.plot(
            [], [], ls="", marker="o", ms=7, color="k", mfc="white", mec="k", zorder=5
        )
        grf_arrow = _arrow(ax, (0, 0), (0, 0), GRF_COLOR)
        gravity_arrow = _arrow(ax, (0, 0), (0, 0), GRAVITY_COLOR)
        _set_limits(ax, np.vstack([_frame_points(sticks, k) for k in range(len(times))]))
        ax.set_aspect("equal")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_axis_off()  # no ticks to recompute in every frame; the floor is drawn
        ax.set_title(name, fontsize=10)
        frames.append((sticks, stick, cm_dot, grf_arrow, gravity_arrow))
    clock = fig.suptitle(f"t - t_take-off = {tau[0]:+.3f} s")
    # every frame is the static background (drawn once) with the moving artists drawn
    # over it, in each axes in its z-order: the pixels of a full redraw of the figure,
    # without redrawing the axes, titles and floor in every frame
    moving = [
        (ax, sorted(frame[1:], key=lambda artist: artist.get_zorder()))
        for ax, frame in zip(axes, frames, strict=True)
    ]
    for artist in (clock, *(a for _, artists in moving for a in artists)):
        artist.set_animated(True)
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k, t in enumerate(tau):
        for sticks, stick, cm_dot, grf_arrow, gravity_arrow in frames:
            pts = sticks.kinematics.joint_positions[k]
            cm = sticks.kinematics.whole_body_cm_position[k]
            stick.set_data(pts[:, 0], pts[:, 1])
            cm_dot.set_data([cm[0]], [cm[1]])
            grf_arrow.set_positions(tuple(sticks.cop[k]), tuple(sticks.grf_tips[k]))
            gravity_arrow.set_positions(tuple(cm), (cm[0], cm[1] - ARROW_LENGTH_PER_BODY_WEIGHT))
        clock.set_text(f"t - t_take-off = {t:+.3f} s")
        canvas.restore_region(background)
        for ax, artists in moving:
            for artist in artists:
                ax.draw_artist(artist)
        fig.draw_artist(clock)
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
        # as matplotlib's PillowWriter: opaque frames as RGB, which GIF quantizes better
        images.append(image.copy() if image.getextrema()[3][0] < 255 else image.convert("RGB"))
    path = Path(path)
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=int(1000 / fps),
        loop=0,
    )
    return path


# ----------------------------------------------------------------------------- 3-D replay


@contextmanager
def replay_meshcat() -> Iterator[Meshcat]:
    """A Meshcat for writing replays: on an ephemeral port of localhost only, started
    without its "listening" log line, and dropped (its server closed) at the end.

    The caller must not keep a reference to it after the ``with`` block.
    """
    log = logging.getLogger("drake")
    level = log.level
    log.setLevel(max(level, logging.WARNING))
    try:
        meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
    finally:
        log.setLevel(level)
    try:
        yield meshcat
    finally:
        meshcat.Delete()
        meshcat.DeleteRecording()
        del meshcat  # the last reference: its server thread and port are released


def replay_motion(
    result: SimulationResult,
    slow_motion: float = REPLAY_SLOW_MOTION,
    frames_per_second: float = 64.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frames of a replay: shown time (s, ``slow_motion`` times model time), the
    plant's positions ``q`` (frames, 4) and the translation (x, z) of the whole body
    (frames, 2), m.

    To take-off the recorded positions, no translation; then the flight to the apex:
    the body rigid in its take-off posture, moved with the CM on its ballistic path
    (take-off velocity, gravity), so the last frame's CM is at the apex height.
    """
    if not (slow_motion > 0 and frames_per_second > 0):
        raise InputError("slow_motion and frames_per_second must be > 0")
    t_to = float(result.time[-1])
    vx, vz = (float(v) for v in result.cm_velocity[-1])
    t_end = t_to + max(vz, 0.0) / GRAVITY
    count = int(np.ceil(t_end * slow_motion * frames_per_second)) + 1
    shown = np.linspace(0.0, t_end * slow_motion, count)
    model_time = np.minimum(shown / slow_motion, t_end)
    push = np.minimum(model_time, t_to)
    q = np.stack(
        [np.interp(push, result.time, result.q[:, j]) for j in range(result.q.shape[1])],
        axis=1,
    )
    tau = np.maximum(model_time - t_to, 0.0)
    offset = np.stack([vx * tau, vz * tau - 0.5 * GRAVITY * tau**2], axis=1)
    return shown, q, offset


_LABEL_STYLE = (
    "position:fixed;top:12px;left:12px;z-index:10;padding:4px 10px;"
    "font:bold 18px sans-serif;color:#222;background:rgba(255,255,255,0.85);"
    "border-radius:4px;pointer-events:none"
)


def _labelled(page: str, label: str) -> str:
    """Meshcat's static page with ``label`` as its title and shown over the scene."""
    text = html.escape(label)
    page = page.replace("<title>Drake MeshCat</title>", f"<title>{text}</title>", 1)
    return page.replace(
        "<body>",
        f'<body>\n  <div id="condition-label" style="{_LABEL_STYLE}">{text}</div>',
        1,
    )


def write_replay(
    result: SimulationResult,
    path: str | Path,
    model: Model | None = None,
    meshcat=None,
    slow_motion: float = REPLAY_SLOW_MOTION,
    frames_per_second: float = 64.0,
    label: str | None = None,
) -> Path:
    """A self-contained HTML page replaying the jump in 3-D (Meshcat): the push-off and
    the flight to the apex (:func:`replay_motion`).

    The Diagram of :func:`drake_jump.sim.diagram.build_replay_diagram` (the plant from the
    SDF with its visual geometry, and a MeshcatVisualizer) is set to the recorded
    positions ``slow_motion`` times slower than real time and recorded, the flight as a
    translation of the whole body; the recording is saved with ``Meshcat.StaticHtml()``,
    which needs no server to view. ``label`` (default: the parameter set) is the page's
    title and is shown over the scene. ``meshcat``: an existing
    :class:`pydrake.geometry.Meshcat` to reuse (its scene is cleared); by default one of
    :func:`replay_meshcat` for the call.
    """
    shown, q, offset = replay_motion(result, slow_motion, frames_per_second)
    model = model_for(result, model)
    if meshcat is None:
        with replay_meshcat() as own:
            return write_replay(result, path, model, own, slow_motion, frames_per_second, label)
    meshcat.Delete()
    meshcat.DeleteRecording()
    replay = build_replay_diagram(model.parameters, meshcat, 1.0 / frames_per_second)
    context = replay.diagram.CreateDefaultContext()
    plant = replay.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    meshcat.SetObject("floor", Box(1.6, 0.8, 0.01), Rgba(0.8, 0.8, 0.8, 1.0))
    meshcat.SetTransform("floor", RigidTransform([0.1, 0.0, -0.005]))
    meshcat.SetCameraPose(np.array([0.4, -3.2, 1.1]), np.array([0.1, 0.0, 0.8]))
    recording = replay.visualizer.StartRecording(False)
    recording.set_repetitions(REPLAY_REPETITIONS)  # plays on like an animated figure
    root = MeshcatVisualizerParams().prefix  # build_replay_diagram's; all bodies under it
    for k, t in enumerate(shown):
        context.SetTime(float(t))
        plant.SetPositions(plant_context, q[k])
        replay.diagram.ForcedPublish(context)
        recording.SetTransform(
            recording.frame(float(t)), root, RigidTransform([offset[k, 0], 0.0, offset[k, 1]])
        )
    replay.visualizer.StopRecording()
    replay.visualizer.PublishRecording()
    path = Path(path)
    page = meshcat.StaticHtml()
    path.write_text(_labelled(page, label if label is not None else result.model), encoding="utf-8")
    return path


__all__ = [
    "FIGURE_FORMATS",
    "condition_colors",
    "conditions",
    "energy_figure",
    "muscle_figure",
    "save_figure",
    "stick_figure",
    "time_series_figure",
    "replay_meshcat",
    "replay_motion",
    "work_figure",
    "write_animation",
    "write_replay",
]
