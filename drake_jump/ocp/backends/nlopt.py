"""NLopt through Drake's MathematicalProgram and NloptSolver, with a derivative-free
algorithm (BOBYQA by default), serial.

Alone it starts at the variables' initial values within their bounds; after another back
end (``cmaes+nlopt``) it polishes the run's best point within a box of a few of that
back end's final spreads (:meth:`NloptBackend.follow`). Its checkpoint record is a
:class:`NloptRecord` of every finished evaluation (the algorithm is deterministic and is
replayed from it on resume); its stop reason is ``nlopt``: NLopt's result
(:data:`NLOPT_STATUS`), or ``skipped: ...`` when too little budget is left.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.solvers import MathematicalProgram, NloptSolver, SolverOptions

from drake_jump.ocp.backends.base import (
    Backend,
    ReplayRecord,
    RunContext,
    cost,
    final_entry,
    whole,
)
from drake_jump.ocp.parallel import PopulationEvaluator
from drake_jump.ocp.state import Phase
from drake_jump.util.checks import number
from drake_jump.util.errors import InputError

DERIVATIVE_FREE_PREFIXES = ("LN_", "GN_")
"""NLopt algorithm families that use no gradient (local and global)."""
NLOPT_EXAMPLES = "LN_BOBYQA, LN_COBYLA, LN_SBPLX, LN_NELDERMEAD"
"""Derivative-free NLopt algorithms an error message suggests."""

NLOPT_STATUS = {
    1: "success",
    2: "stopval reached",
    3: "ftol reached",
    4: "xtol reached",
    5: "max_eval reached",
    6: "max_time reached",
    -1: "failure",
    -2: "invalid arguments",
    -3: "out of memory",
    -4: "roundoff limited",
    -5: "forced stop",
}
"""NLopt's result codes (nlopt.h)."""
NLOPT_CONVERGED = ("success", "stopval reached", "ftol reached", "xtol reached")
NLOPT_BUDGET = ("max_eval reached", "max_time reached")
SKIPPED = "skipped"
"""How the stop reason of a phase with too little budget left to start begins."""


@functools.cache
def _nlopt_knows(algorithm: str) -> bool:
    """Whether Drake's NloptSolver has an algorithm of this name: a one-evaluation solve
    of a trivial problem (Drake names the unknown ones, and lists the rest, only there)."""
    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(1, "u")
    prog.AddBoundingBoxConstraint(-1.0, 1.0, u)
    prog.AddCost(lambda v: v[0] * v[0], u)
    options = SolverOptions()
    options.SetOption(NloptSolver.id(), NloptSolver.AlgorithmName(), algorithm)
    options.SetOption(NloptSolver.id(), NloptSolver.MaxEvalName(), 1)
    try:
        NloptSolver().Solve(prog, np.array([0.5]), options)
    except RuntimeError as err:
        if str(err).startswith("Unknown NLopt algorithm"):
            return False
    return True


@dataclass(frozen=True)
class NloptSettings:
    """Drake NloptSolver settings (derivative-free algorithms only)."""

    algorithm: str = "LN_BOBYQA"
    """An NLopt algorithm name without derivatives (LN_* or GN_*)."""
    xtol_abs_s: float = 1e-6
    """s: stop when a step changes every variable by less than this."""
    ftol_abs_m: float = 1e-9
    """m: stop when a step changes the objective by less than this."""
    polish_radius: float = 3.0
    """Half-width of the polishing box around the CMA-ES result, in CMA-ES's final
    standard deviations per variable (at least ``10 * xtol_abs_s``)."""
    evaluations_per_checkpoint: int = 12
    """NLopt evaluates serially: write a checkpoint and a history entry this often."""

    def __post_init__(self) -> None:
        if not isinstance(self.algorithm, str) or not self.algorithm.startswith(
            DERIVATIVE_FREE_PREFIXES
        ):
            raise InputError(
                f"NLopt algorithm {self.algorithm!r}: use a derivative-free one (LN_* or "
                f"GN_*, e.g. {NLOPT_EXAMPLES})"
            )
        if not _nlopt_knows(self.algorithm):
            raise InputError(
                f"unknown NLopt algorithm {self.algorithm!r}: use a derivative-free one of "
                f"Drake's NLopt (LN_* or GN_*, e.g. {NLOPT_EXAMPLES})"
            )
        for name in ("xtol_abs_s", "ftol_abs_m", "polish_radius"):
            if not (number(getattr(self, name), name) >= 0):
                raise InputError(f"{name}: must be >= 0, got {getattr(self, name)}")
        whole(self.evaluations_per_checkpoint, "evaluations_per_checkpoint", 1)


