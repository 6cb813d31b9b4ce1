"""The tables of a study folder, built from its outcome, and its findings in words.

Each table of a study is a :class:`~drake_jump.util.tables.Table` (columns with units
and formats, rows of raw values) built by one function of the outcome. They are listed
once, in :data:`STUDY_TABLES`: the study folder (:mod:`drake_jump.studies.folder`)
writes each as ``NAME.md`` and ``NAME.csv``, shows it on its index page and names its
files there; ``drake-jump study`` prints the summary. Adding a table to a study is one
entry there.

- ``summary``: per condition its status, apex height, rise, take-off time, total MTC
  work, efficacy and the jumps of its optimisation (the errors of failed conditions);
- ``seeds``: the optimum of each seed of conditions optimised with several;
- ``published``: the study's published figures beside ours (studies that give them);
- ``switch_times``: switch(-on) times relative to the first and their changes;
- ``sensitivity``: height lost per 5 ms shift of each time of an optimum.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.studies.outcome import StudyOutcome
from drake_jump.util.checks import MUSCLES
from drake_jump.util.tables import Column, Formatted, Table

# ----------------------------------------------------------------------------- summary


def summary_table(outcome: StudyOutcome) -> Table:
    """Per condition: name, status, apex (m), rise (m), take-off time (s), total MTC
    work (J), efficacy, evaluations (and, when some condition was optimised with
    several seeds, the spread of their optima, mm); the errors of failed conditions
    below it."""
    spread = any("seeds" in (c.optimization or {}) for c in outcome.conditions.values())
    columns = [
        Column("condition"),
        Column("status"),
        Column("apex", "m", ".4f"),
        Column("rise", "m", ".4f"),
        Column("take-off", "s", ".4f"),
        Column("total MTC work", "J", ".1f"),
        Column("efficacy", None, ".4f"),
        Column("evaluations"),
    ]
    if spread:
        columns.append(Column("seed spread", "mm", ".3f"))
    rows = []
    for name, c in outcome.conditions.items():
        seeds = (c.optimization or {}).get("seeds")
        extra = [None if seeds is None else seeds["spread_mm"]] if spread else []
        if c.result is None:
            rows.append([name, c.status, None, None, None, None, None, None, *extra])
            continue
        s = c.result.summary
        rows.append(
            [
                name,
                c.status,
                s["apex_height_m"],
                s["rise_m"],
                s["takeoff_time_s"],
                s["total_mtc_work_J"],
                s["efficacy_ratio"],
                None if c.optimization is None else c.optimization["evaluations"],
                *extra,
            ]
        )
    errors = [
        f"- **{n}** ({c.status}): {c.error}" for n, c in outcome.conditions.items() if c.error
    ]
    return Table(
        "summary",
        "Each condition's jump: apex height, rise of the CM from the start to the apex, "
        "take-off time, total MTC work and efficacy, and the jumps its optimisation "
        "simulated.",
        columns,
        rows,
        notes=errors,
    )


def seed_table(outcome: StudyOutcome) -> Table | None:
    """The optimum of each seed of the conditions optimised with several, and their
    spread (None when there are none)."""
    rows = []
    for name, c in outcome.conditions.items():
        seeds = (c.optimization or {}).get("seeds")
        if seeds is None:
            continue
        for r in seeds["runs"]:
            rows.append(
                [
                    name,
                    r["seed"],
                    r["apex_height_m"],
                    seeds["spread_mm"],
                    r["status"],
                    r["evaluations"],
                ]
            )
    if not rows:
        return None
    return Table(
        "seeds",
        "Optimisations with several seeds (the best is the condition's control; the "
        "spread of their optima shows how well they converged):",
        [
            Column("condition"),
            Column("seed"),
            Column("optimum", "m", ".5f"),
            Column("spread", "mm", ".3f"),
            Column("status"),
            Column("jumps"),
        ],
        rows,
    )


# ----------------------------------------------------------------------------- switch times


def timing_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Change (s) of each MTC's switch time relative to the mean switch time of the other
    five: positive when it now switches later relative to the rest. From an equilibrium
    start only differences of switch times matter, and this measure does not depend on
    which MTC happens to switch first."""

    def relative_to_others(ts: np.ndarray) -> np.ndarray:
        ts = np.asarray(ts, float)
        n = len(ts)
        return ts - (ts.sum() - ts) / (n - 1)

    return relative_to_others(after) - relative_to_others(before)


