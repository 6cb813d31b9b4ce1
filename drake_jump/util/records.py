"""Provenance: where a result came from, recorded in every result file."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

from drake_jump.util.version import __version__


def provenance(
    model: str, manipulations: Sequence[str] = (), command: str | None = None
) -> dict[str, Any]:
    """Package version, parameter set, manipulations and the command that made a result."""
    return {
        "package": "drake_jump",
        "version": __version__,
        "parameter_set": model,
        "manipulations": list(manipulations),
        "command": command if command is not None else " ".join(sys.argv),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
