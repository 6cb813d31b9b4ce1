"""Fitting model properties to target quantities: a small least-squares calibration.

>>> props = [FitProperty("knee_fmax", ("muscles.VAS.max_isometric_force",
...                                    "muscles.RF.max_isometric_force"), (0.5, 2.0))]
>>> targets = [FitTarget("jump_height_m", 0.32)]
>>> fit = fit_properties(parameters, props, predict, targets)
>>> fit.factors, fit.residuals, fit.parameters

A **property** is one factor that multiplies the values at one or more dotted parameter
paths (those of ``scale:PATH=FACTOR``, :mod:`drake_jump.model.parameter_paths`: e.g.
``muscles.VAS.max_isometric_force``, ``muscles.SOL.se_strain_at_fmax``), within its
bounds. ``predict`` maps a parameter set to the predicted quantities ``{name: value}``
(a simulation with a fixed control, an optimisation, a per-MTC work table, ...); a
**target** is a quantity's value with its weight. The residual of target i is
``weight_i (predicted_i - value_i) / scale_i`` (scale: ``|value_i|`` unless given, so
relative), minimised by :func:`scipy.optimize.least_squares` (trust-region reflective,
within the bounds; forward differences of relative step ``diff_step`` on the factors).
Each parameter set is predicted once (cached), so the Jacobian at the solution costs
nothing more.

The result reports the fitted factors and parameter set, each target's prediction and
relative residual, and two sensitivities from the last Jacobian: the **elasticities**
d ln(predicted) / d ln(factor) (per cent change of a quantity per per cent of a
factor) and the **target sensitivity** d ln(factor) / d ln(target) (how a 1 % error in
a measured target moves each fitted factor; the pseudo-inverse of the elasticities).

It is generic so that a calibration (e.g. F_max and l_CE,opt of chosen MTCs so that the
per-MTC work of the re-optimised jump matches target values) reuses it with its own
``predict`` and targets.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from drake_jump.model.manipulations import ScaleParameter
from drake_jump.model.params import ModelParameters
from drake_jump.util.errors import InputError


@dataclass(frozen=True)
class FitProperty:
    """One fitted factor on the values at ``paths`` (dotted parameter paths)."""

    name: str
    paths: tuple[str, ...]
    bounds: tuple[float, float] = (0.5, 2.0)
    """Lowest and highest factor."""
    initial: float = 1.0

    def __post_init__(self) -> None:
        low, high = self.bounds
        if not (0 < low < high < math.inf):
            raise InputError(
                f"fit property {self.name}: bounds must be 0 < low < high, got {self.bounds}"
            )
        if not low <= self.initial <= high:
            raise InputError(
                f"fit property {self.name}: initial factor {self.initial:g} outside its bounds "
                f"{low:g}-{high:g}"
            )
        if not self.paths:
            raise InputError(f"fit property {self.name}: no parameter paths")

    def apply(self, parameters: ModelParameters, factor: float) -> ModelParameters:
        """The set with every value at this property's paths times ``factor``."""
        for path in self.paths:
            parameters = ScaleParameter(path=tuple(path.split(".")), factor=float(factor)).apply(
                parameters
            )
        return parameters


@dataclass(frozen=True)
class FitTarget:
    """A target value of a predicted quantity."""

    name: str
    value: float
    weight: float = 1.0
    scale: float | None = None
    """The residual's unit (default ``|value|``: relative residuals)."""

    def __post_init__(self) -> None:
        if not math.isfinite(self.value):
            raise InputError(f"fit target {self.name}: must be a finite number, got {self.value}")
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise InputError(f"fit target {self.name}: weight must be > 0, got {self.weight}")
        if self.unit == 0:
            raise InputError(f"fit target {self.name}: a target of 0 needs a scale")

    @property
    def unit(self) -> float:
        return abs(self.value) if self.scale is None else float(self.scale)


@dataclass(frozen=True)
class FitResult:
    """The fitted factors and set, predictions, residuals and sensitivities."""

    properties: tuple[FitProperty, ...]
    targets: tuple[FitTarget, ...]
    factors: dict[str, float]
    parameters: ModelParameters
    predictions: dict[str, float]
    residuals: dict[str, float]
    """(predicted - target) / scale per target (relative unless a scale is given)."""
    elasticities: dict[str, dict[str, float]]
    """target -> property -> d ln(predicted) / d ln(factor) at the fit."""
    target_sensitivity: dict[str, dict[str, float]]
    """property -> target -> d ln(factor) / d ln(target)."""
    evaluations: int
    success: bool
    message: str
    history: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "properties": [
                {"name": p.name, "paths": list(p.paths), "bounds": list(p.bounds)}
                for p in self.properties
            ],
            "targets": [
                {"name": t.name, "value": t.value, "weight": t.weight, "scale": t.unit}
                for t in self.targets
            ],
            "factors": self.factors,
            "predictions": self.predictions,
            "residuals": self.residuals,
            "elasticities": self.elasticities,
            "target_sensitivity": self.target_sensitivity,
            "evaluations": self.evaluations,
            "success": self.success,
            "message": self.message,
            "history": self.history,
        }


