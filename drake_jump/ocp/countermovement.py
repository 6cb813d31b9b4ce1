"""Optimal control of the countermovement jump: the switch-off and switch-on times that
maximise the apex height, on the optimiser of :mod:`drake_jump.ocp.optimize`.

The problem (Bobbert & Casius 2005, MSSE 37:440-446): from standing at rest in static
equilibrium, each MTC is switched off (STIM drops to a minimum level) and later on (STIM
rises to maximal), at a fixed dSTIM/dt or instantly; the criterion is the apex height of
the CM. Two times per MTC make twelve decision variables. A switch-on may not come
before its MTC's switch-off: the variables are each MTC's switch-off time and its
*on-delay* (switch-on minus switch-off, >= 0), so the constraint is a bound and every
back end keeps it. Each variable keeps its initial value, scale and bounds together
(:class:`TimeVariable`), read by CMA-ES and NLopt alike.

The countermovement's depth is limited (by default the CM may not go below its height
in the set's squat posture, :data:`DEFAULT_DEPTH_LIMIT`), as a soft constraint on the
apex the optimiser sees (:func:`~drake_jump.control.countermovement.constrained_apex`): without
it the optimum folds the model to a hip angle of 5 deg and stores its fall in the
parallel elastic elements, far outside what the muscle model describes.

Because the start is static, shifting all twelve times by the same amount shifts the
whole jump in time: each candidate is simulated with its first switch-off at t = 0
(as the squat problem does with its first switch), so the twelve variables have one
neutral direction, which CMA-ES tolerates.

:class:`CountermovementProblem` has the interface :func:`drake_jump.ocp.optimize.optimize`
reads (``variables``, ``spec()``, ``describe()``, ``initial_state``, ``engine``), so
the back ends, parallel evaluation (process pool or Dask), checkpoints and resume are
those of the squat jump:

>>> model = load_countermovement_model("revised")
>>> problem = CountermovementProblem.create(model, drop_rate=5.0)
>>> result = optimize_countermovement(problem, OptimizerSettings(seed=1), workers=2)
>>> problem.control(result.switch_times_s)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.cli.common import to_jsonable
from drake_jump.control.countermovement import (
    DEFAULT_MINIMUM_STIMULATION,
    CountermovementControl,
    check_levels,
    simulate_countermovement,
    standing_posture,
)
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.optimize import (
    OptimizationResult,
    OptimizerSettings,
    VariableVectors,
    optimize,
    resolve_engine,
)
from drake_jump.ocp.parallel import EvaluationSpec
from drake_jump.sim.simulation import Model, check_ramp_rate
from drake_jump.util.errors import InputError

N = len(MUSCLE_NAMES)
OFF, ON_DELAY = "off", "on_delay"
"""The two kinds of variable per MTC: ``SOL.off`` (switch-off time, s) and
``SOL.on_delay`` (switch-on minus switch-off, s)."""

DEFAULT_INITIAL_OFF_S = 0.0
"""s: every MTC switched off at the start (Bobbert & Casius 2005: the model relaxes)."""
DEFAULT_INITIAL_ON_DELAY_S = (0.26, 0.26, 0.25, 0.26, 0.23, 0.23)
"""s, SOL..HAM: initial on-delays; a plain countermovement jump (hip extensors first) that
sinks about 0.15 m and takes off; our choice, from trial runs."""
DEFAULT_OFF_BOUNDS_S = (0.0, 0.3)
"""s: bounds of every switch-off time (only their differences matter)."""
DEFAULT_ON_DELAY_BOUNDS_S = (0.0, 0.6)
"""s: bounds of every on-delay: from no drop at all to a long relaxation."""
DEFAULT_SCALE_S = 0.03
"""s: default scale of every variable (CMA-ES's initial standard deviation with sigma0 1)."""
DEFAULT_DEPTH_LIMIT = "squat"
"""The CM may not go below its height in the set's squat posture (0.736 m in the revised
set; "grid point 22", the deepest start of the published squat jumps). Our choice:
without a limit the optimum folds the model far beyond the postures it was built for
(see :func:`~drake_jump.control.countermovement.constrained_apex`)."""


def depth_limit(model: Model, limit: float | str | None) -> float | None:
    """The minimum CM height (m) of ``limit``: a height, a posture name (its CM height at
    rest; a name the set does not have gives no limit for the default), or None."""
    if limit is None:
        return None
    if isinstance(limit, str):
        if limit not in model.parameters.postures:
            if limit == DEFAULT_DEPTH_LIMIT:
                return None
            raise InputError(
                f"minimum CM height: unknown posture {limit!r} (the set has "
                f"{', '.join(sorted(model.parameters.postures))})"
            )
        return posture_cm_height(model, model.parameters.posture(limit))
    value = _number(limit, "minimum CM height")
    if value <= 0:
        raise InputError(f"minimum CM height: must be > 0 m, got {value:g}")
    return value


def posture_cm_height(model: Model, posture_phi: Sequence[float]) -> float:
    """CM height (m) of the model in a posture (absolute segment angles, rad)."""
    from drake_jump.model.skeleton import posture_to_positions

    plant = model.jumper.plant
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, posture_to_positions(posture_phi))
    return float(plant.CalcCenterOfMassPositionInWorld(pc)[2])


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{where}: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where}: must be finite, got {v}")
    return v


