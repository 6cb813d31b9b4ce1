"""The folder of ``drake-jump demo efficacy``: table, JSON, figures."""

from __future__ import annotations

import math
from pathlib import Path

from drake_jump.analysis.figures import save_figure
from drake_jump.demo.figures import stick_figure, sweep_figure, wire_label
from drake_jump.demo.jump import Sweep
from drake_jump.util.files import atomic_write_text, build_folder, json_text
from drake_jump.util.tables import Column, Table

MARKER = "sweep.json"
"""File that marks a folder as a demonstration sweep (so a new run may replace it)."""

TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("wire_length_m", "wire length (m)", "{:.4f}"),
    ("apex_height_m", "apex (m)", "{:.4f}"),
    ("efficacy_ratio", "efficacy", "{:.3f}"),
    ("spring_energy_released_J", "spring released (J)", "{:.2f}"),
    ("effective_energy_gain_J", "effective gain (J)", "{:.2f}"),
    ("rotational_energy_J", "rotational (J)", "{:.2f}"),
    ("cm_horizontal_kinetic_energy_J", "horizontal (J)", "{:.2f}"),
    ("relative_motion_energy_J", "relative (J)", "{:.2f}"),
    ("wire_energy_J", "in wire (J)", "{:.3f}"),
    ("energy_residual_fraction", "residual / released", "{:.1e}"),
)
"""Columns of the sweep's table: (key of :meth:`Sweep.table` rows, label, format)."""


_NO_WIRE = "none"
"""The wire length of the model without a wire (``inf`` in the sweep's JSON)."""


def sweep_table(result: Sweep) -> Table:
    """``sweep``: one row per wire length (``inf``: no wire), the columns of
    :data:`TABLE_COLUMNS` and whether the model left the floor."""
    columns = [Column(label, format=spec.format) for _, label, spec in TABLE_COLUMNS]
    columns.append(Column("left the floor", format=lambda took_off: "yes" if took_off else "no"))
    rows = [
        [*(_cell(row, key) for key, _, _ in TABLE_COLUMNS), row["took_off"]]
        for row in result.table()
    ]
    return Table("sweep", "Efficacy ratio against wire length.", tuple(columns), rows)


def _cell(row: dict, key: str) -> float | str:
    value = row[key]
    return _NO_WIRE if key == "wire_length_m" and math.isinf(value) else value


def markdown_table(result: Sweep) -> str:
    """The sweep as a Markdown table (one row per wire length)."""
    return sweep_table(result).markdown()


def figure_jumps(result: Sweep) -> list:
    """The best jump and two worse ones: the shortest and the longest wire that left the
    floor (or the model without a wire)."""
    flying = [j for j in result.jumps if j.took_off]
    best = result.best()
    others = [j for j in (flying[0], flying[-1]) if j is not best]
    return [best, *others][:3]


def write_demo(result: Sweep, out: Path) -> list[Path]:
    """Write ``sweep.json``, ``sweep.md``, ``efficacy.png/svg`` and ``sticks.png/svg`` into
    the folder ``out``, built under a temporary name and swapped in whole (an old sweep
    folder is replaced only when the new one is complete)."""
    out = Path(out)
    with build_folder(out) as tmp:
        names = _write_files(result, tmp)
    return [out / name for name in names]


def _write_files(result: Sweep, folder: Path) -> list[str]:
    data = result.to_dict()
    atomic_write_text(folder / "sweep.json", json_text(data))
    best = result.best()
    md = (
        "# Demonstration model: efficacy ratio against wire length\n\n"
        f"Spring energy at release {result.params.spring_energy:.2f} J; wire just taut at "
        f"{result.initial_wire_distance:.4f} m. Best: {wire_label(best)}, apex "
        f"{best.numbers['apex_height_m']:.4f} m.\n\n" + markdown_table(result)
    )
    atomic_write_text(folder / "sweep.md", md)
    paths = [folder / "sweep.json", folder / "sweep.md"]
    paths += save_figure(sweep_figure(result), folder / "efficacy")
    paths += save_figure(stick_figure(figure_jumps(result)), folder / "sticks")
    return [p.name for p in paths]