@dataclass
class NloptRecord(ReplayRecord):
    """The NLopt phase of a run (:class:`ReplayRecord`): ``RunState.nlopt``."""


class NloptBackend(Backend):
    """NLopt (module docstring)."""

    phase = Phase.NLOPT
    settings_field = "nlopt"
    settings_type = NloptSettings
    record_field = "nlopt"
    replayed = True
    uses_pool = False

    def batch(self, settings: NloptSettings, n_variables: int) -> int:
        return 1

    def follow(self, run: RunContext, spread: np.ndarray) -> None:
        """The polishing box: ``polish_radius`` spreads (at least ``10 * xtol_abs_s``)
        around the run's best point, within the variables' bounds."""
        s, v, n = run.state, run.problem.variables, run.settings.nlopt
        center = np.asarray(s.best_x, float)
        half = np.maximum(n.polish_radius * spread, 10.0 * n.xtol_abs_s)
        lower = np.maximum(center - half, v.lower)
        upper = np.minimum(center + half, v.upper)
        s.nlopt = NloptRecord.starting(run, center, lower, upper)

    def run(self, run: RunContext) -> None:
        s, v, n = run.state, run.problem.variables, run.settings.nlopt
        if s.nlopt is None:
            s.nlopt = NloptRecord.starting(run, v.initial, v.lower, v.upper)
        ns = s.nlopt
        dim = len(v.names)
        if ns.max_eval < 2 * dim + 1:  # BOBYQA's initial model needs 2n+1 points
            s.stop_reason["nlopt"] = f"{SKIPPED}: {ns.max_eval} evaluations left"
            return
        if run.serial_evaluator is None:
            # NLopt is serial: a pool already started (and warm) serves it one jump at a
            # time; otherwise this process evaluates (the same results either way)
            run.serial_evaluator = run.population_evaluator or PopulationEvaluator(
                run.problem.spec(), threads=1
            )
        evaluate = run.serial_evaluator
        # resume: the deterministic algorithm is replayed; recorded points are not re-simulated
        recorded, history_until = ns.rewind(s)
        scale = v.scale
        cache = ns.cache
        raised: list[BaseException] = []

        def objective(u):
            if raised:  # NLopt swallows exceptions: stop at once and re-raise after Solve
                raise raised[0]
            is_autodiff = u.dtype == object
            values = ExtractValue(u).ravel() if is_autodiff else np.asarray(u, float)
            x = values * scale
            key = x.tobytes()
            try:
                if key not in cache:
                    cache[key] = run.score(evaluate(x[np.newaxis])[0])
                apex = cache[key]
                run.note(x, apex)
                done = s.evaluations - ns.evaluations_before
                if done % n.evaluations_per_checkpoint == 0 and s.evaluations > history_until:
                    run.record_history({"generation_best_apex_m": s.best_apex_m})
                    if len(cache) > recorded:
                        run.save()
                    run.notify()
            except BaseException as err:
                raised.append(err)
                raise
            f = cost(apex)
            if is_autodiff:
                return AutoDiffXd(f, np.zeros(u[0].derivatives().size))
            return f

        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(dim, "u")
        prog.AddBoundingBoxConstraint(ns.lower / scale, ns.upper / scale, u)
        prog.AddCost(objective, u, description="negative apex height (m)")
        options = SolverOptions()
        sid = NloptSolver.id()
        options.SetOption(sid, NloptSolver.AlgorithmName(), n.algorithm)
        options.SetOption(sid, NloptSolver.MaxEvalName(), int(ns.max_eval))
        options.SetOption(
            sid, NloptSolver.XAbsoluteToleranceName(), float(n.xtol_abs_s / scale.max())
        )
        options.SetOption(sid, NloptSolver.XRelativeToleranceName(), 0.0)
        options.SetOption(sid, NloptSolver.FAbsoluteToleranceName(), float(n.ftol_abs_m))
        result = NloptSolver().Solve(prog, ns.start / scale, options)
        if raised:
            raise raised[0]
        code = int(result.get_solver_details().status)
        s.stop_reason["nlopt"] = NLOPT_STATUS.get(code, f"status {code}")
        final_entry(run)

    def status(self, stop_reason: dict[str, Any]) -> str | None:
        reason = stop_reason.get("nlopt")
        if reason in NLOPT_BUDGET:
            return "budget"
        if reason is not None and reason not in NLOPT_CONVERGED:
            if not str(reason).startswith(SKIPPED):
                return "failed"  # NLopt gave up; the best point found so far is still reported
        return None


BACKEND = NloptBackend()
