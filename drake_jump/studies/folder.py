"""The study folder: written from a study's outcome, atomically, with its index page.

:func:`write_study_folder` writes::

    OUT/
      index.md, index.html   what is where, the summary table and the key findings
      study.json             every condition's summary (+ its control) + provenance
      NAME.md, NAME.csv      each table of drake_jump.studies.tables.STUDY_TABLES:
                             summary, seeds, published, switch_times, sensitivity
      comparisons.csv        every named comparison's values and differences
      comparisons/NAME.md    a named comparison's tables; NAME.png, NAME_KEY.png its
                             figures; NAME/PAIR/ the report of each pair (``report``)
      free/                  free-form optima beside their starts (drake_jump.studies.free)
      conditions/NAME.json   the result file of each condition (drake-jump report reads it)
      report/                the analysis report of all conditions (drake_jump.analysis.report)

The index page (:func:`index_page`) is built from what the outcome holds: the tables it
shows are the ones written beside it, and its list of files is made from them. The
folder is built under a temporary name beside OUT and swapped in at the end
(:func:`drake_jump.util.files.build_folder`), so it is never half-written.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from drake_jump.analysis.report import forked, write_report
from drake_jump.studies.comparisons import (
    comparison_figures,
    comparison_markdown,
    comparisons_table,
)
from drake_jump.studies.format import Study
from drake_jump.studies.free import FreeStimulation, write_free_stimulation
from drake_jump.studies.numbers import COMPARABLE
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.outcome import StudyOutcome
from drake_jump.studies.tables import StudyTable, findings, study_tables
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    atomic_write_text,
    build_folder,
    check_folder_destination,
    json_text,
)
from drake_jump.util.pages import Page
from drake_jump.util.records import provenance
from drake_jump.util.tables import Table
from drake_jump.util.version import __version__

INTERRUPTED_NOTE = (
    "**The study was interrupted** (Ctrl-C or SIGTERM): {done} of {total} conditions "
    "finished and are written here; the others are marked `interrupted`. Run the study "
    "again for all of them.\n\n"
)
"""The index's line of an interrupted study."""
STUDY_MARKER = "study.json"
"""File that marks a folder as a study folder (so it may be replaced by a new run)."""
TABLE_FILES: tuple[str, ...] = ("md", "csv")
"""The formats each table of the study is written in beside the index."""


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).strip("._") or "pair"


def _drawing_workers(options: StudyOptions) -> int:
    """Processes that draw a report's figures: the study's workers, or one in fast mode,
    where many studies run side by side (the test suite) and a second process would only
    add its own overhead."""
    return 1 if options.fast_budget else options.workers


def _pair_reports(outcome: StudyOutcome) -> bool:
    """Whether the study folder has reports of compared pairs (:func:`write_comparisons`)."""
    return any(c.report and c.keys for c in outcome.study.comparisons)


