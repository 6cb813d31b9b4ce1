"""What a study's run found: each condition's outcome and the study's.

:class:`ConditionOutcome` holds what became of one condition (its status, control,
jump, optimisation and sensitivity) and gives its summary and result file;
:class:`StudyOutcome` holds all of them with the study, and is what the study folder's
tables (:mod:`drake_jump.studies.tables`) and pages (:mod:`drake_jump.studies.folder`)
are built from.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.control.base import Control
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.studies.comparisons import compare
from drake_jump.studies.format import OPTIMISE, Study
from drake_jump.studies.numbers import propulsion_numbers


@dataclass
class ConditionOutcome:
    """What became of one condition."""

    name: str
    status: str
    """``ok``, ``invalid`` (its model could not be built or simulated) or ``skipped``
    (it needs a condition that failed)."""
    manipulations: tuple[str, ...] = ()
    source: str = OPTIMISE
    """Where its control came from: ``optimise``, ``reuse`` or ``explicit``."""
    error: str | None = None
    control: Control | None = None
    """The control it was simulated with."""
    start: str = ""
    """Where it started (the posture of its equilibrium)."""
    posture: str | tuple[float, ...] | None = None
    """The start posture given to the problem and the simulation (None: the family's)."""
    result: SimulationResult | None = None
    model: Model | None = None
    optimization: dict[str, Any] | None = None
    sensitivity: dict[str, dict[str, float]] | None = None
    """Per time of the control (SOL..HAM for switch times): ``earlier_mm`` and
    ``later_mm``, the apex lost when that time alone moves 5 ms earlier or later
    (negative: the jump got higher)."""

    @property
    def switch_times_s(self) -> np.ndarray | None:
        """s (6,): when each MTC's STIM starts its rise to maximal (None without a control)."""
        return None if self.control is None else np.asarray(self.control.switch_on_times)

    def numbers(self) -> dict[str, Any] | None:
        """The jump's summary plus its propulsion numbers (None without a jump)."""
        if self.result is None:
            return None
        return {**self.result.summary, **propulsion_numbers(self.result)}

    def summary(self) -> dict[str, Any]:
        """The simulate summary keys, the propulsion numbers, and where the control came
        from (the JSON of ``study --json``)."""
        if self.result is None:
            return {
                "status": self.status,
                "error": self.error,
                "manipulations": list(self.manipulations),
            }
        out = self.numbers()
        out["status"] = self.status
        out["control_source"] = self.source
        out["start"] = self.start
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
            if "seeds" in self.optimization:
                out["seeds"] = self.optimization["seeds"]
        if self.sensitivity is not None:
            out["sensitivity_mm_per_5ms"] = self.sensitivity
        return out

    def record(self, command: str | None) -> dict[str, Any]:
        """The condition's result file (readable by ``drake-jump report``)."""
        assert self.result is not None
        out = self.result.record(command)
        out.update(propulsion_numbers(self.result))
        out["condition"] = self.name
        out["control_source"] = self.source
        out["start"] = self.start
        if self.optimization is not None:
            out["evaluations"] = self.optimization["evaluations"]
            out["wall_time_s"] = self.optimization["wall_time_s"]
            out["optimization"] = self.optimization["describe"]
            if "seeds" in self.optimization:
                out["seeds"] = self.optimization["seeds"]
        if self.sensitivity is not None:
            out["sensitivity_mm_per_5ms"] = self.sensitivity
        return out


@dataclass
class StudyOutcome:
    """All conditions of a run, in the study's file order, and where they were written."""

    study: Study
    conditions: dict[str, ConditionOutcome]
    out_dir: Path | None
    wall_time_s: float
    optimizer: OptimizerSettings | None = None
    """The settings of every optimisation."""
    interrupted: bool = False
    """Ctrl-C or SIGTERM stopped the run: only the conditions with a result finished."""

    def summaries(self) -> dict[str, dict[str, Any]]:
        return {name: c.summary() for name, c in self.conditions.items()}

    def comparisons(self) -> list[dict[str, Any]]:
        """Each named comparison (those with keys): its name and the rows of
        :func:`~drake_jump.studies.comparisons.compare`."""
        numbers = {name: c.numbers() for name, c in self.conditions.items()}
        return [
            {"name": c.name, "description": c.description, "pairs": compare(c, numbers)}
            for c in self.study.comparisons
            if c.keys
        ]


def seed_runs(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """What the optimisations of one condition with several seeds found: per seed its
    optimum, status and jumps, and the spread of the optima (mm; max - min)."""
    apexes = [r["apex_height_m"] for r in runs]
    return {
        "runs": [
            {
                "seed": r["seed"],
                "apex_height_m": r["apex_height_m"],
                "status": r["status"],
                "evaluations": r["evaluations"],
                "wall_time_s": r["wall_time_s"],
            }
            for r in runs
        ],
        "spread_mm": (max(apexes) - min(apexes)) * 1000.0,
    }


__all__ = ["ConditionOutcome", "StudyOutcome", "seed_runs"]
