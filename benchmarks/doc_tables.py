"""The tables the benchmarks write: a file of its own under docs/, and copies of it in
other documents between the table's two marker lines (its first and last line)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def publish(block: str, table: Path, copies: Iterable[Path]) -> None:
    """Write ``block`` (marker line, table, marker line) to ``table`` and put it in place
    of the block between the same markers in each of ``copies`` that has them."""
    lines = block.strip("\n").splitlines()
    begin, end = lines[0], lines[-1]
    table.write_text(block, encoding="utf-8")
    print(f"wrote {table.relative_to(ROOT)}")
    for path in copies:
        text = path.read_text(encoding="utf-8")
        start, stop = text.find(begin), text.find(end)
        if start < 0 or stop < start:
            continue
        path.write_text(
            text[:start] + block.rstrip("\n") + text[stop + len(end) :], encoding="utf-8"
        )
        print(f"refreshed the table in {path.relative_to(ROOT)}")
