"""Pages: the one builder of every index page (study, sweep, report folders), in
Markdown and HTML.

A :class:`Page` is built from what an outcome holds (headings, text, the
:class:`~drake_jump.util.tables.Table` objects it made, figures, the files it wrote),
never from what is found on disk, and is written as ``index.md`` and ``index.html``.

:func:`markdown_page` renders CommonMark with tables (markdown-it-py) into a
self-contained page with a small stylesheet: wide tables scroll inside their own box
instead of widening the page, images fit the width, links are ordinary relative links.
Raw HTML in the Markdown is shown as text, not interpreted (study descriptions and
condition names come from users' files).
"""

from __future__ import annotations

import html
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from markdown_it import MarkdownIt

from drake_jump.util.files import atomic_write_text
from drake_jump.util.tables import Table

STYLE = """
body{font-family:sans-serif;line-height:1.4;max-width:1400px;margin:1em auto;padding:0 1em;
overflow-wrap:break-word}
table{display:block;max-width:100%;overflow-x:auto;border-collapse:collapse;margin:0.5em 0 1em}
td,th{border:1px solid #bbb;padding:2px 8px;text-align:right;white-space:nowrap}
td:first-child,th:first-child{text-align:left}
th{background:#f3f3f3}
img{max-width:100%;height:auto;border:1px solid #ddd}
pre{max-width:100%;overflow-x:auto;background:#f6f6f6;padding:0.5em}
code{background:#f3f3f3;padding:0 2px}
p,li{overflow-wrap:anywhere}
""".strip()
"""The stylesheet of every page (wide tables and code scroll in their box)."""

_RENDERER = MarkdownIt("commonmark", {"html": False}).enable("table")


def markdown_html(markdown: str) -> str:
    """The HTML body of ``markdown`` (CommonMark with tables; raw HTML escaped)."""
    return _RENDERER.render(markdown)


def markdown_page(title: str, markdown: str) -> str:
    """A complete, self-contained HTML page titled ``title`` showing ``markdown``."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title>\n<style>\n{STYLE}\n</style></head>\n<body>\n"
        + markdown_html(markdown)
        + "</body></html>\n"
    )


@dataclass
class Page:
    """An index page under construction (module docstring): add parts in order, then
    :meth:`write` it."""

    title: str
    parts: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    """The tables shown on the page, in order."""

    def heading(self, text: str, level: int = 2) -> Page:
        self.parts.append(("\n" if self.parts else "") + "#" * level + f" {text}\n\n")
        return self

    def text(self, markdown: str) -> Page:
        """A paragraph (or any Markdown); nothing for an empty string."""
        if markdown:
            self.parts.append(markdown if markdown.endswith("\n") else markdown + "\n")
        return self

    def paragraph(self, markdown: str) -> Page:
        """``markdown`` followed by a blank line (nothing for an empty string)."""
        if markdown:
            self.parts.append(markdown.rstrip("\n") + "\n\n")
        return self

    def table(self, table: Table, title: bool = True) -> Page:
        """``table`` (with its title above it)."""
        self.tables.append(table)
        self.parts.append(table.markdown(title=title))
        return self

    def bullets(self, lines: Iterable[str], empty: str | None = None) -> Page:
        """A list of ``lines`` (``empty``, when given, stands for no lines)."""
        lines = list(lines)
        if lines:
            self.parts.append("".join(f"- {line}\n" for line in lines))
        elif empty is not None:
            self.parts.append(empty + "\n")
        return self

    def image(self, alt: str, path: str) -> Page:
        self.parts.append(f"\n![{alt}]({path})\n")
        return self

    def markdown(self) -> str:
        return f"# {self.title}\n\n" + "".join(self.parts).lstrip("\n")

    def table_files(self, formats: Iterable[str] = ("md", "csv")) -> list[str]:
        """The files :meth:`write` writes for the page's tables."""
        formats = tuple(formats)
        return [f"{t.name}.{kind}" for t in self.tables for kind in formats]

    def write(
        self, folder: Path, stem: str = "index", table_formats: Iterable[str] = ("md", "csv")
    ) -> list[str]:
        """Write ``STEM.md`` and ``STEM.html`` into ``folder``, and each table of the page
        as ``NAME.md``, ``NAME.csv`` (``table_formats``; none: ``()``); the names written."""
        folder = Path(folder)
        written = []
        formats = tuple(table_formats)
        for table in self.tables:
            written += table.write(folder, formats)
        text = self.markdown()
        atomic_write_text(folder / f"{stem}.md", text)
        atomic_write_text(folder / f"{stem}.html", markdown_page(self.title, text))
        return [*written, f"{stem}.md", f"{stem}.html"]


__all__ = ["STYLE", "Page", "markdown_html", "markdown_page"]
