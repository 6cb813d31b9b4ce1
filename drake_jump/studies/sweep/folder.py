"""The sweep folder, written from a run's outcome alone (the store stays the one source):
``points.csv`` (every row), the tables of :data:`SECTIONS` (each as ``NAME.md`` and
``NAME.csv``, shown on the index), their figures, ``sweep.json`` and the index page
(``index.md``, ``index.html``), which lists the files the outcome made, never what it
finds on disk.

Per tornado: ``tornado.md/.csv`` and ``tornado.png/.svg`` (mm per +10 %, re-optimised
and with the reference's control, sorted) and ``switch_times.png/.svg`` (how the
optimal switch times move); per grid ``grid_NAME.md/.csv``, ``grid_NAME.png/.svg``
(heatmaps with contours, the optimum marked) and ``grid_NAME_switch_times.png/.svg``;
``runs.md/.csv``: the runs of the store.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.analysis.sweep_figures import grid_figure, switch_time_figure, tornado_figure
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.sweep.definition import Grid, number_text
from drake_jump.studies.sweep.outcome import SweepOutcome
from drake_jump.studies.sweep.store import STORE_NAME
from drake_jump.studies.sweep.tables import (
    POINT_COLUMNS,
    grid_data,
    grid_table,
    points_table,
    reference_row,
    runs_table,
    tornado_entries,
    tornado_table,
)
from drake_jump.util.files import atomic_write_text, json_text, remove_stale_temporaries
from drake_jump.util.pages import Page
from drake_jump.util.records import provenance
from drake_jump.util.tables import Table
from drake_jump.util.version import __version__


@dataclass(frozen=True)
class Figure:
    """A figure of the sweep folder: ``draw(folder / stem, formats)`` writes it (the
    paths written), the page shows ``stem.png`` below its caption."""

    stem: str
    alt: str
    draw: Callable[[Path, Sequence[str]], Sequence[Path]]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """A part of the sweep page: a heading (none: ``""``), a paragraph, a table (written
    as files by the page) and the figures below it."""

    table: Table
    heading: str = ""
    text: str = ""
    figures: tuple[Figure, ...] = ()


SectionBuilder = Callable[[SweepOutcome], Iterable[Section]]
"""The sections of one kind of an outcome (none, one, or one per grid)."""


def runs_section(outcome: SweepOutcome) -> list[Section]:
    """The runs of the store."""
    table = runs_table(outcome)
    return [] if table is None else [Section(table)]


def tornado_section(outcome: SweepOutcome) -> list[Section]:
    """One property at a time: the tornado table, its figure and the switch times."""
    table = tornado_table(outcome)
    if table is None:
        return []
    entries = tornado_entries(outcome.sweep, outcome.rows)
    panels = _tornado_time_panels(outcome)
    figures = (
        Figure("tornado", "tornado", lambda stem, formats: tornado_figure(entries, stem, formats)),
        Figure(
            "switch_times",
            "switch times",
            lambda stem, formats: switch_time_figure(panels, MUSCLE_NAMES, stem, formats),
            "How each optimal switch time (ms after the first switch) moves with each property:",
        ),
    )
    return [Section(table, "One property at a time", figures=figures)]


def grid_sections(outcome: SweepOutcome) -> list[Section]:
    """Per grid: its table, its heatmaps and its switch times."""
    ref_apex = reference_row(outcome).get("apex_m")
    out = []
    for grid in outcome.sweep.grids:
        data = grid_data(grid, outcome.rows, ref_apex)
        out.append(
            Section(
                grid_table(grid, data),
                f"Grid {grid.name}",
                grid.description,
                (
                    Figure(f"grid_{grid.name}", f"grid {grid.name}", _grid_drawing(grid, data)),
                    Figure(
                        f"grid_{grid.name}_switch_times",
                        "switch times",
                        _grid_time_drawing(grid, data),
                    ),
                ),
            )
        )
    return out


SECTIONS: tuple[SectionBuilder, ...] = (runs_section, tornado_section, grid_sections)
"""The sections of the sweep page, in order: the one place that decides which tables
the sweep folder holds (each written as files and shown on the index)."""


def write_sweep_folder(outcome: SweepOutcome, options: StudyOptions) -> None:
    """Write the tables, figures and index of the sweep folder from its rows (each file
    atomically; the store stays the one source)."""
    sweep, rows, folder = outcome.sweep, outcome.rows, outcome.out_dir
    remove_stale_temporaries(folder / "index.md")
    written = points_table(outcome).write(folder, ("csv",))
    ref = reference_row(outcome)
    ref_apex = ref.get("apex_m")
    page = Page(f"Sweep {sweep.name}")
    page.paragraph(sweep.description)
    n_ok = sum(r["status"] == "ok" for r in rows)
    page.paragraph(
        f"drake_jump {__version__}; {len(rows)} points ({n_ok} ok), {outcome.computed} computed "
        f"by this run in {outcome.wall_time_s:.1f} s; the store is [`{STORE_NAME}`]({STORE_NAME}) "
        "(table `points`, one row per point)."
    )
    if ref_apex is not None:
        page.paragraph(
            f"Reference: apex {ref_apex:.5f} m, total MTC work {ref['total_work_J']:.1f} J, "
            f"efficacy {ref['efficacy']:.4f}."
        )
    invalid = [r for r in rows if r["status"] != "ok"]
    if invalid:
        page.paragraph("Invalid points:")
        page.bullets(f"`{r['id']}`: {r['error']}" for r in invalid)
    figures: list[str] = []
    for build in SECTIONS:
        for section in build(outcome):
            if section.heading:
                page.heading(section.heading)
            elif not page.markdown().endswith("\n\n"):
                page.text("\n")  # a blank line after a table or a figure before it
            page.paragraph(section.text)
            page.table(section.table)
            for figure in section.figures:
                paths = figure.draw(folder / figure.stem, options.formats)
                figures += [Path(p).name for p in paths]
                if figure.caption:
                    page.text("\n" + figure.caption + "\n")
                page.image(figure.alt, f"{figure.stem}.png")
    files = [*written, *page.table_files(), *figures, "sweep.json"]
    page.heading("Files and queries")
    page.bullets(f"`{f}`" for f in files)
    page.text(
        f'\n```sh\nsqlite3 {STORE_NAME} "SELECT id, apex_m, fixed_apex_m, efficacy FROM points '
        'ORDER BY apex_m DESC LIMIT 5"\n```\n'
    )
    summary = {
        "sweep": sweep.name,
        "source": sweep.source,
        "points": len(rows),
        "computed_by_this_run": outcome.computed,
        "wall_time_s": outcome.wall_time_s,
        "rows": [{k: r[k] for k in POINT_COLUMNS} for r in rows],
        "provenance": provenance(sweep.base_model, sweep.manipulations, options.command),
    }
    atomic_write_text(folder / "sweep.json", json_text(summary))
    page.write(folder)


def _tornado_time_panels(outcome: SweepOutcome) -> list[dict[str, Any]]:
    """Per tornado bar: the optimal switch times (ms after the first) against its factors,
    the reference's at 1."""
    ref = reference_row(outcome)
    by_id = {r["id"]: r for r in outcome.rows}
    panels = []
    for axis in outcome.sweep.tornado:
        xs, ts = [1.0], [[ref.get(f"switch_{m}_s") for m in MUSCLE_NAMES]]
        for f in axis.factors:
            r = by_id.get(f"tornado/{axis.label}/{number_text(f)}", {})
            if r.get("apex_m") is not None and f != 1.0:
                xs.append(f)
                ts.append([r[f"switch_{m}_s"] for m in MUSCLE_NAMES])
        arr = np.array(ts, dtype=float)
        order = np.argsort(xs)
        arr = (arr - np.nanmin(arr, axis=1, keepdims=True)) * 1000.0
        panels.append({"title": axis.label, "x": np.asarray(xs)[order], "times_ms": arr[order]})
    return panels