@dataclass(frozen=True)
class TimeVariable:
    """One decision variable (a time in s) with what every back end needs."""

    name: str
    """``MTC.off`` or ``MTC.on_delay``."""
    initial_s: float
    """s: the starting value (CMA-ES's mean, NLopt's initial guess)."""
    scale_s: float
    """s, > 0: the typical size of a change."""
    lower_s: float
    """s, >= 0: lower bound."""
    upper_s: float
    """s, > lower_s: upper bound."""

    def __post_init__(self) -> None:
        n = self.name
        lo = _number(self.lower_s, f"lower bound of {n}")
        hi = _number(self.upper_s, f"upper bound of {n}")
        x0 = _number(self.initial_s, f"initial value of {n}")
        scale = _number(self.scale_s, f"scale of {n}")
        if lo < 0:
            raise InputError(f"lower bound of {n}: must be >= 0 s, got {lo:g}")
        if lo >= hi:
            raise InputError(f"bounds of {n} are empty or inverted: [{lo:g}, {hi:g}] s")
        if not lo <= x0 <= hi:
            raise InputError(f"initial value of {n} ({x0:g} s) lies outside [{lo:g}, {hi:g}] s")
        if scale <= 0:
            raise InputError(f"scale of {n}: must be > 0 s, got {scale:g}")


def _per_muscle(value: Any, what: str) -> list[float]:
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        return [float(value)] * N
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in MUSCLE_NAMES]
        if unknown:
            raise InputError(f"{what}: unknown muscle {unknown[0]!r}")
        missing = [m for m in MUSCLE_NAMES if m not in value]
        if missing:
            raise InputError(f"{what}: missing {', '.join(missing)}")
        value = [value[m] for m in MUSCLE_NAMES]
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != N:
        raise InputError(f"{what}: expected a number or 6 numbers (SOL..HAM), got {value!r}")
    return [_number(v, f"{what} ({m})") for m, v in zip(MUSCLE_NAMES, value, strict=True)]


