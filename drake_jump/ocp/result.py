"""The outcome of an optimisation (:func:`~drake_jump.ocp.optimizer.optimize`): the best
decision vector, its control and objective, the counters, the stop and the history."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.control.base import Control
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.settings import OptimizerSettings
from drake_jump.util.checks import MUSCLES
from drake_jump.util.files import to_jsonable

__all__ = ["OptimizationResult"]


@dataclass
class OptimizationResult:
    """The outcome of :func:`optimize`."""

    problem: OptimalControlProblem
    settings: OptimizerSettings
    decision_vector_s: np.ndarray
    """The best candidate (s, in ``problem.variables.names`` order)."""
    control: Control
    """The best candidate's control (``problem.control(decision_vector_s)``): the jump
    the optimiser found, as it was simulated."""
    apex_height_m: float
    """m: the best objective on the optimiser's engine: the apex of the best jump, less
    the problem's penalties (none for a jump that took off within the depth limit)."""
    evaluations: int
    """Jumps evaluated (including those of earlier sessions of a resumed run)."""
    generations: int
    """CMA-ES generations (NLopt: checkpoint blocks)."""
    wall_time_s: float
    """s, over all sessions of the run."""
    status: str
    """``converged``, ``budget``, ``interrupted`` or ``failed`` (NLopt gave up)."""
    stop_reason: dict[str, Any]
    history: list[dict[str, Any]]
    """One entry per generation / NLopt block: evaluations, wall_time_s, best_apex_m, ..."""
    fingerprint: str
    backend: str
    failed_evaluations: int = 0
    resumed: bool = False

    @property
    def switch_times_s(self) -> np.ndarray:
        """s: the switch times the best candidate is simulated with, in its family's
        layout (:meth:`DecisionVariables.simulated_switch_times`: six switch times
        SOL..HAM of a squat jump, twelve off then on times of a countermovement)."""
        return self.problem.variables.simulated_switch_times(self.decision_vector_s)

    @property
    def relative_switch_times_s(self) -> np.ndarray:
        """When each MTC's STIM starts its rise to maximal (s, (6,)), relative to the
        first one to do so."""
        on = np.asarray(self.control.switch_on_times, float)
        return on - on.min()

    @property
    def switch_order(self) -> tuple[str, ...]:
        """MTC names in the order their STIM starts its rise (ties keep SOL..HAM order)."""
        order = np.argsort(self.control.switch_on_times, kind="stable")
        return tuple(MUSCLES[i] for i in order)

    def describe(self) -> dict[str, Any]:
        """The optimiser's side of the result file (JSON-ready)."""
        p = self.problem
        return to_jsonable(
            {
                "method": self.settings.method,
                "status": self.status,
                "stop_reason": self.stop_reason,
                "engine": p.engine,
                "engine_apex_height_m": self.apex_height_m,
                "minimum_cm_height_m": p.minimum_cm_height_m,
                "control": self.control.to_dict(),
                "switch_times_relative_to_first_s": dict(
                    zip(MUSCLES, self.relative_switch_times_s, strict=True)
                ),
                "switch_order": list(self.switch_order),
                "decision_vector_s": dict(
                    zip(p.variables.names, self.decision_vector_s, strict=True)
                ),
                "evaluations": self.evaluations,
                "generations": self.generations,
                "failed_evaluations": self.failed_evaluations,
                "wall_time_s": self.wall_time_s,
                "settings": self.settings.as_dict(),
                "variables": p.variables.to_dict(),
                "backend": self.backend,
                "resumed": self.resumed,
                "fingerprint": self.fingerprint,
                "history": self.history,
            }
        )