def _grid_time_panels(grid: Grid, data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Switch times along the first axis, one panel per factor of the second (the third
    axis, if any, at its middle factor)."""
    times = data["times"]
    if times.ndim == 4:
        times = times[:, :, times.shape[2] // 2, :]
    a0, a1 = grid.axes[0], grid.axes[1]
    return [
        {
            "title": f"{a1.label} x {number_text(f)}",
            "x": np.asarray(a0.factors),
            "times_ms": times[:, j, :],
            "xlabel": a0.label,
        }
        for j, f in enumerate(a1.factors)
    ]


def _grid_drawing(grid: Grid, data: Mapping[str, Any]) -> Callable[[Path, Sequence[str]], Any]:
    """How to draw the heatmaps of ``grid``."""

    def draw(stem: Path, formats: Sequence[str]) -> Sequence[Path]:
        return grid_figure(
            [a.label for a in grid.axes],
            [np.asarray(a.factors) for a in grid.axes],
            data["z"],
            data["fixed"],
            data["best"],
            stem,
            formats,
        )

    return draw


def _grid_time_drawing(grid: Grid, data: Mapping[str, Any]) -> Callable[[Path, Sequence[str]], Any]:
    """How to draw the switch times of ``grid``."""
    panels = _grid_time_panels(grid, data)
    return lambda stem, formats: switch_time_figure(panels, MUSCLE_NAMES, stem, formats)


__all__ = [
    "SECTIONS",
    "Figure",
    "Section",
    "SectionBuilder",
    "grid_sections",
    "runs_section",
    "tornado_section",
    "write_sweep_folder",
]
