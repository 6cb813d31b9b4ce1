"""The result file of an optimisation, for every family.

The optimal jump is re-simulated on the Diagram (the reference engine) and recorded with
the keys of ``drake-jump simulate --json``, plus ``evaluations``, ``wall_time_s``,
``optimization`` (:meth:`OptimizationResult.describe`: method, status, the control, the
engine's objective, settings, history, ...) and ``provenance``.

>>> record = result_record(optimize(problem), command="drake-jump optimize")
"""

from __future__ import annotations

from typing import Any

from drake_jump.ocp.optimizer import OptimizationResult
from drake_jump.sim.simulation import SimulationResult, simulate


def simulate_optimum(result: OptimizationResult) -> SimulationResult:
    """The optimal jump of ``result`` simulated on the Diagram, with time series."""
    p = result.problem
    return simulate(p.model, result.control, initial_state=p.initial_state)


def result_record(
    result: OptimizationResult,
    command: str | None = None,
    jump: SimulationResult | None = None,
) -> dict[str, Any]:
    """The result file (JSON-ready keys, module docstring) of ``result``. ``jump``: the
    optimum already simulated by :func:`simulate_optimum` (simulated here when None)."""
    if jump is None:
        jump = simulate_optimum(result)
    out = jump.record(command)
    out["evaluations"] = result.evaluations
    out["wall_time_s"] = result.wall_time_s
    out["optimization"] = result.describe()
    return out