def write_comparisons(
    outcome: StudyOutcome, folder: Path, options: StudyOptions, drawing_workers: int | None = None
) -> list[str]:
    """Write ``comparisons.csv`` and, per named comparison, ``comparisons/NAME.md``, its
    figures and (``report``) a report per pair; the files written, relative to
    ``folder``. ``drawing_workers``: processes that draw each pair's report (default
    :func:`_drawing_workers`)."""
    if drawing_workers is None:
        drawing_workers = _drawing_workers(options)
    results = [
        (c, row["pairs"])
        for c, row in zip(
            [c for c in outcome.study.comparisons if c.keys], outcome.comparisons(), strict=True
        )
    ]
    if not results:
        return []
    files = ["comparisons.csv"]
    comparisons_table(results).write(folder, ("csv",))
    sub = folder / "comparisons"
    sub.mkdir()
    for comparison, rows in results:
        figures = comparison_figures(comparison, rows, sub, options.formats)
        text = [f"# Comparison {comparison.name}\n"]
        if comparison.description:
            text.append(comparison.description + "\n")
        text.append(comparison_markdown(comparison, rows))
        text += [f"\n![{f}]({f})\n" for f in figures if f.endswith(".png")]
        if comparison.explain:
            text.append("\n## Where the differences come from\n")
            text += [f"- {r['explanation']}\n" for r in rows if "explanation" in r]
        if comparison.report:
            text.append("\n## Reports of each pair\n")
            for r, pair in zip(rows, comparison.pairs, strict=True):
                b, c = outcome.conditions[pair.baseline], outcome.conditions[pair.condition]
                if b.result is None or c.result is None:
                    continue
                target = sub / comparison.name / _slug(pair.label)
                target.parent.mkdir(exist_ok=True)
                report = write_report(
                    {pair.baseline: b.result, pair.condition: c.result},
                    target,
                    models={pair.baseline: b.model, pair.condition: c.model},
                    title=f"{comparison.name}: {pair.condition} vs {pair.baseline}",
                    formats=options.formats,
                    animation=False,
                    replay=False,
                    up=(f"study {outcome.study.name}", "../../.."),
                    workers=drawing_workers,
                )
                rel = f"{comparison.name}/{_slug(pair.label)}"
                files += [f"comparisons/{rel}/{f}" for f in report.files]
                text.append(f"- [{r['label']}]({rel}/index.md) ([HTML]({rel}/index.html))\n")
        atomic_write_text(sub / f"{comparison.name}.md", "".join(text))
        files += [f"comparisons/{comparison.name}.md", *(f"comparisons/{f}" for f in figures)]
    return files


def check_study_folder(out: Path, study: Study, make_parent: bool = False) -> None:
    """That ``out`` can become the folder of ``study``: absent, empty, or the folder of
    the same study (its ``study.json`` names it), never another study's; InputError."""
    check_folder_destination(out, STUDY_MARKER, "study folder", make_parent=make_parent)
    marker = out / STUDY_MARKER
    if not marker.is_file():
        return
    try:
        name = json.loads(marker.read_text(encoding="utf-8")).get("study")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        name = None
    if not isinstance(name, str):
        raise InputError(f"{out}: its {STUDY_MARKER} names no study; choose another folder")
    if name != study.name:
        raise InputError(
            f"{out}: folder of the study {name!r}, not {study.name!r}; choose another "
            "folder or remove it"
        )


def write_study_folder(outcome: StudyOutcome, out: Path, options: StudyOptions) -> None:
    """Write the study folder atomically (built beside ``out``, then swapped in)."""
    check_study_folder(out, outcome.study)
    command = options.command if options.command is not None else " ".join(sys.argv)
    with build_folder(out) as tmp:
        (tmp / "conditions").mkdir()
        for name, c in outcome.conditions.items():
            if c.result is not None:
                atomic_write_text(tmp / "conditions" / f"{name}.json", json_text(c.record(command)))
        tables = study_tables(outcome)
        valid = {n: c.result for n, c in outcome.conditions.items() if c.result is not None}
        workers = _drawing_workers(options)
        # the report of all conditions and the pairs' reports cost about the same: with
        # two drawing processes, the first is written in a forked one while the others are
        # written here (each on one process), else each report shares its own figures
        split = workers > 1 and bool(valid) and _pair_reports(outcome)

        def main_report() -> None:
            if valid:
                write_report(
                    valid,
                    tmp / "report",
                    models={
                        n: c.model for n, c in outcome.conditions.items() if c.model is not None
                    },
                    title=f"study {outcome.study.name}",
                    formats=options.formats,
                    animation=options.animation,
                    replay=options.replay,
                    up=(f"study {outcome.study.name}", ".."),
                    workers=1 if split else workers,
                )

        with forked(main_report, enabled=split):
            compared = write_comparisons(outcome, tmp, options, 1 if split else workers)
        free = write_free_stimulation(outcome.study, outcome.conditions, tmp)
        settings = outcome.optimizer
        study_json = {
            "study": outcome.study.name,
            "source": outcome.study.source,
            "description": outcome.study.description,
            "conditions": outcome.summaries(),
            "comparisons": outcome.comparisons(),
            "wall_time_s": outcome.wall_time_s,
            "optimizer": None
            if settings is None
            else settings.describe() | {"max_evaluations": settings.max_evaluations},
            "provenance": provenance(
                outcome.study.base_model, outcome.study.manipulations, command
            ),
        }
        if outcome.interrupted:
            study_json["interrupted"] = True
        atomic_write_text(tmp / STUDY_MARKER, json_text(study_json))
        page = index_page(outcome, tables, report=bool(valid), compared=compared, free=free)
        page.write(tmp, table_formats=TABLE_FILES)