FIRST_SWITCH = "relative to the first switch"
"""The ``times`` of a row of switch times (the others: ``change from BASELINE``)."""


def switch_time_table(outcome: StudyOutcome) -> Table:
    """Switch(-on) times relative to the first (ms) and the order of switching, then for
    each comparison the change from its baseline (ms)."""
    rows: list[list[Any]] = []
    for name, c in outcome.conditions.items():
        if c.switch_times_s is None:
            continue
        rel = (c.switch_times_s - c.switch_times_s.min()) * 1000
        order = " → ".join(MUSCLES[i] for i in np.argsort(c.switch_times_s, kind="stable"))
        rows.append([name, FIRST_SWITCH, *rel, order])
    for comparison in outcome.study.comparisons:
        for pair in comparison.pairs:
            base = outcome.conditions[pair.baseline]
            c = outcome.conditions[pair.condition]
            if base.switch_times_s is None or c.switch_times_s is None:
                continue
            d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
            rows.append(
                [
                    pair.condition,
                    f"change from {pair.baseline}",
                    *[Formatted(v, "+.1f") for v in d],
                    None,
                ]
            )
    return Table(
        "switch_times",
        f"Switch times {FIRST_SWITCH} (ms), and the order of switching; a row "
        "'change from B' gives the change from B of each switch time relative to the "
        "mean switch time of the other five MTCs (ms; + = later).",
        [Column("condition"), Column("times"), *(Column(m, "ms", ".1f") for m in MUSCLES)]
        + [Column("order")],
        rows,
    )


# ----------------------------------------------------------------------------- sensitivity


SHIFTS = ("earlier_mm", "later_mm")
"""The shifts of :attr:`~drake_jump.studies.outcome.ConditionOutcome.sensitivity`."""


def sensitivity_table(outcome: StudyOutcome) -> Table:
    """The sensitivity of each optimum: per condition and shift, the height lost (mm)
    per time of the control (a column per time of any condition, e.g. the six switch
    times of squat jumps; a dash for a time the condition's control does not have)."""
    optimised = {n: c.sensitivity for n, c in outcome.conditions.items() if c.sensitivity}
    times = list(dict.fromkeys(t for found in optimised.values() for t in found)) or list(MUSCLES)
    rows = [
        [name, key, *[found.get(t, {}).get(key) for t in times]]
        for name, found in optimised.items()
        for key in SHIFTS
    ]
    return Table(
        "sensitivity",
        "Apex height lost (mm) when one switch time alone moves by 5 ms (`earlier_mm`, "
        "`later_mm`; the others fixed); small numbers mark directions in which the "
        "optimum is flat.",
        [Column("condition"), Column("shift"), *(Column(t, "mm", ".2f") for t in times)],
        rows,
    )


# ----------------------------------------------------------------------------- published


def published_table(outcome: StudyOutcome) -> Table | None:
    """The study's published figures beside ours, with the differences (ours -
    published); None for a study without them."""
    published = outcome.study.published
    if not published:
        return None
    rows: list[list[Any]] = []
    for name, pub in published["conditions"].items():
        c = outcome.conditions[name]
        pub_eff = pub.get("efficacy_ratio")
        rows.append(
            [name, "published", *pub["mtc_work_J"], pub["total_J"], Formatted(pub_eff, ".2f")]
        )
        if c.result is None:
            continue
        s = c.result.summary
        ours = [s["mtc_work_J"][m] for m in MUSCLES]
        total, eff = s["total_mtc_work_J"], s["efficacy_ratio"]
        rows.append([name, "drake_jump", *ours, total, eff])
        diff = [o - p for o, p in zip(ours, pub["mtc_work_J"], strict=True)]
        d_eff = None if pub_eff is None else eff - pub_eff
        rows.append(
            [
                name,
                "difference",
                *[Formatted(d, "+.0f") for d in diff],
                Formatted(total - pub["total_J"], "+.0f"),
                Formatted(d_eff, "+.3f"),
            ]
        )
    return Table(
        "published",
        f"MTC work (J) beside {published['source']} (difference: ours - published):",
        [
            Column("condition"),
            Column("figures"),
            *(Column(m, "J", ".0f") for m in MUSCLES),
            Column("total", "J", ".0f"),
            Column("efficacy", None, ".3f"),
        ],
        rows,
    )


