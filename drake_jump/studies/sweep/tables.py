"""The tables of a sweep folder as :class:`~drake_jump.util.tables.Table` objects (a
column's unit in its header, numbers at full precision in CSV), from the rows of its
store alone.

- :func:`tornado_table`: per tornado bar the apex change (mm) per 10 % in each
  direction, re-optimised and with the reference's control, the slope, and the change
  at each factor; sorted by the larger re-optimised change (:func:`tornado_entries`).
- :func:`grid_table`: per grid every point's apex change (mm), re-optimised and with
  the reference's control (:func:`grid_data`), with the highest point in a note.
- :func:`runs_table`: the runs of the store (when, where, points computed, s).
- :func:`points_table`: every row of the store (``points.csv``, its store's column
  names as the header).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.sweep.definition import REFERENCE, Grid, Sweep, number_text
from drake_jump.studies.sweep.outcome import SweepOutcome
from drake_jump.studies.sweep.store import COLUMNS
from drake_jump.util.tables import Column, Table, format_cell

STEP = 0.1
"""The relative change the tornado reports: mm per +10 %."""
MM = "+.1f"
"""The format of an apex change in mm in Markdown and HTML."""
POINT_COLUMNS: tuple[str, ...] = tuple(c for c in COLUMNS if c not in ("control", "provenance"))
"""The store's columns in ``points.csv`` and ``sweep.json`` (all but the control mapping
and the provenance, which the store keeps)."""


def tornado_entries(sweep: Sweep, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per tornado bar: the apex change (mm) at each factor, re-optimised and with the
    reference's control; the change per 10 % in each direction (``low``: from the factor
    below 1 nearest to it, ``high``: above, each scaled to 10 %; NaN without one), the
    least-squares slope per +10 % of the re-optimised changes; sorted by the larger of
    the two re-optimised changes per 10 %."""
    by_id = {r["id"]: r for r in rows}
    ref_apex = by_id.get(REFERENCE, {}).get("apex_m")
    out = []
    for axis in sweep.tornado:
        changes: dict[float, tuple[float | None, float | None]] = {}
        for f in axis.factors:
            r = by_id.get(f"tornado/{axis.label}/{number_text(f)}", {})
            a, b = r.get("apex_m"), r.get("fixed_apex_m")
            if ref_apex is None or a is None:
                changes[f] = (None, None)
                continue
            changes[f] = ((a - ref_apex) * 1000.0, None if b is None else (b - ref_apex) * 1000.0)
        entry: dict[str, Any] = {
            "label": axis.label,
            "property": axis.property,
            "target": ",".join(axis.targets),
            "changes": changes,
        }
        for side, pick in (("low", lambda f: f < 1.0), ("high", lambda f: f > 1.0)):
            near = sorted((f for f in axis.factors if pick(f)), key=lambda f: abs(f - 1.0))
            d, e = changes[near[0]] if near else (None, None)
            scale = STEP / abs(near[0] - 1.0) if near else math.nan
            entry[f"{side}_mm"] = math.nan if d is None else d * scale
            entry[f"fixed_{side}_mm"] = math.nan if e is None else e * scale
        xs = [1.0] + [f for f, (d, _) in changes.items() if d is not None and f != 1.0]
        ys = [0.0] + [d for f, (d, _) in changes.items() if d is not None and f != 1.0]
        entry["slope_mm"] = _slope(xs, ys)
        out.append(entry)

    def size(e: Mapping[str, Any]) -> float:
        values = [abs(e["low_mm"]), abs(e["high_mm"])]
        values = [v for v in values if math.isfinite(v)]
        return -max(values) if values else 0.0

    out.sort(key=size)
    return out


def _slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    if len(x) < 2:
        return math.nan
    return float(np.polyfit(x, y, 1)[0] * STEP)


def tornado_table(outcome: SweepOutcome) -> Table | None:
    """The ``tornado`` table of ``outcome`` (None: the sweep has no tornado)."""
    sweep = outcome.sweep
    if not sweep.tornado:
        return None
    entries = tornado_entries(sweep, outcome.rows)
    factors = sorted({f for a in sweep.tornado for f in a.factors})
    columns = [
        Column("property"),
        Column("re-optimised -10 %", "mm", MM, key="reoptimised_mm_per_minus_10pct"),
        Column("re-optimised +10 %", "mm", MM, key="reoptimised_mm_per_plus_10pct"),
        Column("reference's control -10 %", "mm", MM, key="fixed_control_mm_per_minus_10pct"),
        Column("reference's control +10 %", "mm", MM, key="fixed_control_mm_per_plus_10pct"),
        Column("slope, re-optimised", "mm per +10 %", MM, key="reoptimised_slope_mm_per_10pct"),
    ]
    for f in factors:
        x = number_text(f)
        columns += [
            Column(f"x{x}: re-optimised", "mm", MM, key=f"reoptimised_mm_at_{x}"),
            Column(f"x{x}: reference's control", "mm", MM, key=f"fixed_mm_at_{x}"),
        ]
    rows = [
        [
            e["label"],
            e["low_mm"],
            e["high_mm"],
            e["fixed_low_mm"],
            e["fixed_high_mm"],
            e["slope_mm"],
            *(e["changes"].get(f, (None, None))[k] for f in factors for k in (0, 1)),
        ]
        for e in entries
    ]
    return Table(
        "tornado",
        "Apex change (mm) against the reference when one property changes by 10 % (from "
        "the factors nearest 1 on each side, scaled to 10 %), re-optimised and with the "
        "reference's optimal switch times; the least-squares slope of the re-optimised "
        "changes; then the change at each factor, re-optimised and with the reference's "
        "control (— where the model has no static equilibrium or does not take off, or "
        "the property has no such factor). Sorted by the larger re-optimised change.",
        tuple(columns),
        tuple(tuple(r) for r in rows),
    )


