"""What a sweep's run holds once every point is in: the rows of its store, in the
sweep's point order, and its runs; the sweep folder is written from it alone."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drake_jump.studies.sweep.definition import Sweep


@dataclass
class SweepOutcome:
    sweep: Sweep
    rows: list[dict[str, Any]]
    """Every point's row, in the sweep's point order."""
    out_dir: Path
    computed: int
    """Points computed by this run (the others came from the store)."""
    wall_time_s: float
    runs: list[dict[str, Any]] = field(default_factory=list)
    """Every run of the sweep's store (``runs`` table): when, where, points computed, s."""


__all__ = ["SweepOutcome"]