# ----------------------------------------------------------------------------- the list


@dataclass(frozen=True)
class StudyTable:
    """A table of every study folder: how it is built and where the index shows it."""

    heading: str
    """Its section's heading on the index page."""
    build: Callable[[StudyOutcome], Table | None]
    """The table of an outcome (None: the study has none, e.g. no published figures)."""
    lead: bool = False
    """Shown before the findings (else after the comparisons)."""


STUDY_TABLES: tuple[StudyTable, ...] = (
    StudyTable("Summary", summary_table, lead=True),
    StudyTable("Optimisations with several seeds", seed_table, lead=True),
    StudyTable("Published figures", published_table),
    StudyTable("Switch times", switch_time_table),
    StudyTable("Sensitivity of the height to each switch time", sensitivity_table),
)
"""Every table of a study folder, in the order of its index page (module docstring)."""


def study_tables(outcome: StudyOutcome) -> list[tuple[StudyTable, Table]]:
    """The tables of :data:`STUDY_TABLES` that ``outcome`` has, each with its entry."""
    built = ((entry, entry.build(outcome)) for entry in STUDY_TABLES)
    return [(entry, table) for entry, table in built if table is not None]


# ----------------------------------------------------------------------------- findings


def findings(outcome: StudyOutcome) -> list[str]:
    """Plain sentences on each comparison: for each pair the height, work and efficacy
    against its baseline and the largest change of relative switch timing; for a
    comparison with ``explain`` also where the apex difference comes from."""
    lines = []
    explained = {c["name"]: c["pairs"] for c in outcome.comparisons()}
    for comparison in outcome.study.comparisons:
        for pair in comparison.pairs:
            base = outcome.conditions[pair.baseline]
            c = outcome.conditions[pair.condition]
            if base.result is None or c.result is None:
                continue
            b, s = base.result.summary, c.result.summary
            dh = (s["apex_height_m"] - b["apex_height_m"]) * 1000
            dw = s["total_mtc_work_J"] - b["total_mtc_work_J"]
            text = (
                f"**{pair.condition}** jumps {abs(dh):.1f} mm {'higher' if dh > 0 else 'lower'} "
                f"than **{pair.baseline}** (apex {s['apex_height_m']:.4f} vs "
                f"{b['apex_height_m']:.4f} m): total MTC work {dw:+.1f} J, efficacy "
                f"{b['efficacy_ratio']:.3f} → {s['efficacy_ratio']:.3f}"
            )
            d = timing_change(base.switch_times_s, c.switch_times_s) * 1000
            if np.max(np.abs(d)) > 0.05:
                parts = [f"{m} {v:+.1f} ms" for m, v in zip(MUSCLES, d, strict=True)]
                text += (
                    "; each MTC's switch moved, relative to the mean switch time of "
                    "the other five, by " + ", ".join(parts)
                )
            else:
                text += "; same switch times"
            lines.append(text + ".")
        if comparison.explain:
            for row in explained.get(comparison.name, []):
                if "explanation" in row:
                    lines.append(row["explanation"])
    return lines


__all__ = [
    "STUDY_TABLES",
    "StudyTable",
    "findings",
    "published_table",
    "seed_table",
    "sensitivity_table",
    "study_tables",
    "summary_table",
    "switch_time_table",
    "timing_change",
]
