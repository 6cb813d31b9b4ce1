"""IPOPT through Drake's MathematicalProgram and IpoptSolver (interior point,
limited-memory quasi-Newton), with the gradient of the apex by finite differences on the
problem's engine: central differences of a step of ``fd_step`` scales per variable
(one-sided at a bound), each gradient's points evaluated in parallel.

Its checkpoint record is an :class:`IpoptRecord` of every finished evaluation (IPOPT is
deterministic and is replayed from it on resume); its stop reasons are ``ipopt`` (the
name of Drake's SolutionResult) and ``budget`` (the next gradient would exceed it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import IpoptSolver, MathematicalProgram, SolverOptions

from drake_jump.ocp.backends.base import (
    Backend,
    ReplayRecord,
    RunContext,
    cost,
    final_entry,
    whole,
)
from drake_jump.ocp.state import Phase
from drake_jump.util.checks import number
from drake_jump.util.errors import InputError

IPOPT_CONVERGED = "kSolutionFound"
IPOPT_BUDGET = "kIterationLimit"


@dataclass(frozen=True)
class IpoptSettings:
    """Drake IpoptSolver settings and the finite differences of its gradients."""

    fd_step: float = 0.01
    """Step of the finite differences, in units of each variable's ``scale`` (the
    default scales: 0.05 ms of a switch time, 0.001 of a level)."""
    tol: float = 1e-3
    """IPOPT's convergence tolerance (its ``tol``) on the scaled problem (the cost in mm,
    the variables in units of their scales): the finite differences are accurate to
    about 0.01 mm per scale (benchmarks/bench_free.py), so a tighter one only spends
    jumps on noise."""
    max_iterations: int = 200
    """IPOPT's ``max_iter``."""
    mu_init: float = 1e-6
    """IPOPT's initial barrier parameter: small, since a warm start lies on its bounds
    and the apex changes by only millimetres per unit of a level."""

    def __post_init__(self) -> None:
        for name in ("fd_step", "tol", "mu_init"):
            if not (number(getattr(self, name), name) > 0):
                raise InputError(f"{name}: must be > 0, got {getattr(self, name)}")
        whole(self.max_iterations, "max_iterations", 1)


@dataclass
class IpoptRecord(ReplayRecord):
    """The IPOPT phase of a run (:class:`ReplayRecord`): ``RunState.ipopt``."""


class _BudgetSpent(Exception):
    """Raised inside IPOPT's cost when the next evaluations would exceed the budget."""


class IpoptBackend(Backend):
    """IPOPT (module docstring)."""

    phase = Phase.IPOPT
    settings_field = "ipopt"
    settings_type = IpoptSettings
    record_field = "ipopt"
    described_always = False
    replayed = True

    def batch(self, settings: IpoptSettings, n_variables: int) -> int:
        return 2 * n_variables + 1

    def run(self, run: RunContext) -> None:
        s, v, ip = run.state, run.problem.variables, run.settings.ipopt
        if s.ipopt is None:
            s.ipopt = IpoptRecord.starting(run, v.initial, v.lower, v.upper)
        record = s.ipopt
        evaluate = run.pool()
        # resume: IPOPT is deterministic and replayed; recorded points are not re-simulated
        recorded, history_until = record.rewind(s)
        cache, counted = record.cache, set()
        scale = v.scale
        lower, upper = record.lower, record.upper
        steps = ip.fd_step * scale
        budget = run.settings.max_evaluations

        def objectives(points: list[np.ndarray]) -> list[float]:
            """The objective of each point; new ones evaluated together (in parallel)."""
            keys = [p.tobytes() for p in points]
            new = {k: p for k, p in zip(keys, points, strict=True) if k not in cache}
            fresh = {k for k in keys if k not in counted}
            if s.evaluations + len(fresh) > budget:
                raise _BudgetSpent
            if new:
                outcomes = evaluate(np.array(list(new.values())))
                for k, outcome in zip(new, outcomes, strict=True):
                    cache[k] = run.score(outcome)
            for k, p in zip(keys, points, strict=True):
                if k not in counted:
                    counted.add(k)
                    run.note(p, cache[k])
            return [cache[k] for k in keys]

        def checkpoint() -> None:
            if s.evaluations > history_until:
                run.record_history({"generation_best_apex_m": s.best_apex_m})
                if len(cache) > recorded:
                    run.save()
                run.notify()

        def objective(u):
            is_autodiff = u.dtype == object
            values = ExtractValue(u).ravel() if is_autodiff else np.asarray(u, float)
            x = np.clip(values * scale, lower, upper)
            if not is_autodiff:
                return cost(objectives([x])[0])
            points, plan = [x], []
            for i in range(x.size):
                e = np.zeros(x.size)
                e[i] = steps[i]
                forward = bool(x[i] + steps[i] <= upper[i])
                backward = bool(x[i] - steps[i] >= lower[i])
                kinds = ("+" if forward else "") + ("-" if backward else "")
                plan.append(kinds)
                points += [x + e] * forward + [x - e] * backward
            f = objectives(points)
            checkpoint()
            grad, j = np.zeros(x.size), 1
            for i, kinds in enumerate(plan):
                if kinds == "+-":
                    grad[i] = (f[j] - f[j + 1]) / (2 * steps[i])
                elif kinds == "+":
                    grad[i] = (f[j] - f[0]) / steps[i]
                elif kinds == "-":
                    grad[i] = (f[0] - f[j]) / steps[i]
                j += len(kinds)
            # the cost is -objective, of the scaled variable u = x / scale
            return AutoDiffXd(cost(f[0]), (-grad * scale) @ ExtractGradient(u))

        prog = MathematicalProgram()
        u = prog.NewContinuousVariables(len(v.names), "u")
        prog.AddBoundingBoxConstraint(lower / scale, upper / scale, u)
        prog.AddCost(objective, u, description="negative apex height (m)")
        options = SolverOptions()
        sid = IpoptSolver.id()
        for name, value in (
            ("print_level", 0),
            ("tol", float(ip.tol)),
            ("max_iter", int(ip.max_iterations)),
            ("hessian_approximation", "limited-memory"),
            ("acceptable_tol", float(10 * ip.tol)),
            ("acceptable_iter", 5),
            # start at the warm start itself (a bang-bang optimum lies on its bounds)
            ("bound_push", 1e-10),
            ("bound_frac", 1e-10),
            # the apex's gradients are mm per unit: a small barrier, the cost in mm
            ("mu_init", float(ip.mu_init)),
            ("obj_scaling_factor", 1000.0),
        ):
            options.SetOption(sid, name, value)
        try:
            result = IpoptSolver().Solve(prog, record.start / scale, options)
            s.stop_reason["ipopt"] = result.get_solution_result().name
        except _BudgetSpent:
            s.stop_reason["budget"] = budget
        final_entry(run)

    def status(self, stop_reason: dict[str, Any]) -> str | None:
        reason = stop_reason.get("ipopt")
        if reason == IPOPT_BUDGET:
            return "budget"
        if reason is not None and reason != IPOPT_CONVERGED:
            return "failed"  # IPOPT gave up; the best point found so far is still reported
        return None


BACKEND = IpoptBackend()
