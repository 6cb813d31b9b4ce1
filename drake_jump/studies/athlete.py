"""The model fitted to an athlete: scaled by size, then a few properties fitted so that
the model's jump matches the athlete's measured jump (``drake-jump fit``).

1. **Measure** the trial (C3D or CSV): body weight, the kind of jump (squat or
   countermovement, detected or given) and its metrics
   (:func:`~drake_jump.analysis.cmj_metrics.countermovement_metrics`).
2. **Scale** the reference set to the subject's body mass (from the trial unless given)
   and height (:func:`~drake_jump.model.scaling.scale_parameters`).
3. **Fit** the factors of a property set (:data:`PROPERTY_SETS`) with
   :func:`~drake_jump.ocp.fit.fit_properties` so that the model's jump of the trial's kind
   matches the targets (:data:`TARGETS`: the jump height by impulse-momentum, and where
   asked the time to take-off and the peak propulsive force), each predicted by the
   force-plate method on the model's own GRF
   (:func:`~drake_jump.analysis.cmj_metrics.simulated_phases`), so that the method's small
   biases cancel between measured and predicted.

The model's jump is, by ``control``:

- ``optimised`` (default): the stimulation re-optimised for each candidate set, a
  squat jump's switch times or a countermovement's eight variables, by CMA-ES from the
  family's default start with the fast settings of the studies (160 jumps, population 8,
  seed 0): the athlete's jump is taken to be their best, as the model's is;
- ``fixed``: one control for every candidate: the published run A's switch times (squat
  jump) or the countermovement family's default optimum (countermovement jump). Much
  faster (one simulation per candidate) and smooth in the factors; the right choice when
  the athlete's technique is held fixed, and the one the tests use.

Property sets (factors on the scaled set's values, bounds 0.5-2):

- ``fmax``: one factor on every MTC's F_max (the athlete's strength relative to size);
- ``joints``: one F_max factor per joint's extensors (ankle SOL, GAS; knee VAS, RF;
  hip GLU, HAM): needs three targets to be determined;
- ``knee``: one factor on the knee extensors' F_max (VAS, RF);
- ``fmax+se``: the global F_max factor and one factor on every SE's strain at F_max
  (its compliance): two targets (e.g. height and peak force).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drake_jump.analysis.cmj_metrics import (
    CountermovementMetrics,
    countermovement_metrics,
    simulated_phases,
)
from drake_jump.analysis.forceplate import analyse_trial, read_trial
from drake_jump.control.countermovement import CountermovementVariables
from drake_jump.control.switch_time import RUN_A_SWITCH_TIMES, SwitchTimeVariables
from drake_jump.model.params import MUSCLE_NAMES, ModelParameters
from drake_jump.model.scaling import REFERENCE_HEIGHT_M, ScaledSet, Subject, scale_parameters
from drake_jump.ocp.fit import FitProperty, FitResult, FitTarget, fit_properties
from drake_jump.ocp.optimizer import optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.sim.model import Model, load_countermovement_model
from drake_jump.sim.simulation import simulate
from drake_jump.studies.schema import optimizer_settings
from drake_jump.util.errors import InputError


def _fmax(*muscles: str) -> tuple[str, ...]:
    return tuple(f"muscles.{m}.max_isometric_force" for m in muscles)


PROPERTY_SETS: dict[str, tuple[FitProperty, ...]] = {
    "fmax": (FitProperty("fmax", _fmax(*MUSCLE_NAMES)),),
    "knee": (FitProperty("knee_fmax", _fmax("VAS", "RF")),),
    "joints": (
        FitProperty("ankle_fmax", _fmax("SOL", "GAS")),
        FitProperty("knee_fmax", _fmax("VAS", "RF")),
        FitProperty("hip_fmax", _fmax("GLU", "HAM")),
    ),
    "fmax+se": (
        FitProperty("fmax", _fmax(*MUSCLE_NAMES)),
        FitProperty(
            "se_compliance", tuple(f"muscles.{m}.tendon_strain_at_max_force" for m in MUSCLE_NAMES)
        ),
    ),
}
"""The property sets of ``drake-jump fit --properties`` (module docstring)."""

TARGETS: dict[str, str] = {
    "height": "jump_height_impulse_m",
    "time_to_takeoff": "time_to_takeoff_s",
    "peak_force": "peak_propulsive_force_n",
}
"""Target names of ``--match`` and the metric of each."""

CONTROLS = ("optimised", "fixed")
FAST_SETTINGS = {"max_evaluations": 160, "popsize": 8, "seed": 0}
"""The optimiser's settings for ``optimised`` (the studies' fast mode)."""


@dataclass(frozen=True)
class AthleteFit:
    """A fitted subject: the scaled set, the fit, the measured and the fitted jump."""

    scaled: ScaledSet
    fit: FitResult
    measured: CountermovementMetrics
    subject: Subject
    control: str

    def fitted_set(self, name: str = "subject") -> ScaledSet:
        """The scaled set with the fitted factors (for :func:`write_scaled`)."""
        data = self.fit.parameters.to_dict()
        factors = ", ".join(f"{k} x{v:.4f}" for k, v in self.fit.factors.items())
        data["name"] = name
        data["description"] = (
            f"{self.scaled.data.get('description', '')} Fitted to a measured "
            f"{self.measured.kind} ({self.control} control): {factors}."
        ).strip()
        return dataclasses.replace(self.scaled, data=data)


def targets_of(
    measured: CountermovementMetrics,
    match: Sequence[str],
    weights: Mapping[str, float] | None = None,
) -> tuple[FitTarget, ...]:
    """The fit's targets: the measured value of each name of ``match`` (:data:`TARGETS`)."""
    out = []
    for name in match:
        if name not in TARGETS:
            raise InputError(f"fit target {name!r}: choose from {', '.join(TARGETS)}")
        value = getattr(measured, TARGETS[name])
        if value is None or not math.isfinite(value):
            raise InputError(f"fit target {name}: the trial has no {TARGETS[name]}")
        out.append(FitTarget(TARGETS[name], float(value), (weights or {}).get(name, 1.0)))
    return tuple(out)


