"""Comparisons of a study's conditions: differences of summary keys, tables, figures,
and where an apex difference comes from.

A :class:`~drake_jump.studies.format.Comparison` is a list of pairs (condition minus
baseline). For each pair, :func:`compare` takes the two conditions' summaries (the
jump's summary plus :func:`~drake_jump.studies.numbers.propulsion_numbers`) and gives,
for each of the comparison's keys, both values and their difference; with ``explain``
also the split of the difference of effective energy gained in the propulsion phase
(:func:`decomposition`, :func:`energy_flows`) and a paragraph saying it in words
(:func:`explanation`).

Tables (:func:`comparison_tables`, :func:`comparisons_table`) and figures
(:func:`comparison_figures`: each scalar key's values and difference against the pairs'
``x`` or side by side; each per-MTC key as bars by MTC) are drawn from those rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from drake_jump.analysis.figures import condition_colors, save_figure
from drake_jump.model.skeleton import GRAVITY
from drake_jump.studies.format import Comparison, Pair
from drake_jump.studies.numbers import COMPARABLE
from drake_jump.util.checks import MUSCLES
from drake_jump.util.tables import Column, Table

Summaries = Mapping[str, Mapping[str, Any] | None]
"""The summary of each condition by name (None for one that failed)."""


# ----------------------------------------------------------------------------- numbers


def _values(summary: Mapping[str, Any] | None, key: str) -> Any:
    if summary is None:
        return None
    return summary.get(key)


def _difference(b: Any, c: Any) -> Any:
    if b is None or c is None:
        return None
    if isinstance(b, Mapping):
        return {m: float(c[m]) - float(b[m]) for m in b}
    return float(c) - float(b)


def compare(comparison: Comparison, summaries: Summaries) -> list[dict[str, Any]]:
    """One row per pair: its names, label and x, per key the baseline's and the
    condition's value and the difference (condition - baseline; None where a condition
    failed), and with ``explain`` the decomposition, energy flows and explanation."""
    rows = []
    for pair in comparison.pairs:
        b, c = summaries.get(pair.baseline), summaries.get(pair.condition)
        values = {}
        for key in comparison.keys:
            vb, vc = _values(b, key), _values(c, key)
            values[key] = {"baseline": vb, "condition": vc, "difference": _difference(vb, vc)}
        row: dict[str, Any] = {
            "label": pair.label,
            "x": pair.x,
            "baseline": pair.baseline,
            "condition": pair.condition,
            "values": values,
        }
        if comparison.explain and b is not None and c is not None:
            row["decomposition_J"] = decomposition(b, c)
            row["energy_flows_J"] = energy_flows(b, c)
            row["explanation"] = explanation(pair, b, c)
        rows.append(row)
    return rows


def decomposition(b: Mapping[str, Any], c: Mapping[str, Any]) -> dict[str, float]:
    """The extra effective energy gained in the propulsion phase (condition ``c`` minus
    baseline ``b``), split into the part due to more work at the baseline's efficacy and
    the part due to the efficacy: dE = dW e_b + W_c de (J); and what the different
    height of the lowest CM position is worth (J)."""
    d_w = c["propulsion_work_J"] - b["propulsion_work_J"]
    d_e = c["propulsion_efficacy"] - b["propulsion_efficacy"]
    return {
        "effective_energy_difference_J": c["propulsion_effective_energy_gain_J"]
        - b["propulsion_effective_energy_gain_J"],
        "from_work_J": d_w * b["propulsion_efficacy"],
        "from_efficacy_J": c["propulsion_work_J"] * d_e,
        "start_height_difference_J": (c["lowest_cm_height_m"] - b["lowest_cm_height_m"])
        * c["total_mass_kg"]
        * GRAVITY,
    }


def energy_flows(b: Mapping[str, Any], c: Mapping[str, Any]) -> dict[str, float]:
    """The extra effective energy gained in the propulsion phase by where it comes from
    (energy balance: dE_eff = W_MTC + W_heel + E_other,lowest - E_other,take-off, each
    ``c`` minus ``b``; the residual is the simulations' energy-balance error), J."""
    flows = {
        "mtc_work_J": c["propulsion_work_J"] - b["propulsion_work_J"],
        "heel_work_J": c["propulsion_heel_work_J"] - b["propulsion_heel_work_J"],
        "other_energy_at_start_J": c["other_kinetic_energy_at_lowest_cm_J"]
        - b["other_kinetic_energy_at_lowest_cm_J"],
        "other_energy_lost_at_takeoff_J": -(
            c["other_kinetic_energy_at_takeoff_J"] - b["other_kinetic_energy_at_takeoff_J"]
        ),
    }
    total = c["propulsion_effective_energy_gain_J"] - b["propulsion_effective_energy_gain_J"]
    flows["residual_J"] = total - sum(flows.values())
    flows["effective_energy_difference_J"] = total
    return flows


def explanation(pair: Pair, b: Mapping[str, Any], c: Mapping[str, Any]) -> str:
    """Where the apex difference of ``pair`` comes from, in words and numbers."""
    d = decomposition(b, c)
    f = energy_flows(b, c)
    dw = _difference(b["propulsion_mtc_work_J"], c["propulsion_mtc_work_J"])
    ranked = sorted(dw, key=lambda m: -abs(dw[m]))
    q_c = c["active_state_at_start_of_shortening"]
    q_b = b["active_state_at_start_of_shortening"]
    weight = c["total_mass_kg"] * GRAVITY
    extra = c["propulsion_work_J"] - b["propulsion_work_J"]
    dh = c["apex_height_m"] - b["apex_height_m"]
    names = f"{pair.condition} vs {pair.baseline}"
    lines = [
        f"{pair.label} ({names}): apex {c['apex_height_m']:.4f} vs {b['apex_height_m']:.4f} m, "
        f"difference {100 * dh:+.2f} cm (lowest CM {c['lowest_cm_height_m']:.4f} vs "
        f"{b['lowest_cm_height_m']:.4f} m).",
        f"Propulsion-phase MTC work: {c['propulsion_work_J']:.1f} vs "
        f"{b['propulsion_work_J']:.1f} J ({extra:+.1f} J); efficacy "
        f"{c['propulsion_efficacy']:.3f} vs {b['propulsion_efficacy']:.3f}.",
        f"Of the {d['effective_energy_difference_J']:+.1f} J more effective energy gained "
        f"in propulsion ({100 * d['effective_energy_difference_J'] / weight:+.2f} cm), "
        f"{d['from_work_J']:+.1f} J come from the extra work and {d['from_efficacy_J']:+.1f} J "
        f"from the efficacy; the different height of the lowest CM adds "
        f"{d['start_height_difference_J']:+.1f} J.",
        f"By energy flow: MTC work {f['mtc_work_J']:+.1f} J, kinetic energy in other forms "
        f"present at the lowest point {f['other_energy_at_start_J']:+.1f} J, less of it "
        f"lost at take-off {f['other_energy_lost_at_takeoff_J']:+.1f} J, heel "
        f"{f['heel_work_J']:+.2f} J.",
        "Largest work differences: "
        + ", ".join(
            f"{m} {dw[m]:+.1f} J (active state at the start of shortening "
            f"{q_c[m]:.2f} vs {q_b[m]:.2f})"
            for m in ranked[:3]
        )
        + ".",
    ]
    return " ".join(lines)


# ----------------------------------------------------------------------------- tables


def _pair_cell(pair_row: Mapping[str, Any]) -> str:
    return f"{pair_row['condition']} − {pair_row['baseline']}"


def comparison_tables(comparison: Comparison, rows: Sequence[Mapping[str, Any]]) -> list[Table]:
    """The comparison's tables: ``NAME``, one row per pair with each scalar key's values
    (condition vs baseline) and difference, then ``NAME_KEY`` per per-MTC key, its
    values and differences by MTC. Cells are shown as the key's :class:`Quantity`
    formats them (the numbers at full precision: :func:`comparisons_table`)."""
    scalar = [k for k in comparison.keys if not COMPARABLE[k].per_muscle]
    per_muscle = [k for k in comparison.keys if COMPARABLE[k].per_muscle]
    tables = []
    if scalar:
        columns = [Column("pair"), Column("condition − baseline")]
        for key in scalar:
            q = COMPARABLE[key]
            columns += [Column(q.label), Column(q.difference_label)]
        body = []
        for r in rows:
            cells = [r["label"], _pair_cell(r)]
            for key in scalar:
                q, v = COMPARABLE[key], r["values"][key]
                cells += [
                    f"{q.value(v['condition'])} vs {q.value(v['baseline'])}",
                    q.difference(v["difference"]),
                ]
            body.append(cells)
        tables.append(Table(comparison.name, "", columns, body))
    for key in per_muscle:
        q = COMPARABLE[key]
        body = []
        for r in rows:
            v = r["values"][key]
            for what, label, show in (
                ("condition", r["condition"], q.value),
                ("baseline", r["baseline"], q.value),
                ("difference", "difference", q.difference),
            ):
                values = v[what]
                cells = [show(None if values is None else values[m]) for m in MUSCLES]
                body.append([r["label"], label, *cells])
        unit = f"; differences in {q.difference_unit}" if q.difference_unit else ""
        title = f"{q.label[0].upper()}{q.label[1:]} by MTC{unit}:"
        columns = [Column("pair"), Column(""), *(Column(m) for m in MUSCLES)]
        tables.append(Table(f"{comparison.name}_{key}", title, columns, body))
    return tables


def comparison_markdown(comparison: Comparison, rows: Sequence[Mapping[str, Any]]) -> str:
    """The Markdown of :func:`comparison_tables` (each with its title)."""
    return "\n".join(t.markdown(title=True) for t in comparison_tables(comparison, rows))


def comparisons_table(
    results: Sequence[tuple[Comparison, Sequence[Mapping[str, Any]]]],
) -> Table:
    """``comparisons``: every named comparison's numbers, one line per pair, key and MTC
    (the MTC empty for a scalar key): values of the baseline and the condition and their
    difference, in the key's unit."""
    names = (
        "comparison",
        "pair",
        "x",
        "baseline",
        "condition",
        "key",
        "muscle",
        "baseline_value",
        "condition_value",
        "difference",
    )
    lines = []
    for comparison, rows in results:
        for r in rows:
            for key in comparison.keys:
                v = r["values"][key]
                head = [comparison.name, r["label"], r["x"], r["baseline"], r["condition"], key]
                if COMPARABLE[key].per_muscle:
                    for m in MUSCLES:
                        lines.append(
                            [*head, m, *(None if v[w] is None else v[w][m] for w in _WHAT)]
                        )
                else:
                    lines.append([*head, "", *(v[w] for w in _WHAT)])
    return Table(
        "comparisons",
        "Every named comparison's values and differences (condition - baseline), in each "
        "key's unit.",
        [Column(n) for n in names],
        lines,
    )


def comparisons_csv(results: Sequence[tuple[Comparison, Sequence[Mapping[str, Any]]]]) -> str:
    """The CSV of :func:`comparisons_table`."""
    return comparisons_table(results).csv()


_WHAT = ("baseline", "condition", "difference")


# ----------------------------------------------------------------------------- figures


def _positions(
    comparison: Comparison, rows: Sequence[Mapping[str, Any]]
) -> tuple[np.ndarray, bool]:
    """x of each pair and whether the axis is logarithmic: the pairs' x on the
    comparison's axis (an infinite x at twice the largest finite one; logarithmic when
    every x is > 0), else the pairs side by side."""
    if comparison.axis is None:
        return np.arange(len(rows), dtype=float), False
    xs = [float(r["x"]) for r in rows]
    finite = [x for x in xs if math.isfinite(x)]
    top = 2.0 * max(finite) if finite and max(finite) > 0 else 1.0
    x = np.array([top if math.isinf(v) else v for v in xs])
    return x, bool(np.all(x > 0))


def comparison_figures(
    comparison: Comparison,
    rows: Sequence[Mapping[str, Any]],
    folder: Path,
    formats: Sequence[str] = ("png",),
) -> list[str]:
    """Draw the comparison's figures into ``folder``; the files written (names).

    ``NAME.png``: per scalar key, the condition's and the baseline's values (top) and
    their difference (bottom) per pair; ``NAME_KEY.png`` per per-MTC key: bars by MTC,
    the condition solid and the baseline hatched, one colour per pair."""
    files: list[str] = []
    if not rows:
        return files
    x, log = _positions(comparison, rows)
    order = np.argsort(x, kind="stable")
    labels = [r["label"] for r in rows]
    scalar = [k for k in comparison.keys if not COMPARABLE[k].per_muscle]
    if scalar:
        n = len(scalar)
        fig = Figure(figsize=(min(3.4 * n, 17.0), 5.6), layout="constrained")
        axes = fig.subplots(2, n, squeeze=False, sharex=True)
        for j, key in enumerate(scalar):
            q = COMPARABLE[key]
            values = {w: _series(rows, key, w) for w in _WHAT}
            top, bottom = axes[0, j], axes[1, j]
            top.plot(x[order], values["condition"][order], "o-", label="condition")
            top.plot(x[order], values["baseline"][order], "s--", label="baseline")
            top.set_title(q.label, fontsize=9)
            bottom.plot(x[order], q.difference_scale * values["difference"][order], "o-", color="k")
            bottom.axhline(0.0, color="0.7", lw=0.8)
            bottom.set_ylabel(q.difference_label, fontsize=8)
            for ax in (top, bottom):
                if log:
                    ax.set_xscale("log")
                ax.set_xticks(x, labels)
                ax.minorticks_off()
                ax.tick_params(labelsize=8)
            if comparison.axis is not None:
                bottom.set_xlabel(comparison.axis, fontsize=8)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(_title(comparison), fontsize=10)
        files += [p.name for p in save_figure(fig, folder / comparison.name, formats)]
    colours = condition_colors(labels)
    for key in (k for k in comparison.keys if COMPARABLE[k].per_muscle):
        q = COMPARABLE[key]
        fig = Figure(figsize=(10, 4), layout="constrained")
        ax = fig.subplots()
        width = 0.8 / max(1, 2 * len(rows))
        positions = np.arange(len(MUSCLES))
        for i, r in enumerate(rows):
            v = r["values"][key]
            for j, (what, hatch) in enumerate((("condition", ""), ("baseline", "//"))):
                if v[what] is None:
                    continue
                offset = (2 * i + j - len(rows) + 0.5) * width
                ax.bar(
                    positions + offset,
                    [v[what][m] for m in MUSCLES],
                    width,
                    hatch=hatch,
                    color=colours[r["label"]],
                    edgecolor="k",
                    lw=0.5,
                    label=f"{r[what]} ({r['label']})",
                )
        ax.set_xticks(positions, MUSCLES)
        ax.set_ylabel(q.label)
        ax.set_title(f"{_title(comparison)} (solid: condition, hatched: baseline)", fontsize=9)
        ax.legend(
            fontsize=7, ncol=max(1, len(rows)), loc="upper center", bbox_to_anchor=(0.5, -0.08)
        )
        files += [p.name for p in save_figure(fig, folder / f"{comparison.name}_{key}", formats)]
    return files


def _series(rows: Sequence[Mapping[str, Any]], key: str, what: str) -> np.ndarray:
    out = []
    for r in rows:
        v = r["values"][key][what]
        out.append(math.nan if v is None else float(v))
    return np.array(out)


def _title(comparison: Comparison) -> str:
    return comparison.description.rstrip(".") or f"comparison {comparison.name}"
