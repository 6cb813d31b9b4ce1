"""The tables of a report, as :class:`~drake_jump.util.tables.Table` objects.

Each builder takes the analyses of the conditions ``{name: JumpAnalysis}`` and returns
one table of raw values:
its CSV keeps full precision, its Markdown and HTML round by each column's format.
Column names are those of the CSV files (their units are in the names, ``_m``, ``_J``,
``_s``, or in the table's title); :mod:`drake_jump.analysis.report` shows every table on
the index page, which writes it as ``NAME.md`` and ``NAME.csv``. :func:`conditions_table`
shows the provenance of the report's manifest (``report.json``) on its index page.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from drake_jump.analysis.bookkeeping import JumpAnalysis
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES
from drake_jump.util.tables import Column, Table

WORK_PARTS: tuple[str, ...] = ("total", "positive", "negative")
"""The parts of each work: all of it, its positive and its negative part."""

WORK_QUANTITIES: tuple[tuple[str, str, str], ...] = tuple(
    (f"{element}_{part}" if part != "total" else f"{element}_work", element, part)
    for element in ("mtc", "ce", "se")
    for part in WORK_PARTS
)
"""Rows of work.csv per condition: (quantity, element, part)."""

JOINT_QUANTITIES: tuple[tuple[str, str], ...] = tuple(
    ("joint_work" if part == "total" else f"joint_{part}", part) for part in WORK_PARTS
)
"""Rows of joint_work.csv per condition: (quantity, part)."""

WORK_FORMAT = ".1f"
"""Work (J) in Markdown and HTML."""

ENERGY_COLUMNS: tuple[Column, ...] = (
    Column("apex height", "m", ".4f", key="apex_height_m"),
    Column("initial CM height", "m", ".4f", key="initial_cm_height_m"),
    Column("rise", "m", ".4f", key="rise_m"),
    Column("take-off", "s", ".4f", key="takeoff_time_s"),
    Column("effective energy gain", "J", ".1f", key="effective_energy_gain_J"),
    Column("horizontal CM kinetic energy", "J", ".2f", key="cm_horizontal_kinetic_energy_J"),
    Column("rotational energy", "J", ".1f", key="rotational_energy_J"),
    Column("relative motion energy", "J", ".1f", key="relative_motion_energy_J"),
    Column("total MTC work", "J", ".1f", key="total_mtc_work_J"),
    Column("efficacy", None, ".4f", key="efficacy_ratio"),
    Column("energy balance residual", "J", ".2g", key="energy_balance_residual_J"),
    Column("energy balance residual fraction", None, ".2g", key="energy_balance_residual_fraction"),
)
"""Columns of energy.csv / energy.md besides the condition: keys of
:meth:`JumpAnalysis.takeoff_numbers <drake_jump.analysis.bookkeeping.JumpAnalysis.takeoff_numbers>`
(unit in the name; efficacy and the residual fraction are ratios)."""

ENERGY_NOTE = (
    "Effective energy = potential energy + vertical kinetic energy of the CM; "
    "efficacy = effective energy gain / total MTC work. The residual is the change of "
    "total mechanical energy minus the total MTC work (zero for an exact simulation)."
)


def _per_name(values: Mapping[str, float], names: Sequence[str]) -> list[float]:
    row = [float(values[n]) for n in names]
    return row + [float(sum(row))]


def _work_columns(names: Sequence[str]) -> tuple[Column, ...]:
    return (
        Column("condition"),
        Column("quantity"),
        *(Column(n, format=WORK_FORMAT) for n in names),
        Column("total", format=WORK_FORMAT),
    )


def work_table(analyses: Mapping[str, JumpAnalysis]) -> Table:
    """``work``: work at take-off per condition and quantity of :data:`WORK_QUANTITIES`
    (MTC, CE and SE work, each total, positive and negative part), J, one column per
    MTC and their total (the numbers of Table 1 of Bobbert (2009))."""
    rows = [
        [name, quantity, *_per_name(getattr(a.work, element).at_takeoff(part), MUSCLE_NAMES)]
        for name, a in analyses.items()
        for quantity, element, part in WORK_QUANTITIES
    ]
    return Table(
        "work",
        "Work at take-off (J, both legs) per MTC: of the MTC, its CE and its SE (`mtc_work`, "
        "`ce_work`, `se_work`), and the positive and negative part of each.",
        _work_columns(MUSCLE_NAMES),
        rows,
    )


def joint_work_table(analyses: Mapping[str, JumpAnalysis]) -> Table:
    """``joint_work``: joint work (joint moment x angular velocity) at take-off per
    condition and quantity of :data:`JOINT_QUANTITIES`, J, one column per joint."""
    rows = [
        [name, quantity, *_per_name(a.work.joint.at_takeoff(part), JOINT_NAMES)]
        for name, a in analyses.items()
        for quantity, part in JOINT_QUANTITIES
    ]
    return Table(
        "joint_work",
        "Joint work at take-off (J, both legs; joint moment x angular velocity), and its "
        "positive and negative part.",
        _work_columns(JOINT_NAMES),
        rows,
    )


def energy_table(analyses: Mapping[str, JumpAnalysis]) -> Table:
    """``energy``: jump height, energies at take-off, efficacy and the energy-balance
    residual per condition (:data:`ENERGY_COLUMNS`)."""
    rows = []
    for name, a in analyses.items():
        numbers = a.takeoff_numbers()
        rows.append([name, *(numbers[c.csv_header] for c in ENERGY_COLUMNS)])
    return Table(
        "energy",
        "Energies at take-off and efficacy (heights m, times s, energies J).",
        (Column("condition"), *ENERGY_COLUMNS),
        rows,
        notes=(ENERGY_NOTE,),
    )


def _origin(source: Mapping[str, Any]) -> str:
    origin = "in memory" if source["file"] is None else str(source["file"])
    if source.get("rerun"):
        diff = source.get("rerun_apex_difference_m")
        origin += " (re-simulated" + (
            f"; apex differs from the file's by {diff:+.2g} m)" if diff is not None else ")"
        )
    return origin


def conditions_table(manifest: Mapping[str, Any]) -> Table:
    """``conditions``: each condition's parameter set, manipulations, control, switch
    times, STIM rise and source (from the report's manifest, ``report.json``)."""
    rows = []
    for name, c in manifest["conditions"].items():
        s = c["source"]
        rate = c["ramp_rate_per_s"]
        rows.append(
            [
                name,
                s["parameter_set"],
                ", ".join(s["manipulations"]) or "none",
                c["control"]["family"],
                ", ".join(f"{t:.4f}" for t in c["switch_times_s"].values()),
                "instant" if not math.isfinite(rate) else f"{rate:g} /s",
                _origin(s),
            ]
        )
    columns = (
        Column("condition"),
        Column("parameter set"),
        Column("manipulations"),
        Column("control"),
        Column("switch-on times SOL..HAM", "s"),
        Column("STIM rise"),
        Column("source"),
    )
    return Table("conditions", "Where each condition comes from.", columns, rows)


__all__ = [
    "ENERGY_COLUMNS",
    "JOINT_QUANTITIES",
    "WORK_QUANTITIES",
    "conditions_table",
    "energy_table",
    "joint_work_table",
    "work_table",
]
