"""Checks of user input that every layer shares: one number, six numbers by MTC.

Each check returns the checked value or raises :class:`~drake_jump.util.errors.InputError`
with a one-line message naming what was wrong (``switch time of VAS: must be >= 0 s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from drake_jump.util.errors import InputError

MUSCLES: tuple[str, ...] = ("SOL", "GAS", "VAS", "RF", "GLU", "HAM")
"""The six MTCs, in the order of every per-MTC vector of the package."""


def is_number(value: Any) -> bool:
    """A real number (not a bool)."""
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)


def number(value: Any, where: str) -> float:
    """A finite number, else InputError naming ``where``."""
    if not is_number(value):
        raise InputError(f"{where}: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where}: must be finite, got {v}")
    return v


def in_muscle_order(values: Mapping[str, Any], where: str) -> list[Any]:
    """The values of a mapping by MTC, SOL..HAM; InputError naming ``where`` for an
    unknown or a missing MTC."""
    unknown = [k for k in values if k not in MUSCLES]
    if unknown:
        raise InputError(f"{where}: unknown muscle {unknown[0]!r}")
    missing = [m for m in MUSCLES if m not in values]
    if missing:
        raise InputError(f"{where}: missing {', '.join(missing)}")
    return [values[m] for m in MUSCLES]


def by_muscle(
    values: Any,
    what: str,
    *,
    scalar: bool = False,
    low: float | None = None,
    high: float | None = None,
    unit: str = "s",
) -> np.ndarray:
    """Six numbers (SOL..HAM) from a sequence, a mapping by MTC or, with ``scalar``, one
    number for all; each finite and within [``low``, ``high``] where given.

    ``what`` names one value (``switch time``): messages read ``switch time of SOL: must
    be >= 0 s`` and ``switch times: expected 6 values (SOL..HAM)``."""
    plural = f"{what}s"
    if scalar and is_number(values):
        values = [values] * len(MUSCLES)
    if isinstance(values, Mapping):
        values = in_muscle_order(values, plural)
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise InputError(f"{plural}: expected 6 numbers (SOL..HAM), got {values!r}")
    if len(values) != len(MUSCLES):
        raise InputError(f"{plural}: expected 6 values (SOL..HAM), got {len(values)}")
    out = np.empty(len(MUSCLES))
    for i, v in enumerate(values):
        where = f"{what} of {MUSCLES[i]}"
        x = number(v, where)
        if low is not None and high is not None and not low <= x <= high:
            raise InputError(f"{where}: must lie in [{low:g}, {high:g}], got {v}")
        if low is not None and x < low:
            raise InputError(f"{where}: must be >= {low:g} {unit}, got {v}".replace(" ,", ","))
        if high is not None and x > high:
            raise InputError(f"{where}: must be <= {high:g} {unit}, got {v}")
        out[i] = x
    return out


def rate(value: Any, what: str = "ramp rate") -> float:
    """A rate of change of STIM (1/s) > 0, ``inf`` for an instant change, else InputError."""
    try:
        r = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected a number or inf, got {value!r}") from None
    if math.isnan(r) or r <= 0:
        raise InputError(f"{what}: must be > 0 (1/s) or inf, got {value!r}")
    return r


def rate_to_json(r: float) -> float | str:
    """A rate for a JSON file: the number, or ``"inf"``."""
    return r if math.isfinite(r) else "inf"


def keyed(values: Any) -> dict[str, float]:
    """Six values as a mapping by MTC (SOL..HAM)."""
    return {m: float(v) for m, v in zip(MUSCLES, values, strict=True)}
