"""Measured trials as data: the vertical force of a force plate against time
(:class:`ForcePlateTrial`, checked by :func:`trial_from_arrays`) and joint angles against
time (:class:`JointAngleTrial`); what the readers of CSV (:mod:`drake_jump.analysis.forceplate`)
and C3D (:mod:`drake_jump.analysis.c3d`) files return."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.util.errors import InputError

MAX_FORCE_N = 1e5
"""Largest vertical force accepted in a trial, N: a jump stays below 10 kN, and plates
are rated to 10-40 kN; a sample beyond is a unit or export error (and 1e300 N would
overflow the metrics)."""


@dataclass(frozen=True)
class ForcePlateTrial:
    """Vertical ground reaction force against time."""

    time: np.ndarray
    """s, (n,), strictly increasing."""
    force: np.ndarray
    """Total vertical force of the floor on the body, N, (n,)."""
    legs: np.ndarray | None = None
    """Per plate (e.g. left and right leg), N, (n, k); their sum is ``force``."""
    source: str = ""
    """File or origin (provenance)."""

    @property
    def sample_rate(self) -> float:
        """Hz: samples per second (median interval)."""
        return float(1.0 / np.median(np.diff(self.time)))


def trial_from_arrays(
    time: Any, force: Any, legs: Any = None, source: str = "trial"
) -> ForcePlateTrial:
    """A checked trial: at least 10 finite samples, time strictly increasing."""
    t = np.asarray(time, dtype=float)
    f = np.asarray(force, dtype=float)
    if t.ndim != 1 or f.shape != t.shape:
        raise InputError(f"{source}: time and force must be equally long columns")
    if t.size < 10:
        raise InputError(f"{source}: a trial needs at least 10 samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise InputError(f"{source}: time and force must be finite numbers")
    large = np.flatnonzero(np.abs(f) > MAX_FORCE_N)
    if legs is not None and not large.size:
        large = np.flatnonzero(np.any(np.abs(np.asarray(legs, float)) > MAX_FORCE_N, axis=-1))
    if large.size:
        k = int(large[0])
        raise InputError(
            f"{source}: the force at sample {k + 1} ({t[k]:g} s) exceeds {MAX_FORCE_N:g} N "
            "in magnitude (not newtons? a plate is rated to 10-40 kN)"
        )
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise InputError(
            f"{source}: time does not increase at sample {k + 1} ({t[k]:g} s, then {t[k + 1]:g} s)"
        )
    return ForcePlateTrial(t, f, None if legs is None else np.asarray(legs, float), source)


JOINT_COLUMNS = ("ankle", "knee", "hip")


@dataclass(frozen=True)
class JointAngleTrial:
    """Measured anatomical joint angles against time (180 deg = extended, as the model's)."""

    time: np.ndarray
    """s, (n,), strictly increasing."""
    angles_deg: np.ndarray
    """Ankle, knee, hip, deg, (n, 3)."""
    source: str = ""