def apply_factors(
    parameters: ModelParameters, properties: Sequence[FitProperty], factors: Sequence[float]
) -> ModelParameters:
    """The set with each property's factor applied."""
    for prop, factor in zip(properties, factors, strict=True):
        parameters = prop.apply(parameters, factor)
    return parameters


def fit_properties(
    parameters: ModelParameters,
    properties: Sequence[FitProperty],
    predict: Callable[[ModelParameters], Mapping[str, float]],
    targets: Sequence[FitTarget],
    *,
    diff_step: float = 0.01,
    xtol: float = 1e-3,
    max_evaluations: int = 40,
) -> FitResult:
    """Fit the factors of ``properties`` so that ``predict(set)`` matches ``targets`` in
    the least-squares sense (the module docstring gives the method). ``xtol``: relative
    change of the factors that ends the fit (1e-3: 0.1 %); ``max_evaluations``: budget of
    predictions. Errors of ``predict`` propagate."""
    properties, targets = tuple(properties), tuple(targets)
    if not properties or not targets:
        raise InputError("a fit needs at least one property and one target")
    names = [p.name for p in properties]
    if len(set(names)) != len(names):
        raise InputError(f"fit properties: names must differ, got {names}")
    cache: dict[tuple[float, ...], dict[str, float]] = {}
    history: list[dict[str, Any]] = []

    def predicted(x: np.ndarray) -> dict[str, float]:
        key = tuple(float(v) for v in x)
        if key not in cache:
            out = dict(predict(apply_factors(parameters, properties, key)))
            missing = [t.name for t in targets if t.name not in out]
            if missing:
                raise InputError(f"fit: the prediction has no {', '.join(missing)}")
            cache[key] = {t.name: float(out[t.name]) for t in targets}
            history.append({"factors": dict(zip(names, key, strict=True)), **cache[key]})
        return cache[key]

    def residuals(x: np.ndarray) -> np.ndarray:
        p = predicted(x)
        return np.array([t.weight * (p[t.name] - t.value) / t.unit for t in targets])

    x0 = np.array([p.initial for p in properties])
    low = np.array([p.bounds[0] for p in properties])
    high = np.array([p.bounds[1] for p in properties])
    solution = least_squares(
        residuals,
        x0,
        bounds=(low, high),
        method="trf",
        diff_step=diff_step,
        x_scale=x0,
        xtol=xtol,
        ftol=1e-6,
        gtol=1e-8,
        max_nfev=max_evaluations,
    )
    x = solution.x
    p = predicted(x)
    # the Jacobian of the predictions, from the one of the residuals
    jac = np.asarray(solution.jac, dtype=float)
    elastic = np.zeros((len(targets), len(properties)))
    for i, t in enumerate(targets):
        for j in range(len(properties)):
            d_pred = jac[i, j] * t.unit / t.weight  # d predicted / d factor
            elastic[i, j] = d_pred * x[j] / p[t.name] if p[t.name] else math.nan
    # d ln factor / d ln target: the weighted least-squares solution's linear response
    w = np.array([t.weight * (abs(t.value) / t.unit) for t in targets])
    weighted = elastic * w[:, None]
    try:
        inverse = np.linalg.pinv(weighted) * w[None, :]
    except np.linalg.LinAlgError:
        inverse = np.full((len(properties), len(targets)), math.nan)
    return FitResult(
        properties=properties,
        targets=targets,
        factors={n: float(v) for n, v in zip(names, x, strict=True)},
        parameters=apply_factors(parameters, properties, x),
        predictions=p,
        residuals={t.name: (p[t.name] - t.value) / t.unit for t in targets},
        elasticities={
            t.name: {n: float(elastic[i, j]) for j, n in enumerate(names)}
            for i, t in enumerate(targets)
        },
        target_sensitivity={
            n: {t.name: float(inverse[j, i]) for i, t in enumerate(targets)}
            for j, n in enumerate(names)
        },
        evaluations=len(cache),
        success=bool(solution.success),
        message=str(solution.message),
        history=history,
    )
