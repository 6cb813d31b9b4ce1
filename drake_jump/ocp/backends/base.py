"""What every optimiser back end is: the :class:`Backend` protocol, the run it works on
(:class:`RunContext`), and what the deterministic back ends share (:class:`ReplayRecord`).

A back end owns its settings dataclass (which validates itself on construction), its
checkpoint record (a field of :class:`~drake_jump.ocp.state.RunState`) and its stop
reasons (keys of ``RunState.stop_reason``, read back by :meth:`Backend.status`). The
run's loop (:mod:`drake_jump.ocp.optimizer`) never asks which back end it has: it calls
:meth:`Backend.run` for the current phase, hands a finished back end's result to the
next one of the method (:meth:`Backend.spread`, :meth:`Backend.follow`), and writes the
checkpoints, the history and the progress around them.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from drake_jump.ocp.parallel import PopulationEvaluator
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.state import Phase, RunState
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.util.errors import InputError

FAILED_APEX_M = 0.0
"""m: the objective given to a candidate whose simulation failed (worse than any jump)."""

__all__ = [
    "FAILED_APEX_M",
    "Backend",
    "Phase",
    "ReplayRecord",
    "RunContext",
    "cost",
    "final_entry",
    "whole",
]


def cost(apex: float) -> float:
    """What the back ends minimise: -objective (m); a failed simulation counts as
    :data:`FAILED_APEX_M`."""
    return -apex if math.isfinite(apex) else -FAILED_APEX_M


def whole(value: Any, where: str, minimum: int) -> None:
    """That ``value`` is a whole number >= ``minimum``, else an InputError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{where}: must be a whole number, got {value!r}")
    if value < minimum:
        raise InputError(f"{where}: must be >= {minimum}, got {value}")


class RunContext(Protocol):
    """What a back end uses of the run (:class:`drake_jump.ocp.optimizer._Run`)."""

    problem: OptimalControlProblem
    settings: Any
    """The run's :class:`~drake_jump.ocp.settings.OptimizerSettings`."""
    state: RunState
    population_evaluator: PopulationEvaluator | None
    serial_evaluator: PopulationEvaluator | None

    def pool(self) -> PopulationEvaluator:
        """The run's population evaluator (started on first use)."""

    def score(self, outcome: JumpOutcome) -> float:
        """The problem's objective of an outcome (m; NaN for a failed simulation)."""

    def note(self, x: np.ndarray, apex: float) -> None:
        """Count an evaluation of ``x`` and keep it if it is the best so far."""

    def record_history(self, entry: dict[str, Any]) -> None:
        """Append a history entry (the run's counters, then ``entry``)."""

    def save(self) -> None:
        """Write the checkpoint (if the run has one)."""

    def notify(self) -> None:
        """Hand the latest (checkpointed) history entry to the callback."""


class Backend(ABC):
    """One optimiser back end: a phase of a run."""

    phase: ClassVar[Phase]
    """The phase it runs (its name)."""
    settings_field: ClassVar[str]
    """The field of :class:`~drake_jump.ocp.settings.OptimizerSettings` holding its settings."""
    settings_type: ClassVar[type]
    """Its settings dataclass (validated on construction: an InputError naming the setting)."""
    record_field: ClassVar[str]
    """The field of :class:`~drake_jump.ocp.state.RunState` holding its checkpoint record."""
    described_always: ClassVar[bool] = True
    """Whether its settings are part of every run's description, used or not (the back
    ends that predate IPOPT's, so that the fingerprints of those runs never change), or
    only of the runs that use it."""
    replayed: ClassVar[bool] = False
    """Deterministic, and resumed by replaying its record of finished evaluations: that
    record is saved when the run is interrupted (it holds only finished evaluations)."""
    uses_pool: ClassVar[bool] = True
    """Whether it evaluates batches on the run's population evaluator (connected before
    any work when the run has a scheduler)."""

    @property
    def name(self) -> str:
        return self.phase.value

    def settings_of(self, settings: Any) -> Any:
        """Its part of an :class:`~drake_jump.ocp.settings.OptimizerSettings`."""
        return getattr(settings, self.settings_field)

    def check_budget(self, settings: Any, max_evaluations: int) -> None:
        """That a budget of ``max_evaluations`` is enough for it (``settings``: its own);
        by default any budget is."""
        return None

    @abstractmethod
    def batch(self, settings: Any, n_variables: int) -> int:
        """The largest number of candidates it evaluates at once (``settings``: its own)."""

    @abstractmethod
    def run(self, run: RunContext) -> None:
        """Run (or resume) its phase to its stop, recording why in ``run.state.stop_reason``
        and its last history entry; the loop then moves the run to the next phase."""

    def spread(self, run: RunContext) -> np.ndarray:
        """Per variable, the spread of its result (a following back end searches within a
        few of them)."""
        raise InputError(f"{self.name} cannot be followed by another back end")

    def follow(self, run: RunContext, spread: np.ndarray) -> None:
        """Start its phase around the run's best point, ``spread`` being the previous back
        end's :meth:`spread`."""
        raise InputError(f"{self.name} cannot follow another back end")

    @abstractmethod
    def status(self, stop_reason: dict[str, Any]) -> str | None:
        """``budget`` or ``failed`` when its stop reason in ``stop_reason`` says so, else
        None (converged, or it did not run)."""


@dataclass
class ReplayRecord:
    """The phase of a deterministic back end: its box, budget and every finished
    evaluation (the algorithm is replayed from ``cache`` when a run is resumed)."""

    start: np.ndarray
    """The starting point (a decision vector)."""
    lower: np.ndarray
    upper: np.ndarray
    """Bounds of the phase (the variables' bounds, or a box around an earlier result)."""
    max_eval: int
    """Evaluations the phase may spend."""
    evaluations_before: int
    """The run's evaluations when the phase started."""
    failed_before: int
    """The run's failed evaluations when the phase started."""
    cache: dict[bytes, float] = field(default_factory=dict)
    """Objective (m) of each evaluated point, by the bytes of its decision vector."""

    @classmethod
    def starting(cls, run: RunContext, start: Any, lower: Any, upper: Any) -> ReplayRecord:
        """A phase starting now at ``start`` within ``lower``..``upper``, with what is
        left of the run's budget."""
        s = run.state
        return cls(
            start=np.asarray(start, float),
            lower=np.asarray(lower, float),
            upper=np.asarray(upper, float),
            max_eval=run.settings.max_evaluations - s.evaluations,
            evaluations_before=s.evaluations,
            failed_before=s.failed_evaluations,
        )

    def rewind(self, state: RunState) -> tuple[int, int]:
        """Set ``state``'s counters back to the phase's start (a resumed phase replays its
        recorded points, counting them again without simulating them); returns (points
        recorded so far, evaluations of the last history entry)."""
        state.evaluations = self.evaluations_before
        state.failed_evaluations = self.failed_before
        return len(self.cache), state.history[-1]["evaluations"] if state.history else 0


def final_entry(run: RunContext) -> None:
    """A last history entry for the evaluations since the last one (if any)."""
    s = run.state
    last_entry = s.history[-1]["evaluations"] if s.history else None
    if last_entry != s.evaluations:
        run.record_history({"generation_best_apex_m": s.best_apex_m})