def jump_predictor(
    kind: str,
    control: str = "optimised",
    settings: Mapping[str, Any] | None = None,
    switch_times: Sequence[float] | None = None,
) -> Callable[[ModelParameters], dict[str, float]]:
    """``predict(parameters)``: the phase metrics (:class:`CountermovementMetrics` as a
    dict of numbers) of the model's jump of ``kind`` ("sj" or "cmj") under ``control``
    (module docstring)."""
    if control not in CONTROLS:
        raise InputError(f"control: choose from {', '.join(CONTROLS)}, got {control!r}")
    chosen = optimizer_settings({**FAST_SETTINGS, **(settings or {})}, "fit optimiser")

    def predict(parameters: ModelParameters) -> dict[str, float]:
        if kind == "cmj":
            model = load_countermovement_model(parameters)
            variables = CountermovementVariables.create()
        else:
            model = Model(parameters)
            variables = SwitchTimeVariables.create()
        if control == "fixed" and kind == "sj":
            result = simulate(model, list(switch_times or RUN_A_SWITCH_TIMES))
        else:
            problem = OptimalControlProblem.create(model, variables)
            if control == "fixed":
                best = problem.control(problem.variables.initial)
            else:
                best = optimize(problem, chosen, workers=1).control
            result = simulate(problem.model, best, initial_state=problem.initial_state)
        metrics = simulated_phases(result)
        return {k: v for k, v in metrics.to_dict().items() if isinstance(v, float)}

    return predict


def fit_athlete(
    trial: str | Path,
    reference: ModelParameters,
    *,
    body_mass: float | None = None,
    height: float = REFERENCE_HEIGHT_M,
    kind: str | None = None,
    properties: str | Sequence[FitProperty] = "fmax",
    match: Sequence[str] = ("height",),
    control: str = "optimised",
    scaled_parameters: Callable[[ScaledSet], ModelParameters],
    settings: Mapping[str, Any] | None = None,
    max_evaluations: int = 30,
) -> AthleteFit:
    """Measure ``trial``, scale ``reference`` to the subject and fit ``properties`` (a
    name of :data:`PROPERTY_SETS` or FitProperty objects) to the targets ``match``
    (module docstring). ``scaled_parameters`` turns the ScaledSet into a loadable set
    (it needs its SDF on disk: the caller writes it where it likes)."""
    analysis = analyse_trial(read_trial(trial), body_mass)
    measured = countermovement_metrics(analysis, kind)
    subject = Subject(body_mass=measured.body_mass_kg, height=height)
    scaled = scale_parameters(reference, subject)
    parameters = scaled_parameters(scaled)
    if isinstance(properties, str):
        if properties not in PROPERTY_SETS:
            raise InputError(
                f"fit properties {properties!r}: choose from {', '.join(PROPERTY_SETS)}"
            )
        properties = PROPERTY_SETS[properties]
    targets = targets_of(measured, match)
    predict = jump_predictor(measured.kind, control, settings)
    fit = fit_properties(parameters, properties, predict, targets, max_evaluations=max_evaluations)
    return AthleteFit(scaled, fit, measured, subject, control)