def index_page(
    outcome: StudyOutcome,
    tables: list[tuple[StudyTable, Table]],
    *,
    report: bool,
    compared: list[str],
    free: FreeStimulation | None = None,
) -> Page:
    """The study's index page: its tables (:func:`~drake_jump.studies.tables.study_tables`,
    written beside it by :meth:`Page.write`), the findings, the comparisons
    (``compared``: the files :func:`write_comparisons` wrote), the free stimulation
    (``free``), a link to the ``report`` of all conditions, and the list of its files,
    made from the tables the page shows."""
    study = outcome.study
    page = Page(f"Study {study.name}")
    page.paragraph(study.description)
    page.paragraph(
        f"drake_jump {__version__}; {len(outcome.conditions)} conditions in "
        f"{outcome.wall_time_s:.1f} s."
    )
    if outcome.interrupted:
        page.text(
            INTERRUPTED_NOTE.format(
                done=sum(c.result is not None for c in outcome.conditions.values()),
                total=len(outcome.conditions),
            )
        )
    for entry, table in tables:
        if entry.lead:
            page.heading(entry.heading).table(table)
    page.heading("Findings").bullets(findings(outcome), empty="(no comparisons)")
    if compared:
        page.heading("Comparisons")
        rows = {c["name"]: c["pairs"] for c in outcome.comparisons()}
        for comparison in (c for c in study.comparisons if c.keys):
            page.heading(comparison.name, level=3).paragraph(comparison.description)
            # shown here, written in comparisons/NAME.md (and comparisons.csv)
            page.text(comparison_markdown(comparison, rows[comparison.name]))
            stems = (
                [comparison.name]
                if any(not COMPARABLE[k].per_muscle for k in comparison.keys)
                else []
            )
            stems += [f"{comparison.name}_{k}" for k in comparison.keys if COMPARABLE[k].per_muscle]
            for stem in stems:
                page.image(stem, f"comparisons/{stem}.png")
            page.text(
                f"\nMore in [comparisons/{comparison.name}.md](comparisons/{comparison.name}.md)"
                + (": the report of each pair's two jumps." if comparison.report else ".")
            )
    if free is not None:
        page.heading("Free stimulation").text(free.markdown("free/"))
    for entry, table in tables:
        if not entry.lead:
            page.heading(entry.heading).table(table)
    if report:
        page.heading("Figures and the full analysis").paragraph(
            "See [report/index.md](report/index.md) ([HTML](report/index.html)): "
            "stick diagrams, CE curves, time series, work and energy."
        )
        page.image("stick diagrams", "report/stick.png").image("CE curves", "report/muscles.png")
    files = ["`study.json`: every condition's summary and control, and the provenance"]
    headings = {table.name: entry.heading for entry, table in tables}
    files += [
        ", ".join(f"`{t.name}.{kind}`" for kind in TABLE_FILES) + f": {headings[t.name].lower()}"
        for t in page.tables
    ]
    if compared:
        files.append("`comparisons.csv`: every named comparison's values and differences")
    files.append("`conditions/NAME.json`: each condition's result (`drake-jump report` reads it)")
    if compared:
        files.append("`comparisons/`: each named comparison's tables, figures and reports")
    if free is not None:
        files.append("`free/`: each free-form optimum beside the optimum it started from")
    if report:
        files.append("`report/`: the analysis report of all conditions")
    return page.heading("Files").bullets(files)


__all__ = [
    "INTERRUPTED_NOTE",
    "STUDY_MARKER",
    "TABLE_FILES",
    "check_study_folder",
    "index_page",
    "write_comparisons",
    "write_study_folder",
]
