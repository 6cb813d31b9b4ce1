"""A gradient back end: Drake's MathematicalProgram given the jump's own gradient
(:mod:`drake_jump.fast.gradient`: internal numerical differentiation on the jump's
steps, compiled engine), solved by SNOPT (SQP, quasi-Newton) or IPOPT
(interior point, limited-memory quasi-Newton), or by SciPy's bound-constrained
quasi-Newton L-BFGS-B (the default: fewest jumps; Drake's NLopt is built without its L-BFGS).

Alone it starts at the variables' initial values; after CMA-ES (``cmaes+gradient``) it
polishes the run's best point within the variables' bounds (:meth:`GradientBackend.follow`);
it never ends below its start: the run keeps the best point it evaluated. Each
evaluation is one jump and its gradient (about 4 jump-times for the five switch times,
benchmarks/bench_gradient.py); the run's budget counts evaluations. Its checkpoint
record is a :class:`GradientRecord` of every finished evaluation with its gradient (the
solvers are deterministic and are replayed from it on resume); its stop reason is
``gradient``: the solver's SolutionResult name, or ``budget``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgram,
    SnoptSolver,
    SolverOptions,
)

from drake_jump.fast.gradient import GradientEvaluator
from drake_jump.ocp.backends.base import Backend, ReplayRecord, RunContext, final_entry, whole
from drake_jump.ocp.engines import make_evaluator
from drake_jump.ocp.state import Phase
from drake_jump.util.checks import number
from drake_jump.util.errors import InputError

SOLVERS = ("snopt", "ipopt", "lbfgs")
"""The solvers of the gradient back end (module docstring)."""
CONVERGED = ("kSolutionFound",)
FTOL = 1e-13
"""L-BFGS-B's relative change of the cost to stop at (1e-13 of 1400 mm: 0.1 nm)."""
BUDGET = "budget"


@dataclass(frozen=True)
class GradientSettings:
    """The gradient back end's solver and tolerances."""

    solver: str = "lbfgs"
    """One of :data:`SOLVERS`."""
    tol: float = 1e-6
    """Optimality tolerance on the scaled problem (the cost in mm, the variables in units
    of their scales): SNOPT's major optimality tolerance, IPOPT's tol, L-BFGS-B's
    gradient tolerance (L-BFGS-B's gtol)."""
    max_iterations: int = 200
    """The solver's most (major) iterations."""
    rtol: float = 1e-8
    """Relative tolerance of the compiled integrator for the jumps and their gradients:
    tighter than the engine's default (1e-6), whose changes of step sequence put jumps of
    a few micrometres into the apex (benchmarks/bench_gradient.py), the size of the
    improvements a polish looks for."""

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise InputError(f"gradient solver {self.solver!r}: use one of {', '.join(SOLVERS)}")
        if not number(self.tol, "tol") > 0:
            raise InputError(f"tol: must be > 0, got {self.tol}")
        whole(self.max_iterations, "max_iterations", 1)
        if not 0 < number(self.rtol, "rtol") < 1e-2:
            raise InputError(f"rtol: must lie in (0, 0.01), got {self.rtol}")


@dataclass
class GradientRecord(ReplayRecord):
    """The gradient phase of a run (:class:`ReplayRecord`): ``RunState.gradient``, with
    each evaluated point's gradient (m per unit of each variable)."""

    gradients: dict[bytes, list[float]] = field(default_factory=dict)


class _BudgetSpent(Exception):
    """Raised inside the cost when the next evaluation would exceed the budget."""


def _gradient_evaluator(problem, rtol: float):
    """The problem's gradient evaluator; an InputError naming what is missing when its
    engine has no sensitivities."""
    if problem.engine != "compiled":
        raise InputError(
            f"the gradient back end needs the compiled engine (its sensitivities): "
            f"engine {problem.engine} has none; use --engine compiled or another optimizer"
        )
    return GradientEvaluator(make_evaluator(problem.model, "compiled", rtol=rtol, atol=rtol * 1e-2))


