"""Tables as objects, and the one writer of their CSV, Markdown and HTML text.

A :class:`Table` holds its name (the stem of its files), a title, its columns (each
with a unit and a number format) and its rows of raw values. Every folder the package
writes (study, sweep, report) builds its tables as such objects and writes them with
:meth:`Table.write`; an index page (:class:`drake_jump.util.pages.Page`) lists the
tables it was given, never what it finds on disk.

CSV cells keep full precision (None an empty cell); Markdown and HTML cells are
formatted by the column's format, or by a cell's own (:class:`Formatted`), None as a
dash.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.util.files import atomic_write_text

TABLE_FORMATS: tuple[str, ...] = ("md", "csv", "html")
"""The file formats a table can be written as."""
MISSING = "—"
"""How a missing value (None, NaN) reads in Markdown and HTML."""


def _csv_value(value: Any) -> str:
    if isinstance(value, Formatted):
        value = value.value
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, float, np.floating, np.integer)):
        return repr(float(value)) if isinstance(value, (float, np.floating)) else str(value)
    return str(value)


def csv_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """CSV text with a header row (numbers at full precision; None as an empty cell)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_csv_value(v) for v in row])
    return buf.getvalue()


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def fmt(value: float | None, spec: str = "{:.1f}") -> str:
    """A number formatted with ``spec``, or an en dash for None."""
    return "–" if value is None else spec.format(value)


@dataclass(frozen=True)
class Formatted:
    """A cell with a format of its own (e.g. a row of differences, ``+.1f``): its
    :attr:`value` goes to CSV, its :attr:`spec` formats it for Markdown and HTML."""

    value: Any
    spec: str


def format_cell(value: Any, spec: str | Callable[[Any], str] | None) -> str:
    """``value`` as text: by ``spec`` (a format spec such as ``.4f``, or a function),
    :data:`MISSING` for None or a non-finite number."""
    if isinstance(value, Formatted):
        value, spec = value.value, value.spec
    if value is None:
        return MISSING
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return MISSING
    if spec is None or isinstance(value, str):
        return str(value)
    if callable(spec):
        return spec(value)
    return format(value, spec)


@dataclass(frozen=True)
class Column:
    """A column: its name, its unit (shown in the header, e.g. ``apex (m)``), the format
    of its numbers in Markdown and HTML (None: ``str``) and, where a program reads the
    CSV by it, the CSV header (``key``, e.g. ``apex_height_m``; default the shown one)."""

    name: str
    unit: str | None = None
    format: str | Callable[[Any], str] | None = None
    key: str | None = None

    @property
    def header(self) -> str:
        return f"{self.name} ({self.unit})" if self.unit else self.name

    @property
    def csv_header(self) -> str:
        return self.key if self.key is not None else self.header


@dataclass(frozen=True)
class Table:
    """A named table of raw values (module docstring)."""

    name: str
    """The stem of its files (``summary`` -> ``summary.md``, ``summary.csv``)."""
    title: str
    """A sentence above the table on a page (what it shows, in which units)."""
    columns: tuple[Column, ...]
    rows: tuple[tuple[Any, ...], ...] = ()
    notes: tuple[str, ...] = field(default=())
    """Lines below the table in Markdown (e.g. why a condition failed)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "columns", tuple(self.columns))
        object.__setattr__(self, "rows", tuple(tuple(r) for r in self.rows))
        object.__setattr__(self, "notes", tuple(self.notes))
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(
                    f"table {self.name}: a row of {len(row)} cells for {len(self.columns)} columns"
                )

    @property
    def header(self) -> list[str]:
        return [c.header for c in self.columns]

    def formatted_rows(self) -> list[list[str]]:
        """Every row as formatted text (Markdown and HTML)."""
        return [
            [format_cell(v, c.format) for v, c in zip(row, self.columns, strict=True)]
            for row in self.rows
        ]

    def csv(self) -> str:
        return csv_table([c.csv_header for c in self.columns], self.rows)

    def markdown(self, title: bool = False) -> str:
        """The Markdown table (``title``: with its title above it), then its notes."""
        text = f"{self.title}\n\n" if title and self.title else ""
        text += markdown_table(self.header, self.formatted_rows())
        if self.notes:
            text += "\n" + "\n".join(self.notes) + "\n"
        return text

    def html(self) -> str:
        """An HTML ``<table>`` (cells escaped)."""
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.header)
        body = "".join(
            "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>\n"
            for row in self.formatted_rows()
        )
        return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}</tbody>\n</table>\n"

    def text(self, kind: str) -> str:
        """The table as ``md``, ``csv`` or ``html`` text."""
        if kind == "md":
            return self.markdown(title=True)
        if kind == "csv":
            return self.csv()
        if kind == "html":
            return self.html()
        raise ValueError(f"unknown table format {kind!r} (use {', '.join(TABLE_FORMATS)})")

    def write(self, folder: Path, formats: Sequence[str] = ("md", "csv")) -> list[str]:
        """Write ``NAME.md``, ``NAME.csv`` (and ``NAME.html``) into ``folder``; the file
        names written."""
        names = []
        for kind in formats:
            name = f"{self.name}.{kind}"
            atomic_write_text(Path(folder) / name, self.text(kind))
            names.append(name)
        return names


__all__ = [
    "MISSING",
    "TABLE_FORMATS",
    "Column",
    "Formatted",
    "Table",
    "csv_table",
    "fmt",
    "format_cell",
    "markdown_table",
]
