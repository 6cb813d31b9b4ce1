"""The built-in study ``countermovement``: squat jump versus countermovement jump.

Bobbert & Casius (2005, MSSE 37:440-446) asked whether a countermovement raises jump
height because of active-state development. For each of a series of dSTIM/dt values
(including instantaneous changes):

1. the countermovement jump (CMJ) from upright standing (heel contact on) is
   optimised over its twelve switch times (:mod:`drake_jump.ocp.countermovement`),
   its CM not lower than in the squat posture (the default depth limit);
2. the posture at the lowest CM position of that optimal CMJ becomes the static start
   of the squat jump (SJ), as in the paper (the heel carries its share of the weight
   if the foot is flat there; if no static equilibrium exists there, the parameter
   set's squat posture is used and the report says so);
3. the SJ's six switch times are optimised (:mod:`drake_jump.ocp.optimize`) at the same
   dSTIM/dt;
4. both optimal jumps are re-simulated on the Diagram and compared in the terms of
   the framework of analysis (MODEL.md section 4): the MTC work of the propulsion phase
   (from the lowest CM position to take-off; for the SJ its whole push-off), the
   active state of each MTC at the start of its final shortening, and the efficacy
   (effective energy gained in that phase / the MTC work of that phase).

The report folder (:func:`run_countermovement_study`) holds ``index.md`` (the result
and its explanation), ``summary.json`` and ``summary.csv`` (all numbers), the figures
``height_difference``, ``propulsion_work`` and ``active_state_at_shortening``, one
result file per jump (``results/``, with time series; ``drake-jump report`` reads them)
and per dSTIM/dt a report of :func:`drake_jump.analysis.report.write_report` comparing the two
jumps (stick figures, per-MTC curves of active state, CE velocity, CE force and CE work
against CE length, work and energy tables).

The study-file runner of :mod:`drake_jump.studies.format` (conditions of manipulations with
switch-time control) has no countermovement control; this module is the study's
runner, callable as ``drake-jump countermovement study`` or from Python/a notebook.
Fast mode (``DRAKE_JUMP_FAST=1``, or ``fast=True``): two rates and small optimiser
budgets, for the test suite.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.cli.common import atomic_write_text, to_jsonable
from drake_jump.control.countermovement import (
    CountermovementResult,
    load_countermovement_model,
    lowest_cm,
    simulate_countermovement,
    start_of_shortening,
)
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.model.skeleton import GRAVITY
from drake_jump.ocp.countermovement import (
    DEFAULT_DEPTH_LIMIT,
    CountermovementProblem,
    CountermovementVariables,
    describe_optimization,
    optimize_countermovement,
)
from drake_jump.ocp.optimize import (
    CmaesSettings,
    OptimizationResult,
    OptimizerSettings,
    SwitchTimeProblem,
    optimize,
)
from drake_jump.sim.simulation import Model, SimulationResult, simulate
from drake_jump.util.errors import EquilibriumError, InputError

FAST_ENVIRONMENT_VARIABLE = "DRAKE_JUMP_FAST"
"""Set to 1 for fast mode (small budgets): the test suite and executed notebooks."""
RATES_PER_S: tuple[float, ...] = (math.inf, 10.0, 5.0, 2.5)
"""dSTIM/dt values of the full study, 1/s (inf: instant switches). Our choice: from
instant to the slow rise (0.4 s from 0 to 1) of the lowest rates of Bobbert & Casius."""
FAST_RATES_PER_S: tuple[float, ...] = (math.inf, 5.0)
FULL_BUDGET = 6000
"""Jumps per optimisation in the full study (CMA-ES, population 12)."""
FAST_BUDGET = 16
"""Jumps per optimisation in fast mode: one generation of 8 (plus the initial guess)."""
REPORT_FIGURES: tuple[str, ...] = ("stick", "muscles", "time_series", "work", "energy")
"""Figures of each dSTIM/dt's comparison report (:data:`drake_jump.analysis.report.FIGURES`)."""
FAST_REPORT_FIGURES: tuple[str, ...] = ("muscles", "work")
"""In fast mode only the per-MTC CE curves and the work figure."""
FIGURE_STEMS: tuple[str, ...] = (
    "height_difference",
    "propulsion_work",
    "active_state_at_shortening",
)
N = len(MUSCLE_NAMES)


