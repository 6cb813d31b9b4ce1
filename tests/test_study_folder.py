"""The study folder from an outcome: each table of the study's one list of tables is
written beside the index page, shown on it and named in its list of files."""

from __future__ import annotations

import csv
import re

import pytest

from drake_jump.studies import tables as study_tables
from drake_jump.studies.folder import write_study_folder
from drake_jump.studies.format import study_from_dict
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.runner import run_study
from drake_jump.studies.tables import STUDY_TABLES, StudyTable
from drake_jump.util.tables import Column, Table

GIVEN = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
OPTIONS = StudyOptions.fast(workers=1, progress=False, command="test")


@pytest.fixture(scope="module")
def outcome():
    """Two given controls (nothing optimised) and a comparison, computed only."""
    study = study_from_dict(
        {
            "name": "given",
            "conditions": [
                {"name": "early", "control": {"switch_times": GIVEN}},
                {"name": "late", "control": {"switch_times": [t + 0.01 for t in GIVEN]}},
            ],
            "comparisons": [["early", "late"]],
        }
    )
    return run_study(study, None, OPTIONS)


def _files_section(index: str) -> list[str]:
    """The names in backticks of the index's Files section."""
    section = index.split("\n## Files\n", 1)[1]
    return re.findall(r"`([^`]+)`", section)


def _extra(outcome) -> Table:
    """A table of the test: each condition's apex height in mm, at full precision."""
    return Table(
        "extra_numbers",
        "Each condition's apex height in millimetres (a table of the test).",
        [Column("condition"), Column("apex", "mm", ".1f")],
        [
            [name, c.result.summary["apex_height_m"] * 1000.0]
            for name, c in outcome.conditions.items()
        ],
    )


def test_a_table_added_to_the_list_is_written_shown_and_listed(outcome, tmp_path, monkeypatch):
    monkeypatch.setattr(
        study_tables, "STUDY_TABLES", (*STUDY_TABLES, StudyTable("Extra numbers", _extra))
    )
    out = tmp_path / "given"
    write_study_folder(outcome, out, OPTIONS)
    table = _extra(outcome)
    # its files: the CSV at full precision, the Markdown formatted by its columns
    rows = list(csv.DictReader((out / "extra_numbers.csv").open()))
    assert [(r["condition"], float(r["apex (mm)"])) for r in rows] == [
        (name, c.result.summary["apex_height_m"] * 1000.0) for name, c in outcome.conditions.items()
    ]
    assert (out / "extra_numbers.md").read_text() == table.markdown(title=True)
    # the index shows it under its heading and names its files
    index = (out / "index.md").read_text()
    assert "\n## Extra numbers\n\n" + table.markdown(title=True) in index
    assert {"extra_numbers.md", "extra_numbers.csv"} <= set(_files_section(index))
    html = (out / "index.html").read_text()
    assert "Extra numbers</h2>" in html and "<code>extra_numbers.csv</code>" in html
    # without it in the list, none of that
    monkeypatch.setattr(study_tables, "STUDY_TABLES", STUDY_TABLES)
    write_study_folder(outcome, out, OPTIONS)
    assert not (out / "extra_numbers.csv").exists()
    assert "extra_numbers" not in (out / "index.md").read_text()


def test_the_files_section_lists_what_the_folder_holds(outcome, tmp_path):
    out = tmp_path / "given"
    write_study_folder(outcome, out, OPTIONS)
    index = (out / "index.md").read_text()
    listed = _files_section(index)
    for name in listed:
        if "NAME" not in name and " " not in name:  # not a pattern or a command
            assert (out / name).exists(), name
    tables = {p.name for p in out.iterdir() if p.suffix in (".md", ".csv")} - {"index.md"}
    assert tables <= set(listed)
    # each table of the list that the study has is there, shown on the index
    for entry, table in study_tables.study_tables(outcome):
        assert (out / f"{table.name}.md").read_text() == table.markdown(title=True)
        assert f"\n## {entry.heading}\n\n" + table.markdown(title=True) in index
    assert not (out / "published.md").exists()  # the study gives no published figures