class GradientBackend(Backend):
    """The gradient back end (module docstring)."""

    phase = Phase.GRADIENT
    settings_field = "gradient"
    settings_type = GradientSettings
    record_field = "gradient"
    described_always = False
    replayed = True
    uses_pool = False

    def batch(self, settings: GradientSettings, n_variables: int) -> int:
        return 1

    def follow(self, run: RunContext, spread: np.ndarray) -> None:
        """Start at the run's best point, within the variables' bounds."""
        v = run.problem.variables
        run.state.gradient = GradientRecord.starting(run, run.state.best_x, v.lower, v.upper)

    def run(self, run: RunContext) -> None:
        s, v, gs = run.state, run.problem.variables, run.settings.gradient
        problem = run.problem
        evaluator = _gradient_evaluator(problem, gs.rtol)
        if s.gradient is None:
            s.gradient = GradientRecord.starting(run, v.initial, v.lower, v.upper)
        record = s.gradient
        recorded, history_until = record.rewind(s)
        cache, gradients, counted = record.cache, record.gradients, set()
        scale = v.scale
        lower, upper = record.lower, record.upper
        budget = run.settings.max_evaluations

        def evaluate(x: np.ndarray) -> tuple[float, np.ndarray]:
            key = x.tobytes()
            if key not in cache:
                if s.evaluations + 1 > budget:
                    raise _BudgetSpent
                found = evaluator(v, x, problem.initial_state, problem.objective)
                cache[key] = float(found.value)
                gradients[key] = [float(g) for g in found.gradient]
            if key not in counted:
                counted.add(key)
                run.note(x, cache[key])
                if s.evaluations > history_until:
                    norm = float(np.linalg.norm(np.asarray(gradients[key]) * scale))
                    run.record_history(
                        {"generation_best_apex_m": s.best_apex_m, "gradient_norm_m": norm}
                    )
                    if len(cache) > recorded:
                        run.save()
                    run.notify()
            return cache[key], np.asarray(gradients[key])

        raised: list[BaseException] = []

        def objective(u):
            if raised:  # a solver swallows exceptions: stop at once, re-raise after Solve
                raise raised[0]
            try:
                return _objective(u)
            except BaseException as err:
                raised.append(err)
                raise

        def _objective(u):
            is_autodiff = u.dtype == object
            values = ExtractValue(u).ravel() if is_autodiff else np.asarray(u, float)
            x = np.clip(values * scale, lower, upper)
            f, g = evaluate(x)
            if not (np.isfinite(f) and np.all(np.isfinite(g))):
                f, g = 0.0, np.zeros(x.size)  # a failed jump: worse than any (cost 0)
            cost_mm = -1000.0 * f
            if not is_autodiff:
                return cost_mm
            return AutoDiffXd(cost_mm, (-1000.0 * g * scale) @ ExtractGradient(u))

        start = np.asarray(record.start) / scale
        if gs.solver == "lbfgs":
            from scipy.optimize import minimize

            def cost_and_gradient(u: np.ndarray) -> tuple[float, np.ndarray]:
                x = np.clip(u * scale, lower, upper)
                f, g = evaluate(x)
                if not (np.isfinite(f) and np.all(np.isfinite(g))):
                    return 0.0, np.zeros(x.size)
                return -1000.0 * f, -1000.0 * g * scale

            try:
                found = minimize(
                    cost_and_gradient,
                    start,
                    jac=True,
                    method="L-BFGS-B",
                    bounds=list(zip(lower / scale, upper / scale, strict=True)),
                    # ftol: the apex is about 1400 mm and the gains a polish looks for
                    # micrometres (relative 1e-9, L-BFGS-B's default ftol 2e-9)
                    options={
                        "maxiter": int(gs.max_iterations),
                        "gtol": float(gs.tol),
                        "ftol": FTOL,
                    },
                )
                reason = "kSolutionFound" if found.success else f"L-BFGS-B: {found.message}"
            except _BudgetSpent:
                reason = BUDGET
        else:
            prog = MathematicalProgram()
            u = prog.NewContinuousVariables(len(v.names), "u")
            prog.AddBoundingBoxConstraint(lower / scale, upper / scale, u)
            prog.AddCost(objective, u, description="negative apex height (mm)")
            solver, options = self._solver(gs)
            result = solver.Solve(prog, start, options)
            if raised and not isinstance(raised[0], _BudgetSpent):
                raise raised[0]
            reason = BUDGET if raised else result.get_solution_result().name
        s.stop_reason["gradient"] = reason
        final_entry(run)

    @staticmethod
    def _solver(gs: GradientSettings):
        options = SolverOptions()
        if gs.solver == "snopt":
            sid = SnoptSolver.id()
            options.SetOption(sid, "Major optimality tolerance", float(gs.tol))
            options.SetOption(sid, "Major iterations limit", int(gs.max_iterations))
            return SnoptSolver(), options
        if gs.solver == "ipopt":
            sid = IpoptSolver.id()
            for name, value in (
                ("print_level", 0),
                ("tol", float(gs.tol)),
                ("max_iter", int(gs.max_iterations)),
                ("hessian_approximation", "limited-memory"),
                ("bound_push", 1e-10),
                ("bound_frac", 1e-10),
                ("mu_init", 1e-6),
            ):
                options.SetOption(sid, name, value)
            return IpoptSolver(), options
        raise AssertionError(gs.solver)  # lbfgs is scipy's, not a MathematicalProgram solver

    def status(self, stop_reason: dict[str, Any]) -> str | None:
        reason = stop_reason.get("gradient")
        if reason == BUDGET or reason == "kIterationLimit":
            return "budget"
        if reason is not None and reason not in CONVERGED:
            return "failed"  # the solver gave up; the best point found so far is still reported
        return None


BACKEND = GradientBackend()