def _bounds(value: Any, what: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputError(f"{what}: expected (lower, upper) in s, got {value!r}")
    return _number(value[0], f"{what} (lower)"), _number(value[1], f"{what} (upper)")


@dataclass(frozen=True)
class CountermovementVariables(VariableVectors):
    """The twelve decision variables: a switch-off time and an on-delay per MTC.

    A decision vector ``x`` is the six off times then the six on-delays (s), in the
    order of :attr:`names`.
    """

    variables: tuple[TimeVariable, ...]
    first_switch_at_zero: bool = True
    """Simulate each candidate with its first switch-off at t = 0 (all twelve times
    shifted alike; the standing start is static, so only the shift's cost in simulated
    standing time changes)."""

    def __post_init__(self) -> None:
        expected = tuple(f"{m}.{k}" for k in (OFF, ON_DELAY) for m in MUSCLE_NAMES)
        if tuple(v.name for v in self.variables) != expected:
            raise InputError(f"countermovement variables: expected {expected} in this order")

    @classmethod
    def create(
        cls,
        initial_off_s: float | Sequence[float] | Mapping[str, float] = DEFAULT_INITIAL_OFF_S,
        initial_on_delay_s: float | Sequence[float] | Mapping[str, float] = (
            DEFAULT_INITIAL_ON_DELAY_S
        ),
        off_bounds_s: tuple[float, float] = DEFAULT_OFF_BOUNDS_S,
        on_delay_bounds_s: tuple[float, float] = DEFAULT_ON_DELAY_BOUNDS_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float | Mapping[str, float] = DEFAULT_SCALE_S,
        first_switch_at_zero: bool = True,
    ) -> CountermovementVariables:
        """Variables from initial off times and on-delays (a number, six numbers SOL..HAM
        or a mapping by MTC; s). ``off_bounds_s``/``on_delay_bounds_s`` bound every off
        time / on-delay; ``bounds`` overrides single variables by name
        (``{"GAS.on_delay": (0.1, 0.4)}``); ``scale_s`` is one number or a mapping by
        variable name."""
        off = _per_muscle(initial_off_s, "initial switch-off times")
        delay = _per_muscle(initial_on_delay_s, "initial on-delays")
        default = {
            OFF: _bounds(off_bounds_s, "off bounds"),
            ON_DELAY: _bounds(on_delay_bounds_s, "on-delay bounds"),
        }
        names = [f"{m}.{k}" for k in (OFF, ON_DELAY) for m in MUSCLE_NAMES]
        bounds = dict(bounds or {})
        for name in bounds:
            if name not in names:
                raise InputError(
                    f"bounds: unknown variable {name!r} (use e.g. 'SOL.off', 'HAM.on_delay')"
                )
        scales = dict(scale_s) if isinstance(scale_s, Mapping) else {}
        for name in scales:
            if name not in names:
                raise InputError(f"scales: unknown variable {name!r}")
        initial = off + delay
        out = []
        for name, x0 in zip(names, initial, strict=True):
            kind = name.split(".")[1]
            lo, hi = _bounds(bounds[name], f"bounds of {name}") if name in bounds else default[kind]
            scale = scales.get(name, DEFAULT_SCALE_S) if isinstance(scale_s, Mapping) else scale_s
            out.append(TimeVariable(name, x0, scale, lo, hi))
        return cls(tuple(out), bool(first_switch_at_zero))

    @classmethod
    def around(cls, control: CountermovementControl, **options: Any) -> CountermovementVariables:
        """Variables whose initial values are those of ``control``."""
        off = np.asarray(control.off_times)
        return cls.create(off, np.asarray(control.on_times) - off, **options)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def decision_variables(self) -> tuple[TimeVariable, ...]:
        return self.variables

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The twelve times (off SOL..HAM, then on SOL..HAM; s) of a decision vector."""
        x = np.asarray(x, dtype=float)
        if x.shape != (2 * N,):
            raise InputError(f"decision vector: expected 12 values, got {x.shape}")
        off = x[:N]
        return np.concatenate([off, off + np.maximum(x[N:], 0.0)])

    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The twelve times a candidate is simulated with: :meth:`switch_times`, shifted
        so that the first switch-off is at t = 0 when :attr:`first_switch_at_zero`."""
        times = self.switch_times(x)
        return times - times[:N].min() if self.first_switch_at_zero else times

    def decision_vector(self, times: Sequence[float]) -> np.ndarray:
        """The decision vector (off times, on-delays; s) of twelve times."""
        t = np.asarray(times, dtype=float)
        return np.concatenate([t[:N], t[N:] - t[:N]])

    def to_dict(self) -> dict[str, Any]:
        return {
            "first_switch_at_zero": self.first_switch_at_zero,
            "variables": {
                v.name: {
                    "initial_s": v.initial_s,
                    "scale_s": v.scale_s,
                    "lower_s": v.lower_s,
                    "upper_s": v.upper_s,
                }
                for v in self.variables
            },
        }


@dataclass(frozen=True)
class CountermovementProblem:
    """Maximise the apex height of a countermovement jump over its twelve times."""

    model: Model
    initial_state: InitialState
    variables: CountermovementVariables
    engine: str
    """Evaluator engine (``compiled`` or ``diagram``; the optimum is re-simulated on the
    Diagram)."""
    drop_rate: float = math.inf
    """dSTIM/dt after the switch-off, 1/s (inf: instant)."""
    rise_rate: float = math.inf
    """dSTIM/dt after the switch-on, 1/s (inf: instant)."""
    minimum_stimulation: tuple[float, ...] = (DEFAULT_MINIMUM_STIMULATION,) * N
    """STIM a switch-off goes to, per MTC."""
    minimum_cm_height_m: float | None = None
    """m: how low the CM may go (a soft constraint, see
    :func:`~drake_jump.control.countermovement.constrained_apex`); None: no limit."""

    @classmethod
    def create(
        cls,
        model: Model,
        initial_state: InitialState | Mapping | None = None,
        posture: str | Sequence[float] | None = None,
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
        variables: CountermovementVariables | None = None,
        engine: str | None = None,
        minimum_cm_height: float | str | None = DEFAULT_DEPTH_LIMIT,
    ) -> CountermovementProblem:
        """The problem from ``initial_state`` or, when None, the standing equilibrium of
        ``posture`` (default: the set's ``standing`` posture). ``rise_rate`` defaults to
        ``drop_rate`` (one dSTIM/dt). ``minimum_cm_height``: a height (m), the name of a
        posture whose CM height at rest is the limit (default: the set's ``squat``
        posture), or None. Raises EquilibriumError for a posture that cannot stand,
        InputError for bad values."""
        if initial_state is None:
            init = model.equilibrium(posture if posture is not None else standing_posture(model))
        elif isinstance(initial_state, InitialState):
            init = initial_state
        else:
            init = InitialState.from_mapping(dict(initial_state))
        drop = check_ramp_rate(drop_rate)
        return cls(
            model=model,
            initial_state=init,
            variables=variables if variables is not None else CountermovementVariables.create(),
            engine=resolve_engine(engine),
            drop_rate=drop,
            rise_rate=drop if rise_rate is None else check_ramp_rate(rise_rate),
            minimum_stimulation=tuple(check_levels(minimum_stimulation, "minimum stimulation")),
            minimum_cm_height_m=depth_limit(model, minimum_cm_height),
        )

    @property
    def ramp_rate(self) -> float:
        """The rise rate (1/s), under the squat problem's name."""
        return self.rise_rate

    def control_options(self) -> dict[str, Any]:
        """The control's options: rates and minimum STIM (plain data)."""
        return {
            "drop_rate": self.drop_rate,
            "rise_rate": self.rise_rate,
            "minimum_stimulation": list(self.minimum_stimulation),
        }

    def options(self) -> dict[str, Any]:
        """The evaluator options: the control's and the depth limit (plain data)."""
        return {**self.control_options(), "minimum_cm_height": self.minimum_cm_height_m}

    def control(self, times: Sequence[float]) -> CountermovementControl:
        """The control of twelve times (e.g. ``result.switch_times_s``)."""
        return CountermovementControl.from_vector(times, **self.control_options())

    def spec(self) -> EvaluationSpec:
        """What a worker needs to evaluate candidates (plain data)."""
        base = EvaluationSpec.create(self.model, self.initial_state, self.rise_rate, self.engine)
        return EvaluationSpec(
            parameters=base.parameters,
            parameter_source=base.parameter_source,
            manipulations=base.manipulations,
            initial_state=base.initial_state,
            ramp_rate=base.ramp_rate,
            engine=base.engine,
            kind="countermovement",
            options=self.options(),
        )

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description: what makes two problems the same."""
        init = self.initial_state.to_dict()
        if init.pop("source", None) == "equilibrium":
            init = {"equilibrium_of_posture_phi": init["posture_phi"]}
        return to_jsonable(
            {
                "jump": "countermovement",
                "parameters": self.model.parameters.to_dict(),
                "manipulations": list(self.model.manipulations),
                "initial_state": init,
                **{
                    f"{k}_per_s" if k.endswith("rate") else k: v
                    for k, v in self.control_options().items()
                },
                "minimum_cm_height_m": self.minimum_cm_height_m,
                "variables": self.variables.to_dict(),
                "engine": self.engine,
            }
        )


def optimize_countermovement(
    problem: CountermovementProblem, settings: OptimizerSettings | None = None, **options: Any
) -> OptimizationResult:
    """:func:`drake_jump.ocp.optimize.optimize` on a countermovement problem (same keyword
    options: ``workers``, ``scheduler``, ``checkpoint``, ``resume``, ``progress``,
    ``callback``). The result's ``switch_times_s`` are the twelve simulated times (off,
    then on); :meth:`CountermovementProblem.control` turns them into a control."""
    if not isinstance(problem, CountermovementProblem):
        raise InputError(f"problem: expected a CountermovementProblem, got {problem!r}")
    return optimize(problem, settings, **options)


def describe_optimization(result: OptimizationResult) -> dict[str, Any]:
    """The optimiser's side of a countermovement result file (JSON-ready)."""
    p = result.problem
    control = p.control(result.switch_times_s)
    return to_jsonable(
        {
            "method": result.settings.method,
            "status": result.status,
            "stop_reason": result.stop_reason,
            "engine": p.engine,
            "engine_apex_height_m": result.apex_height_m,
            "minimum_cm_height_m": p.minimum_cm_height_m,
            "control": control.to_dict(),
            "decision_vector_s": dict(
                zip(p.variables.names, result.decision_vector_s, strict=True)
            ),
            "evaluations": result.evaluations,
            "generations": result.generations,
            "failed_evaluations": result.failed_evaluations,
            "wall_time_s": result.wall_time_s,
            "variables": p.variables.to_dict(),
            "backend": result.backend,
            "resumed": result.resumed,
            "fingerprint": result.fingerprint,
            "history": result.history,
        }
    )


def countermovement_record(
    result: OptimizationResult, command: str | None = None
) -> tuple[dict[str, Any], Any]:
    """The result file of an optimal countermovement jump and the jump itself: the jump
    re-simulated on the Diagram (its summary keys), ``optimization`` and
    ``provenance``."""
    p = result.problem
    jump = simulate_countermovement(
        p.model, p.control(result.switch_times_s), initial_state=p.initial_state
    )
    out = jump.record(command)
    out["optimization"] = describe_optimization(result)
    return out, jump


__all__ = [
    "CountermovementProblem",
    "CountermovementVariables",
    "TimeVariable",
    "countermovement_record",
    "describe_optimization",
    "optimize_countermovement",
]
