"""HTML pages from Markdown: the one path by which the package writes every index page.

:func:`markdown_page` renders CommonMark with tables (markdown-it-py) into a
self-contained page with a small stylesheet: wide tables scroll inside their own box
instead of widening the page, images fit the width, links are ordinary relative links.
Raw HTML in the Markdown is shown as text, not interpreted (study descriptions and
condition names come from users' files).
"""

from __future__ import annotations

import html

from markdown_it import MarkdownIt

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


__all__ = ["STYLE", "markdown_html", "markdown_page"]
