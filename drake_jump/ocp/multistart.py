"""Local optima of a problem mapped by the gradient from many starts.

``multistart(problem, starts)`` runs the gradient back end's local solver (L-BFGS-B on
the jump's own gradient, :mod:`drake_jump.fast.gradient`) from the problem's initial
values and from ``starts - 1`` space-filling points (a Latin hypercube, seeded) of a box
of ``radius`` scales around them, within the bounds; merges the ends that are one
optimum (every variable within :data:`SAME_OPTIMUM_S`, or one switch order and apexes
within :data:`SAME_APEX_M`), leaves out the searches whose every jump failed, and lists
each optimum with its apex, its switch order, the norm of its projected gradient (per
unit of each variable's scale: how stationary it is) and how many starts ended there,
best first.

>>> for o in multistart(OptimalControlProblem.create(load_model("revised")), 8):
...     print(o.apex_height_m, o.switch_order, o.gradient_norm_m)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from drake_jump.fast.gradient import GradientEvaluator
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.backends.gradient import FTOL, GradientSettings
from drake_jump.ocp.engines import make_evaluator
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.util.errors import InputError
from drake_jump.util.tables import Column, Table

SAME_OPTIMUM_S = 1e-3
"""s (or level units): two ends of local searches whose every variable lies this close
are one optimum."""
MAX_RHS_EVALUATIONS = 200_000
"""The most right-hand-side evaluations of one of its jumps (about 0.25 s): a start far
from the optimum may be too stiff for the explicit integrator (1-2 million evaluations,
seconds a jump); such a jump counts as failed."""
SAME_APEX_M = 1e-6
"""m: ends with one switch order whose apexes lie this close are one optimum too (along
a flat direction, RF's switch, two ends of one optimum may lie apart)."""
DEFAULT_RADIUS = 2.0
"""Half-width of the box of starts around the initial values, in scales per variable."""


@dataclass(frozen=True)
class LocalOptimum:
    """One local optimum of a problem."""

    apex_height_m: float
    """The objective (m) at the optimum (the best of the starts that ended there)."""
    decision_vector: np.ndarray
    switch_order: tuple[str, ...]
    """The MTCs by their switch-on time (first first)."""
    gradient_norm_m: float
    """m: the norm of the projected gradient times each variable's scale (a component
    pointing out of a bound it sits on counts zero)."""
    starts: int
    """How many starts ended here."""
    evaluations: int
    """Jumps with gradients the local searches that ended here took."""


def projected_norm(gradient: np.ndarray, x: np.ndarray, problem: OptimalControlProblem) -> float:
    """The norm of the gradient of the objective (maximised) times each variable's scale,
    without the components that point out of a bound ``x`` lies on."""
    v = problem.variables
    g = np.asarray(gradient, float) * v.scale
    blocked = ((x >= v.upper) & (g > 0)) | ((x <= v.lower) & (g < 0))
    return float(np.linalg.norm(np.where(blocked, 0.0, g)))


def space_filling_starts(
    problem: OptimalControlProblem, starts: int, seed: int = 0, radius: float = DEFAULT_RADIUS
) -> np.ndarray:
    """``starts`` decision vectors: the initial values, then a Latin hypercube of a box of
    ``radius`` scales around them, within the bounds."""
    v = problem.variables
    lower = np.maximum(v.lower, v.initial - radius * v.scale)
    upper = np.minimum(v.upper, v.initial + radius * v.scale)
    points = [np.asarray(v.initial, float)]
    if starts > 1:
        unit = qmc.LatinHypercube(d=len(v.names), seed=seed).random(starts - 1)
        points += list(qmc.scale(unit, lower, upper))
    return np.array(points)


def multistart(
    problem: OptimalControlProblem,
    starts: int,
    settings: GradientSettings | None = None,
    seed: int = 0,
    radius: float = DEFAULT_RADIUS,
    on_start: Callable[[int, float], None] | None = None,
) -> list[LocalOptimum]:
    """The local optima found from ``starts`` starts (module docstring), best first;
    ``on_start(i, apex)`` is called as each local search ends."""
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError(f"starts: must be a whole number >= 1, got {starts!r}")
    if problem.engine != "compiled":
        raise InputError(f"multistart needs the compiled engine's gradient, not {problem.engine}")
    gs = settings or GradientSettings()
    evaluator = GradientEvaluator(
        make_evaluator(
            problem.model,
            "compiled",
            rtol=gs.rtol,
            atol=gs.rtol * 1e-2,
            max_evaluations=MAX_RHS_EVALUATIONS,
        )
    )
    v = problem.variables
    scale = v.scale
    bounds = list(zip(v.lower / scale, v.upper / scale, strict=True))
    ends: list[tuple[np.ndarray, float, np.ndarray, int]] = []
    for i, start in enumerate(space_filling_starts(problem, starts, seed, radius)):
        seen: dict[bytes, tuple[float, np.ndarray]] = {}

        def cost(u: np.ndarray, seen=seen) -> tuple[float, np.ndarray]:
            x = np.clip(u * scale, v.lower, v.upper)
            found = evaluator(v, x, problem.initial_state, problem.objective)
            ok = np.isfinite(found.value) and np.all(np.isfinite(found.gradient))
            value = found.value if ok else 0.0  # a failed jump: worse than any
            gradient = found.gradient if ok else np.zeros(x.size)
            seen[x.tobytes()] = (value, gradient)
            return -1000.0 * value, -1000.0 * gradient * scale

        minimize(
            cost,
            start / scale,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": gs.max_iterations, "gtol": gs.tol, "ftol": FTOL},
        )
        key = max(seen, key=lambda k: seen[k][0])  # the best point it evaluated
        x = np.frombuffer(key, dtype=float).copy()
        value, gradient = seen[key]
        ends.append((x, value, gradient, len(seen)))
        if on_start is not None:
            on_start(i, value)
    optima: list[LocalOptimum] = []
    for x, value, gradient, n in sorted(ends, key=lambda e: -e[1]):
        if value == 0.0:
            continue  # every jump of the search failed (too stiff): no optimum
        times = v.control(x).switch_on_times
        order = tuple(name for _, name in sorted(zip(times, MUSCLE_NAMES, strict=True)))
        for k, o in enumerate(optima):
            same_place = np.max(np.abs(o.decision_vector - x)) <= SAME_OPTIMUM_S
            same_height = o.switch_order == order and o.apex_height_m - value <= SAME_APEX_M
            if same_place or same_height:
                optima[k] = LocalOptimum(
                    o.apex_height_m,
                    o.decision_vector,
                    o.switch_order,
                    o.gradient_norm_m,
                    o.starts + 1,
                    o.evaluations + n,
                )
                break
        else:
            norm = projected_norm(gradient, x, problem)
            optima.append(LocalOptimum(value, x, order, norm, 1, n))
    return optima


def optima_table(optima: list[LocalOptimum], best: float | None = None) -> Table:
    """The optima as a table: apex, below the best (mm), switch order, gradient norm,
    starts, evaluations."""
    top = optima[0].apex_height_m if best is None and optima else best
    return Table(
        "optima",
        "Local optima found by the gradient from space-filling starts, best first.",
        (
            Column("apex", "m", ".5f", key="apex_height_m"),
            Column("below the best", "mm", ".3f", key="below_best_mm"),
            Column("switch order", key="switch_order"),
            Column("gradient norm", "m", ".1e", key="gradient_norm_m"),
            Column("starts", key="starts"),
            Column("jumps", key="evaluations"),
        ),
        tuple(
            (
                o.apex_height_m,
                1000.0 * (top - o.apex_height_m),
                " -> ".join(o.switch_order),
                o.gradient_norm_m,
                o.starts,
                o.evaluations,
            )
            for o in optima
        ),
    )


__all__ = [
    "LocalOptimum",
    "multistart",
    "optima_table",
    "projected_norm",
    "space_filling_starts",
]