def grid_data(
    grid: Grid, rows: Sequence[Mapping[str, Any]], ref_apex: float | None
) -> dict[str, Any]:
    """A grid's apex changes (mm) as arrays over its axes (re-optimised, reference's
    control), the switch times (ms, after the first) and the optimum's factors."""
    by_id = {r["id"]: r for r in rows}
    shape = tuple(len(a.factors) for a in grid.axes)
    z = np.full(shape, math.nan)
    zf = np.full(shape, math.nan)
    times = np.full((*shape, len(MUSCLE_NAMES)), math.nan)
    for index in itertools.product(*(range(n) for n in shape)):
        combo = [a.factors[i] for a, i in zip(grid.axes, index, strict=True)]
        text = ",".join(
            f"{a.label}={number_text(f)}" for a, f in zip(grid.axes, combo, strict=True)
        )
        r = by_id.get(f"grid/{grid.name}/{text}", {})
        if r.get("apex_m") is not None and ref_apex is not None:
            z[index] = (r["apex_m"] - ref_apex) * 1000.0
            if r.get("fixed_apex_m") is not None:
                zf[index] = (r["fixed_apex_m"] - ref_apex) * 1000.0
            ts = np.array([r[f"switch_{m}_s"] for m in MUSCLE_NAMES], float)
            times[index] = (ts - ts.min()) * 1000.0
    best = None
    if np.isfinite(z).any():
        k = np.unravel_index(np.nanargmax(z), shape)
        best = tuple(a.factors[i] for a, i in zip(grid.axes, k, strict=True))
    return {"z": z, "fixed": zf, "times": times, "best": best}


def grid_table(grid: Grid, data: Mapping[str, Any]) -> Table:
    """The ``grid_NAME`` table of ``grid``: every point (one column per axis, the axes
    varying in their order, the last fastest) with its apex changes of :func:`grid_data`;
    the highest point in a note."""
    axes = grid.axes
    z, zf = data["z"], data["fixed"]
    rows = []
    for index in itertools.product(*(range(len(a.factors)) for a in axes)):
        combo = [a.factors[i] for a, i in zip(axes, index, strict=True)]
        rows.append((*combo, z[index], zf[index]))
    best = data["best"]
    notes = ()
    if best is not None:
        where = ", ".join(f"{a.label} x {number_text(f)}" for a, f in zip(axes, best, strict=True))
        notes = (f"The highest point: {where} ({format_cell(float(np.nanmax(z)), MM)} mm).",)
    return Table(
        f"grid_{grid.name}",
        f"Apex change (mm) against the reference over the grid {grid.name}, at each "
        "combination of the factors: re-optimised, and with the reference's optimal switch "
        "times (— where the model has no static equilibrium or does not take off).",
        (
            *(Column(a.label, format=number_text) for a in axes),
            Column("re-optimised", "mm", MM, key="reoptimised_mm"),
            Column("reference's control", "mm", MM, key="fixed_control_mm"),
        ),
        tuple(rows),
        notes,
    )


def grid_tables(outcome: SweepOutcome) -> list[Table]:
    """The table of each grid of ``outcome``, in the sweep's order."""
    ref_apex = reference_row(outcome).get("apex_m")
    return [grid_table(g, grid_data(g, outcome.rows, ref_apex)) for g in outcome.sweep.grids]


def runs_table(outcome: SweepOutcome) -> Table | None:
    """The ``runs`` table: every run of the store (None: no run recorded)."""
    if not outcome.runs:
        return None
    keys = ("run", "started", "host", "backend", "missing", "computed", "wall_time_s")
    return Table(
        "runs",
        "Runs of this store (wall time —: the run did not end, e.g. it was killed):",
        (
            Column("run"),
            Column("started"),
            Column("host"),
            Column("backend"),
            Column("points missing"),
            Column("computed"),
            Column("wall", "s", ".1f"),
        ),
        tuple(tuple(r[k] for k in keys) for r in outcome.runs),
    )


def points_table(outcome: SweepOutcome) -> Table:
    """The ``points`` table: every row of the store in point order (the columns of
    :data:`POINT_COLUMNS`, named as in the store, whose names carry their units)."""
    return Table(
        "points",
        "Every point of the sweep, one row each (the store's columns).",
        tuple(Column(c) for c in POINT_COLUMNS),
        tuple(tuple(r[c] for c in POINT_COLUMNS) for r in outcome.rows),
    )


def reference_row(outcome: SweepOutcome) -> Mapping[str, Any]:
    """The reference's row of ``outcome`` (empty: not stored)."""
    return next((r for r in outcome.rows if r["id"] == REFERENCE), {})


__all__ = [
    "POINT_COLUMNS",
    "STEP",
    "grid_data",
    "grid_table",
    "grid_tables",
    "points_table",
    "reference_row",
    "runs_table",
    "tornado_entries",
    "tornado_table",
]