def fast_mode() -> bool:
    """True when ``DRAKE_JUMP_FAST`` is set to something other than '', '0' or 'false'."""
    return os.environ.get(FAST_ENVIRONMENT_VARIABLE, "").strip().lower() not in ("", "0", "false")


@dataclass(frozen=True)
class CountermovementStudySettings:
    """What the study runs: the model, the rates, the optimisers and where."""

    model: str = "revised"
    """Parameter-set name or YAML path (the heel contact is switched on for both jumps)."""
    rates_per_s: tuple[float, ...] = RATES_PER_S
    """dSTIM/dt values, 1/s (> 0 or inf), used for both the drop and the rise."""
    countermovement_optimizer: OptimizerSettings = field(
        default_factory=lambda: OptimizerSettings(max_evaluations=FULL_BUDGET)
    )
    squat_optimizer: OptimizerSettings = field(
        default_factory=lambda: OptimizerSettings(max_evaluations=FULL_BUDGET)
    )
    workers: int = 1
    """Processes per optimisation (CMA-ES populations are evaluated in parallel)."""
    squat_start: str = "lowest"
    """``lowest``: the SJ starts from the CMJ's lowest posture (Bobbert & Casius 2005);
    ``squat``: from the parameter set's squat posture."""
    warm_start: bool = True
    """Start each rate's optimisations from the previous rate's optima."""
    minimum_cm_height: float | str | None = DEFAULT_DEPTH_LIMIT
    """How low the CMJ's CM may go: m, a posture name (its CM height at rest; default the
    squat posture) or None (:data:`drake_jump.ocp.countermovement.DEFAULT_DEPTH_LIMIT`)."""
    formats: tuple[str, ...] = ("png",)
    """Figure formats (png, svg, pdf)."""
    fast: bool = False

    def __post_init__(self) -> None:
        if not self.rates_per_s:
            raise InputError("rates: give at least one dSTIM/dt value")
        for r in self.rates_per_s:
            if (
                not (isinstance(r, (int, float)) and not isinstance(r, bool))
                or math.isnan(r)
                or r <= 0
            ):
                raise InputError(f"rates: each dSTIM/dt must be > 0 (1/s) or inf, got {r!r}")
        if self.squat_start not in ("lowest", "squat"):
            raise InputError(f"squat start: use lowest or squat, got {self.squat_start!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise InputError(f"workers: must be a whole number >= 1, got {self.workers!r}")

    @classmethod
    def create(
        cls,
        fast: bool | None = None,
        budget: int | None = None,
        popsize: int | None = None,
        seed: int = 0,
        **options: Any,
    ) -> CountermovementStudySettings:
        """Settings of the full study, or with ``fast`` (default: :func:`fast_mode`) the
        fast one; ``budget``/``popsize``/``seed`` set both optimisers."""
        fast = fast_mode() if fast is None else bool(fast)
        budget = budget if budget is not None else (FAST_BUDGET if fast else FULL_BUDGET)
        popsize = popsize if popsize is not None else (8 if fast else CmaesSettings.popsize)
        optimizer = OptimizerSettings(
            seed=seed, max_evaluations=budget, cmaes=CmaesSettings(popsize=popsize)
        )
        options.setdefault("rates_per_s", FAST_RATES_PER_S if fast else RATES_PER_S)
        options["rates_per_s"] = tuple(float(r) for r in options["rates_per_s"])
        return cls(
            countermovement_optimizer=optimizer, squat_optimizer=optimizer, fast=fast, **options
        )

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(
            {
                "model": self.model,
                "rates_per_s": list(self.rates_per_s),
                "countermovement_optimizer": self.countermovement_optimizer.describe()
                | {"max_evaluations": self.countermovement_optimizer.max_evaluations},
                "squat_optimizer": self.squat_optimizer.describe()
                | {"max_evaluations": self.squat_optimizer.max_evaluations},
                "workers": self.workers,
                "squat_start": self.squat_start,
                "warm_start": self.warm_start,
                "minimum_cm_height": self.minimum_cm_height,
                "fast": self.fast,
            }
        )


# ----------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class JumpNumbers:
    """What the comparison needs of one jump (propulsion phase: lowest CM to take-off)."""

    apex_height_m: float
    initial_cm_height_m: float
    lowest_cm_height_m: float
    propulsion_start_s: float
    takeoff_time_s: float
    propulsion_mtc_work_J: dict[str, float]
    propulsion_ce_work_J: dict[str, float]
    negative_mtc_work_J: dict[str, float]
    """MTC work before the lowest CM position (the countermovement), J."""
    effective_energy_gain_J: float
    """Effective energy at take-off minus at the lowest CM position, J."""
    other_energy_at_start_J: float
    """Kinetic energy not in the CM's vertical motion (segment rotation, horizontal and
    relative motion) at the lowest CM position, J: zero for an SJ (it starts at rest), not
    for a CMJ (still moving at its lowest point)."""
    other_energy_at_takeoff_J: float
    """The same at take-off, J (lost for the height)."""
    heel_propulsion_work_J: float
    """Work of the heel contact in the propulsion phase, J."""
    efficacy: float
    """effective_energy_gain_J / total propulsion MTC work."""
    active_state_at_start_of_shortening: dict[str, float]
    start_of_shortening_s: dict[str, float]
    heel_work_J: float
    """Work of the heel contact on the body up to take-off, J (its spring and damper)."""
    lowest_heel_work_J: float
    """Minimum of the cumulative heel work, J: at most this much was stored in the heel's
    spring (and lost in its damper) at some instant; what the spring gives back is
    heel_work_J - lowest_heel_work_J."""
    peak_heel_force_N: float
    energy_balance_residual_J: float

    @property
    def propulsion_work_J(self) -> float:
        return float(sum(self.propulsion_mtc_work_J.values()))

    def to_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["propulsion_work_J"] = self.propulsion_work_J
        return out


def jump_numbers(result: SimulationResult) -> JumpNumbers:
    """:class:`JumpNumbers` of a simulated jump (a CMJ or an SJ)."""
    k, t_low, z_low = lowest_cm(result)
    mass = result.total_mass
    e_eff = mass * GRAVITY * result.cm_position[:, 1] + 0.5 * mass * result.cm_velocity[:, 1] ** 2
    prop = result.mtc_work[-1] - result.mtc_work[k]
    prop_ce = result.ce_work[-1] - result.ce_work[k]
    gain = float(e_eff[-1] - e_eff[k])
    other = result.kinetic_energy - 0.5 * mass * result.cm_velocity[:, 1] ** 2
    start = start_of_shortening(result)

    def keyed(values) -> dict[str, float]:
        return {m: float(v) for m, v in zip(MUSCLE_NAMES, values, strict=True)}

    total = float(prop.sum())
    return JumpNumbers(
        apex_height_m=float(result.summary["apex_height_m"]),
        initial_cm_height_m=float(result.cm_position[0, 1]),
        lowest_cm_height_m=z_low,
        propulsion_start_s=t_low,
        takeoff_time_s=float(result.time[-1]),
        propulsion_mtc_work_J=keyed(prop),
        propulsion_ce_work_J=keyed(prop_ce),
        negative_mtc_work_J=keyed(result.mtc_work[k]),
        effective_energy_gain_J=gain,
        other_energy_at_start_J=float(other[k]),
        other_energy_at_takeoff_J=float(other[-1]),
        heel_propulsion_work_J=(
            float(result.heel_work[-1] - result.heel_work[k])
            if result.heel_work is not None
            else 0.0
        ),
        efficacy=gain / total if total > 0 else 0.0,
        active_state_at_start_of_shortening=keyed(result.active_state[start, np.arange(N)]),
        start_of_shortening_s=keyed(result.time[start]),
        heel_work_J=float(result.heel_work[-1]) if result.heel_work is not None else 0.0,
        lowest_heel_work_J=float(result.heel_work.min()) if result.heel_work is not None else 0.0,
        peak_heel_force_N=(
            float(result.heel_force[:, 1].max()) if result.heel_force is not None else 0.0
        ),
        energy_balance_residual_J=float(result.summary["energy_balance_residual_J"]),
    )


@dataclass
class RateComparison:
    """Both optimal jumps at one dSTIM/dt and how they differ."""

    rate_per_s: float
    countermovement: CountermovementResult
    squat: SimulationResult
    countermovement_optimization: OptimizationResult
    squat_optimization: OptimizationResult
    squat_start: str
    """Where the SJ started (``lowest CM posture of the CMJ`` or the fallback)."""
    cmj: JumpNumbers = field(init=False)
    sj: JumpNumbers = field(init=False)

    def __post_init__(self) -> None:
        self.cmj = jump_numbers(self.countermovement)
        self.sj = jump_numbers(self.squat)

    @property
    def height_difference_m(self) -> float:
        """CMJ apex minus SJ apex, m."""
        return self.cmj.apex_height_m - self.sj.apex_height_m

    def work_difference_J(self) -> dict[str, float]:
        """Propulsion-phase MTC work, CMJ minus SJ, per MTC, J."""
        return {
            m: self.cmj.propulsion_mtc_work_J[m] - self.sj.propulsion_mtc_work_J[m]
            for m in MUSCLE_NAMES
        }

    def decomposition_J(self) -> dict[str, float]:
        """The extra effective energy of the CMJ's propulsion, split (exactly) into the
        part due to more work at the SJ's efficacy and the part due to the efficacy:
        dE = dW e_SJ + W_CMJ de."""
        d_w = self.cmj.propulsion_work_J - self.sj.propulsion_work_J
        d_e = self.cmj.efficacy - self.sj.efficacy
        return {
            "effective_energy_difference_J": self.cmj.effective_energy_gain_J
            - self.sj.effective_energy_gain_J,
            "from_work_J": d_w * self.sj.efficacy,
            "from_efficacy_J": self.cmj.propulsion_work_J * d_e,
            "start_height_difference_J": (self.cmj.lowest_cm_height_m - self.sj.lowest_cm_height_m)
            * self.countermovement.total_mass
            * GRAVITY,
        }

    def energy_flows_J(self) -> dict[str, float]:
        """The extra effective energy of the CMJ's propulsion, by where it comes from
        (energy balance: dE_eff = W_MTC + W_heel + E_other,start - E_other,take-off, each
        CMJ minus SJ; the residual is the simulations' energy-balance error)."""
        c, s = self.cmj, self.sj
        flows = {
            "mtc_work_J": c.propulsion_work_J - s.propulsion_work_J,
            "heel_work_J": c.heel_propulsion_work_J - s.heel_propulsion_work_J,
            "other_energy_at_start_J": c.other_energy_at_start_J - s.other_energy_at_start_J,
            "other_energy_lost_at_takeoff_J": -(
                c.other_energy_at_takeoff_J - s.other_energy_at_takeoff_J
            ),
        }
        total = c.effective_energy_gain_J - s.effective_energy_gain_J
        flows["residual_J"] = total - sum(flows.values())
        flows["effective_energy_difference_J"] = total
        return flows

    def explanation(self) -> str:
        """Where the height difference comes from, in words and numbers."""
        d = self.decomposition_J()
        f = self.energy_flows_J()
        dw = self.work_difference_J()
        ranked = sorted(dw, key=lambda m: -abs(dw[m]))
        q_c, q_s = (
            self.cmj.active_state_at_start_of_shortening,
            self.sj.active_state_at_start_of_shortening,
        )
        mass_g = self.countermovement.total_mass * GRAVITY
        extra_work = self.cmj.propulsion_work_J - self.sj.propulsion_work_J
        rate = "instantaneous" if math.isinf(self.rate_per_s) else f"{self.rate_per_s:g}/s"
        lines = [
            f"dSTIM/dt {rate}: CMJ apex {self.cmj.apex_height_m:.4f} m, SJ apex "
            f"{self.sj.apex_height_m:.4f} m, difference {100 * self.height_difference_m:+.2f} cm "
            f"(CMJ lowest CM {self.cmj.lowest_cm_height_m:.4f} m; SJ start {self.squat_start}, "
            f"CM {self.sj.lowest_cm_height_m:.4f} m).",
            f"Propulsion-phase MTC work: CMJ {self.cmj.propulsion_work_J:.1f} J, SJ "
            f"{self.sj.propulsion_work_J:.1f} J ({extra_work:+.1f} J); "
            f"efficacy CMJ {self.cmj.efficacy:.3f}, SJ {self.sj.efficacy:.3f}.",
            f"Of the {d['effective_energy_difference_J']:+.1f} J more effective energy gained "
            f"in propulsion ({100 * d['effective_energy_difference_J'] / mass_g:+.2f} cm), "
            f"{d['from_work_J']:+.1f} J come from the extra work and {d['from_efficacy_J']:+.1f} J "
            f"from the efficacy; the different start height adds "
            f"{d['start_height_difference_J']:+.1f} J.",
            f"By energy flow: MTC work {f['mtc_work_J']:+.1f} J, kinetic energy in other forms "
            f"present at the lowest point (the CMJ is still moving there) "
            f"{f['other_energy_at_start_J']:+.1f} J, less of it lost at take-off "
            f"{f['other_energy_lost_at_takeoff_J']:+.1f} J, heel {f['heel_work_J']:+.2f} J.",
            "Largest work differences: "
            + ", ".join(
                f"{m} {dw[m]:+.1f} J (active state at the start of shortening "
                f"{q_c[m]:.2f} vs {q_s[m]:.2f})"
                for m in ranked[:3]
            )
            + ".",
        ]
        return " ".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(
            {
                "rate_per_s": self.rate_per_s,
                "height_difference_m": self.height_difference_m,
                "squat_start": self.squat_start,
                "countermovement": self.cmj.to_dict(),
                "squat": self.sj.to_dict(),
                "work_difference_J": self.work_difference_J(),
                "decomposition_J": self.decomposition_J(),
                "energy_flows_J": self.energy_flows_J(),
                "explanation": self.explanation(),
                "countermovement_optimization": describe_optimization(
                    self.countermovement_optimization
                )
                | {"history": None},
                "squat_optimization": {
                    "status": self.squat_optimization.status,
                    "evaluations": self.squat_optimization.evaluations,
                    "engine_apex_height_m": self.squat_optimization.apex_height_m,
                    "switch_times_s": dict(
                        zip(MUSCLE_NAMES, self.squat_optimization.switch_times_s, strict=True)
                    ),
                    "wall_time_s": self.squat_optimization.wall_time_s,
                },
            }
        )


@dataclass
class CountermovementStudy:
    """The outcome of :func:`run_countermovement_study`."""

    settings: CountermovementStudySettings
    comparisons: list[RateComparison]
    folder: Path | None = None
    files: tuple[str, ...] = ()
    wall_time_s: float = 0.0

    def table(self) -> list[dict[str, Any]]:
        """One row per dSTIM/dt: the headline numbers."""
        return [
            {
                "rate_per_s": c.rate_per_s,
                "cmj_apex_m": c.cmj.apex_height_m,
                "sj_apex_m": c.sj.apex_height_m,
                "difference_cm": 100 * c.height_difference_m,
                "cmj_lowest_cm_m": c.cmj.lowest_cm_height_m,
                "sj_start_cm_m": c.sj.lowest_cm_height_m,
                "cmj_propulsion_work_J": c.cmj.propulsion_work_J,
                "sj_work_J": c.sj.propulsion_work_J,
                "cmj_efficacy": c.cmj.efficacy,
                "sj_efficacy": c.sj.efficacy,
                "cmj_evaluations": c.countermovement_optimization.evaluations,
                "sj_evaluations": c.squat_optimization.evaluations,
            }
            for c in self.comparisons
        ]


# ----------------------------------------------------------------------------- running


def _squat_problem(
    model: Model, cmj: CountermovementResult, rate: float, start: str, initial_switch_times
) -> tuple[SwitchTimeProblem, str]:
    """The SJ problem at ``rate`` from the CMJ's lowest posture (or the squat posture)."""
    from drake_jump.ocp.optimize import SwitchTimeVariables

    variables = SwitchTimeVariables.create(initial_switch_times=initial_switch_times)
    if start == "lowest":
        k, _, _ = lowest_cm(cmj)
        posture = tuple(float(v) for v in cmj.segment_angles[k])
        try:
            return (
                SwitchTimeProblem.create(
                    model, posture=posture, ramp_rate=rate, variables=variables
                ),
                "the lowest CM posture of the CMJ",
            )
        except EquilibriumError as err:
            reason = (
                f"the parameter set's squat posture (no static equilibrium at the CMJ's "
                f"lowest posture: {err})"
            )
    else:
        reason = "the parameter set's squat posture"
    name = "squat" if "squat" in model.parameters.postures else None
    return SwitchTimeProblem.create(
        model, posture=name, ramp_rate=rate, variables=variables
    ), reason


def _stop_if_interrupted(result: OptimizationResult) -> None:
    """Ctrl-C during an optimisation ends the study (the optimiser returns its best)."""
    if result.status == "interrupted":
        raise KeyboardInterrupt


def _relative_switch_times(times: np.ndarray) -> list[float]:
    """Switch times relative to the first (s), within the squat problem's default bounds
    (an initial guess for the SJ)."""
    from drake_jump.ocp.optimize import DEFAULT_LOWER_S, DEFAULT_UPPER_S

    relative = np.asarray(times, dtype=float) - np.min(times)
    return [float(t) for t in np.clip(relative, DEFAULT_LOWER_S, DEFAULT_UPPER_S)]


def run_countermovement_study(
    out_dir: str | Path | None = None,
    settings: CountermovementStudySettings | None = None,
    progress: Callable[[str], None] | None = None,
    model: Model | None = None,
) -> CountermovementStudy:
    """Run the study and, with ``out_dir``, write its report folder (module docstring).

    ``settings`` default to :meth:`CountermovementStudySettings.create` (fast mode when
    ``DRAKE_JUMP_FAST`` is set). ``progress`` gets one line per step. ``model`` (with
    the heel contact on) replaces the one built from ``settings.model``.
    """
    import time

    settings = settings if settings is not None else CountermovementStudySettings.create()
    say = progress or (lambda _: None)
    started = time.perf_counter()
    out = None
    if out_dir is not None:
        out = Path(out_dir).resolve()
        _check_destination(out)
    if model is None:
        model = load_countermovement_model(settings.model)
    elif not model.parameters.heel_contact.enabled:
        raise InputError("the countermovement study needs a model with the heel contact on")
    variables = CountermovementVariables.create()
    squat_times = None
    comparisons: list[RateComparison] = []
    for rate in settings.rates_per_s:
        label = "inf" if math.isinf(rate) else f"{rate:g}"
        say(f"dSTIM/dt {label}/s: optimising the countermovement jump")
        problem = CountermovementProblem.create(
            model,
            drop_rate=rate,
            variables=variables,
            minimum_cm_height=settings.minimum_cm_height,
        )
        cmj_opt = optimize_countermovement(
            problem, settings.countermovement_optimizer, workers=settings.workers
        )
        _stop_if_interrupted(cmj_opt)
        control = problem.control(cmj_opt.switch_times_s)
        cmj = simulate_countermovement(model, control, initial_state=problem.initial_state)
        say(
            f"dSTIM/dt {label}/s: CMJ apex {cmj.summary['apex_height_m']:.4f} m; "
            "optimising the squat jump"
        )
        initial = (
            squat_times
            if squat_times is not None
            else _relative_switch_times(np.asarray(control.on_times))
        )
        sj_problem, start = _squat_problem(model, cmj, rate, settings.squat_start, initial)
        sj_opt = optimize(sj_problem, settings.squat_optimizer, workers=settings.workers)
        _stop_if_interrupted(sj_opt)
        sj = simulate(
            model, sj_opt.switch_times_s, initial_state=sj_problem.initial_state, ramp_rate=rate
        )
        say(f"dSTIM/dt {label}/s: SJ apex {sj.summary['apex_height_m']:.4f} m")
        comparisons.append(RateComparison(rate, cmj, sj, cmj_opt, sj_opt, start))
        if settings.warm_start:
            variables = CountermovementVariables.around(control)
            squat_times = _relative_switch_times(sj_opt.switch_times_s)
    study = CountermovementStudy(settings, comparisons)
    study.wall_time_s = time.perf_counter() - started
    if out is not None:
        say(f"writing the report to {out}")
        study.folder = out
        study.files = write_study_report(study, out, model)
    return study


# ----------------------------------------------------------------------------- report


def _check_destination(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "summary.json").is_file():
        raise InputError(
            f"{out}: folder exists and is not a countermovement study; choose another --out"
        )
    if not out.parent.is_dir():
        raise InputError(f"{out.parent}: folder does not exist")


def _rate_label(rate: float) -> str:
    return "inf" if math.isinf(rate) else f"{rate:g}"


def write_study_report(study: CountermovementStudy, out: Path, model: Model) -> tuple[str, ...]:
    """Write the study's report folder (atomically: a temporary sibling renamed at the
    end, an older study folder replaced). Returns the files written, relative to it."""
    from drake_jump.analysis.report import save_result, write_report

    out = Path(out)
    _check_destination(out)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    try:
        files = []
        (tmp / "results").mkdir()
        for c in study.comparisons:
            label = _rate_label(c.rate_per_s)
            for kind, result in (("cmj", c.countermovement), ("sj", c.squat)):
                name = f"results/{kind}_rate_{label}.json"
                save_result(result, tmp / name)
                files.append(name)
            sub = f"rate_{label}"
            report = write_report(
                {f"SJ {label}/s": c.squat, f"CMJ {label}/s": c.countermovement},
                tmp / sub,
                models={f"SJ {label}/s": model, f"CMJ {label}/s": model},
                title=f"Squat vs countermovement jump, dSTIM/dt {label}/s",
                formats=study.settings.formats,
                animation=False,
                replay=False,
                figure_names=FAST_REPORT_FIGURES if study.settings.fast else REPORT_FIGURES,
            )
            files += [f"{sub}/{f}" for f in report.files]
        files += _write_figures(study, tmp)
        summary = {
            "study": "countermovement",
            "settings": study.settings.to_dict(),
            "wall_time_s": study.wall_time_s,
            "table": study.table(),
            "comparisons": [c.to_dict() for c in study.comparisons],
            "provenance": _provenance(study, model),
        }
        atomic_write_text(tmp / "summary.json", json.dumps(to_jsonable(summary), indent=2) + "\n")
        atomic_write_text(tmp / "summary.csv", _csv(study.table()))
        atomic_write_text(tmp / "index.md", _index(study))
        files += ["summary.json", "summary.csv", "index.md"]
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            old.rmdir()
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return tuple(files)


def _provenance(study: CountermovementStudy, model: Model) -> dict[str, Any]:
    from drake_jump.sim.simulation import provenance

    out = provenance(model.name, model.manipulations)
    out["heel_contact"] = model.parameters.heel_contact.to_dict()
    return out


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    header = list(rows[0])
    lines = [",".join(header)]
    for row in rows:
        lines.append(
            ",".join(
                "inf"
                if isinstance(v, float) and math.isinf(v)
                else f"{v:.6g}"
                if isinstance(v, float)
                else str(v)
                for v in row.values()
            )
        )
    return "\n".join(lines) + "\n"


def _rate_axis(rates: Sequence[float]) -> tuple[np.ndarray, list[str]]:
    """x positions of the rates (finite ones at their value, inf at twice the largest)."""
    finite = [r for r in rates if math.isfinite(r)]
    top = 2.0 * max(finite) if finite else 1.0
    return np.array([top if math.isinf(r) else r for r in rates]), [_rate_label(r) for r in rates]


def _write_figures(study: CountermovementStudy, folder: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from drake_jump.analysis.figures import save_figure

    comps = study.comparisons
    rates = [c.rate_per_s for c in comps]
    x, labels = _rate_axis(rates)
    order = np.argsort(x)
    files: list[str] = []

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    cmj = np.array([c.cmj.apex_height_m for c in comps])
    sj = np.array([c.sj.apex_height_m for c in comps])
    low = np.array([c.cmj.lowest_cm_height_m for c in comps])
    ax = axes[0]
    ax.plot(x[order], 100 * (cmj - sj)[order], "o-", color="k")
    ax.axhline(0.0, color="0.7", lw=0.8)
    ax.set_xscale("log")
    ax.set_xticks(x, labels)
    ax.minorticks_off()
    ax.set_xlabel("dSTIM/dt (1/s; inf: instantaneous)")
    ax.set_ylabel("apex height CMJ - SJ (cm)")
    ax.set_title("Height difference")
    ax = axes[1]
    ax.plot(x[order], cmj[order], "o-", label="CMJ apex")
    ax.plot(x[order], sj[order], "s-", label="SJ apex")
    ax.plot(x[order], low[order], "v--", label="CMJ lowest CM")
    ax.plot(
        x[order],
        np.array([c.sj.initial_cm_height_m for c in comps])[order],
        "^:",
        label="SJ start CM",
    )
    ax.set_xscale("log")
    ax.set_xticks(x, labels)
    ax.minorticks_off()
    ax.set_xlabel("dSTIM/dt (1/s; inf: instantaneous)")
    ax.set_ylabel("CM height (m)")
    ax.legend(fontsize=8)
    ax.set_title("Apex and lowest CM position")
    files += [
        p.name for p in save_figure(fig, folder / "height_difference", study.settings.formats)
    ]
    plt.close(fig)

    width = 0.8 / max(1, 2 * len(comps))
    positions = np.arange(N)
    for stem, getter, ylabel in (
        (
            "propulsion_work",
            lambda j: j.propulsion_mtc_work_J,
            "MTC work, lowest CM to take-off (J)",
        ),
        (
            "active_state_at_shortening",
            lambda j: j.active_state_at_start_of_shortening,
            "active state at the start of shortening",
        ),
    ):
        fig, ax = plt.subplots(figsize=(10, 4), constrained_layout=True)
        for i, c in enumerate(comps):
            label = _rate_label(c.rate_per_s)
            for j, (kind, numbers, hatch) in enumerate((("CMJ", c.cmj, ""), ("SJ", c.sj, "//"))):
                offset = (2 * i + j - len(comps) + 0.5) * width
                values = [getter(numbers)[m] for m in MUSCLE_NAMES]
                ax.bar(
                    positions + offset,
                    values,
                    width,
                    hatch=hatch,
                    color=f"C{i}",
                    edgecolor="k",
                    lw=0.5,
                    label=f"{kind} {label}/s",
                )
        ax.set_xticks(positions, MUSCLE_NAMES)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7, ncol=len(comps))
        files += [p.name for p in save_figure(fig, folder / stem, study.settings.formats)]
        plt.close(fig)
    return files


def _limit_text(study: CountermovementStudy) -> str:
    limits = {c.countermovement_optimization.problem.minimum_cm_height_m for c in study.comparisons}
    values = [v for v in limits if v is not None]
    if not values:
        return "any height (no limit)"
    return f"{min(values):.4f} m ({study.settings.minimum_cm_height})"


def _index(study: CountermovementStudy) -> str:
    s = study.settings
    lines = [
        "# Squat jump versus countermovement jump",
        "",
        "Each jump optimised for maximal apex height at each dSTIM/dt (used for both the "
        "drop after a switch-off and the rise after a switch-on); the SJ starts from "
        "the CMJ's lowest posture in static equilibrium (Bobbert & Casius 2005). "
        f"The CMJ's CM may not go below {_limit_text(study)} (a soft constraint: "
        "deeper, the model folds beyond the postures it was built for and stores its fall "
        "in the parallel elastic elements). "
        f"Model `{s.model}` with the heel contact on; budgets "
        f"{s.countermovement_optimizer.max_evaluations} (CMJ) and "
        f"{s.squat_optimizer.max_evaluations} (SJ) jumps"
        + (" (**fast mode**: budgets far too small for optima)" if s.fast else "")
        + ".",
        "",
        "![height difference](height_difference.png)",
        "",
        "| dSTIM/dt (1/s) | CMJ apex (m) | SJ apex (m) | CMJ - SJ (cm) | CMJ lowest CM (m) "
        "| CMJ propulsion work (J) | SJ work (J) | efficacy CMJ | efficacy SJ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in study.table():
        lines.append(
            f"| {_rate_label(row['rate_per_s'])} | {row['cmj_apex_m']:.4f} "
            f"| {row['sj_apex_m']:.4f} "
            f"| {row['difference_cm']:+.2f} | {row['cmj_lowest_cm_m']:.4f} "
            f"| {row['cmj_propulsion_work_J']:.1f} | {row['sj_work_J']:.1f} "
            f"| {row['cmj_efficacy']:.3f} | {row['sj_efficacy']:.3f} |"
        )
    lines += ["", "## Where the extra height comes from", ""]
    for c in study.comparisons:
        lines += [f"- {c.explanation()}", ""]
    lines += [
        "Propulsion is the phase from the lowest CM position to take-off (for the SJ, its "
        "whole push-off, which starts there). Efficacy = effective energy gained in that "
        "phase / MTC work in that phase. The extra effective energy splits exactly into "
        "(extra work x SJ efficacy) + (CMJ work x efficacy difference), and, by the energy "
        "balance, into the extra MTC work, the kinetic energy in other forms (rotation, "
        "horizontal and relative segment motion) that the CMJ still has at its lowest point "
        "and converts, the difference of that energy lost at take-off, and the heel's work.",
        "",
        "![propulsion work](propulsion_work.png)",
        "",
        "![active state](active_state_at_shortening.png)",
        "",
        "Per dSTIM/dt, the folder `rate_<r>/` holds the full comparison of the two jumps "
        "(stick figures, per-MTC active state, CE velocity, CE force and CE work against CE "
        "length, work and energy tables); `results/` the result files with time series.",
        "",
    ]
    return "\n".join(lines)


__all__ = [
    "CountermovementStudy",
    "CountermovementStudySettings",
    "JumpNumbers",
    "RateComparison",
    "fast_mode",
    "jump_numbers",
    "run_countermovement_study",
    "write_study_report",
]
