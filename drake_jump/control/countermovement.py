"""Countermovement jumps: from upright standing, a switch-off and a switch-on per MTC.

A countermovement jump (CMJ) starts at rest in an upright standing posture (the heel
contact of :class:`~drake_jump.model.params.HeelContactParameters` carries part of the
weight), in static equilibrium with STIM at its standing levels STIM0. Each MTC is
then switched *off* (its STIM drops to a minimum level), the body sinks, and later
switched *on* (its STIM rises to maximal); both changes are instant or ramps at a
rate dSTIM/dt (Bobbert & Casius 2005, MSSE 37:440-446). The control is
:class:`CountermovementControl`; STIM(t) is
:func:`drake_jump.model.physics.countermovement_stimulation`, in the Diagram the
:class:`~drake_jump.sim.systems.CountermovementStimulation` controller.

>>> model = load_countermovement_model("revised")          # heel contact on
>>> control = CountermovementControl.create(off_times=[0.0] * 6, on_times=[0.25] * 6)
>>> result = simulate_countermovement(model, control)     # from the "standing" posture
>>> result.summary["apex_height_m"], result.summary["lowest_cm_height_m"]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_jump.model import physics
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES, ModelParameters, load_parameters
from drake_jump.sim.diagram import JumperDiagram, build_jumper_diagram
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.sim.simulation import (
    DEFAULT_ACCURACY,
    Model,
    SimulationResult,
    _collect,
    _initial_state,
    apex_height,
    check_ramp_rate,
    configure_simulator,
    set_initial_body_state,
)
from drake_jump.util.errors import InputError, NoTakeoffError

N = physics.N_MUSCLES
STANDING_POSTURE = "standing"
"""Name of the upright standing posture of the shipped parameter sets."""
DEFAULT_MINIMUM_STIMULATION = 0.0
"""STIM after a switch-off (Bobbert & Casius 2005 switch STIM "off")."""
COUNTERMOVEMENT_MAX_TIME = 2.0
"""s: a countermovement jump sinks before it pushes off (take-off ~0.4-0.9 s after the
first switch-off); one that has not left the floor by then never will."""
NO_TAKEOFF_PENALTY_M = 1.0
"""m: what an evaluator subtracts from the CM height at the time limit of a jump that
never left the floor, so that standing still (CM ~1.03 m) never beats a jump that does
(a squat jump's evaluators need no such thing: their start is low)."""
ENGINES = ("compiled", "diagram")
DEPTH_PENALTY = 10.0
"""m of apex per m: what an evaluator with a ``minimum_cm_height`` subtracts from the
apex for every metre the CM went below it (a soft constraint on the countermovement's
depth, steep enough that the optimum lies at or above the limit)."""


def constrained_apex(apex: float, lowest_cm: float, minimum_cm_height: float | None) -> float:
    """The apex (m) an optimiser sees: ``apex`` less :data:`DEPTH_PENALTY` times the
    depth (m) by which the CM went below ``minimum_cm_height`` (no limit: None).

    Why a limit: without one the optimal countermovement folds the model far beyond
    the squat postures its muscles were described for (hip 5 deg, knee 32 deg, CM
    0.38 m at dSTIM/dt 10/s) and stores the fall in the parallel elastic elements
    (20 kN in VAS and HAM), which MODEL.md 2.2 has only to prevent overextension."""
    if minimum_cm_height is None or lowest_cm >= minimum_cm_height:
        return apex
    return apex - DEPTH_PENALTY * (minimum_cm_height - lowest_cm)


def _times(values: Any, what: str) -> np.ndarray:
    """Six finite, non-negative times (s) from a sequence or a mapping by MTC."""
    if isinstance(values, Mapping):
        unknown = [k for k in values if k not in MUSCLE_NAMES]
        if unknown:
            raise InputError(f"{what}: unknown muscle {unknown[0]!r}")
        missing = [m for m in MUSCLE_NAMES if m not in values]
        if missing:
            raise InputError(f"{what}: missing {', '.join(missing)}")
        values = [values[m] for m in MUSCLE_NAMES]
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise InputError(f"{what}: expected 6 numbers (SOL..HAM), got {values!r}")
    if len(values) != N:
        raise InputError(f"{what}: expected 6 values (SOL..HAM), got {len(values)}")
    out = np.empty(N)
    for i, v in enumerate(values):
        name = MUSCLE_NAMES[i]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise InputError(f"{what} of {name}: {v!r} is not a number")
        if not math.isfinite(v):
            raise InputError(f"{what} of {name}: must be finite, got {v}")
        if v < 0:
            raise InputError(f"{what} of {name}: must be >= 0 s, got {v}")
        out[i] = float(v)
    return out


def check_levels(values: Any, what: str) -> np.ndarray:
    """Six STIM levels in [0, 1] from a number, a sequence or a mapping by MTC."""
    if isinstance(values, (int, float, np.floating)) and not isinstance(values, bool):
        values = [values] * N
    if isinstance(values, Mapping):
        missing = [m for m in MUSCLE_NAMES if m not in values]
        if missing or len(values) != N:
            raise InputError(f"{what}: expected the keys {', '.join(MUSCLE_NAMES)}")
        values = [values[m] for m in MUSCLE_NAMES]
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or len(values) != N:
        raise InputError(f"{what}: expected a number or 6 numbers (SOL..HAM), got {values!r}")
    out = np.empty(N)
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise InputError(f"{what} of {MUSCLE_NAMES[i]}: {v!r} is not a number")
        if not 0.0 <= float(v) <= 1.0:
            raise InputError(f"{what} of {MUSCLE_NAMES[i]}: must lie in [0, 1], got {v}")
        out[i] = float(v)
    return out


@dataclass(frozen=True)
class CountermovementControl:
    """The stimulation of a countermovement jump: two times per MTC and the rates.

    Build it with :meth:`create`, which checks every value (one-line InputError).
    """

    off_times: tuple[float, ...]
    """s, >= 0, per MTC (SOL..HAM): the switch-off, from STIM0 down to the minimum level."""
    on_times: tuple[float, ...]
    """s, >= the MTC's off time: the switch-on, up to maximal stimulation."""
    drop_rate: float = math.inf
    """dSTIM/dt after the switch-off, 1/s (> 0; inf: instant)."""
    rise_rate: float = math.inf
    """dSTIM/dt after the switch-on, 1/s (> 0; inf: instant)."""
    minimum_stimulation: tuple[float, ...] = (DEFAULT_MINIMUM_STIMULATION,) * N
    """STIM level a switch-off goes to, per MTC, in [0, 1]."""

    @classmethod
    def create(
        cls,
        off_times: Sequence[float] | Mapping[str, float],
        on_times: Sequence[float] | Mapping[str, float],
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
    ) -> CountermovementControl:
        """A checked control; ``rise_rate`` defaults to ``drop_rate`` (one dSTIM/dt).

        Raises InputError for a malformed value and for a switch-on before the
        switch-off of the same MTC."""
        off = _times(off_times, "switch-off time")
        on = _times(on_times, "switch-on time")
        for i, name in enumerate(MUSCLE_NAMES):
            if on[i] < off[i]:
                raise InputError(
                    f"inconsistent times of {name}: switch-on at {on[i]:g} s is before its "
                    f"switch-off at {off[i]:g} s"
                )
        drop = check_ramp_rate(drop_rate)
        rise = drop if rise_rate is None else check_ramp_rate(rise_rate)
        return cls(
            off_times=tuple(float(v) for v in off),
            on_times=tuple(float(v) for v in on),
            drop_rate=drop,
            rise_rate=rise,
            minimum_stimulation=tuple(
                float(v) for v in check_levels(minimum_stimulation, "minimum stimulation")
            ),
        )

    @classmethod
    def from_vector(cls, times: Sequence[float], **options: Any) -> CountermovementControl:
        """From twelve times: the six switch-off times, then the six switch-on times (s)."""
        t = np.asarray(times, dtype=float).ravel()
        if t.size != 2 * N:
            raise InputError(f"countermovement times: expected 12 values, got {t.size}")
        return cls.create(t[:N], t[N:], **options)

    def vector(self) -> np.ndarray:
        """The twelve times: off (SOL..HAM) then on (SOL..HAM), s."""
        return np.concatenate([self.off_times, self.on_times])

    def break_times(self, stim0: Sequence[float]) -> np.ndarray:
        """Sorted times at which STIM is not smooth, s: the switches and the ends of
        ramps (where a ramp reaches its level before the next switch)."""
        out = list(self.off_times) + list(self.on_times)
        s0, low = np.asarray(stim0, float), np.asarray(self.minimum_stimulation)
        for i in range(N):
            off, on = self.off_times[i], self.on_times[i]
            reached = off
            if math.isfinite(self.drop_rate):
                reached = off + abs(s0[i] - low[i]) / self.drop_rate
                if reached < on:
                    out.append(reached)
            if math.isfinite(self.rise_rate):
                if math.isinf(self.drop_rate):
                    level = low[i]
                else:
                    level = physics.move_toward(s0[i], low[i], self.drop_rate * (on - off))
                out.append(on + (1.0 - level) / self.rise_rate)
        return np.unique(np.array(out, dtype=float))

    def phases(self, t: float) -> np.ndarray:
        """The phase of each MTC for the steps that start at ``t`` (PHASE_HOLD/DROP/RISE)."""
        on = np.asarray(self.on_times) <= t
        off = np.asarray(self.off_times) <= t
        return np.where(
            on, physics.PHASE_RISE, np.where(off, physics.PHASE_DROP, physics.PHASE_HOLD)
        ).astype(float)

    def stimulation(self, t: float, stim0: Sequence[float]) -> np.ndarray:
        """STIM (6,) at time ``t`` (s), from the standing levels ``stim0``."""
        out = np.empty(N)
        physics.countermovement_stimulation(
            float(t),
            np.asarray(stim0, float),
            np.asarray(self.minimum_stimulation),
            np.asarray(self.off_times),
            np.asarray(self.on_times),
            self.drop_rate,
            self.rise_rate,
            np.zeros(N),
            out,
        )
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str = "control") -> CountermovementControl:
        """The control of a mapping in the format of :meth:`to_dict` (a result file's
        ``control``); InputError naming ``where`` if it is not one."""
        keys = (
            "off_times_s",
            "on_times_s",
            "drop_rate_per_s",
            "rise_rate_per_s",
            "minimum_stimulation",
        )
        if not isinstance(data, Mapping) or set(data) != set(keys):
            raise InputError(f"{where}: expected a mapping with the keys {', '.join(keys)}")
        try:
            return cls.create(
                data["off_times_s"],
                data["on_times_s"],
                drop_rate=data["drop_rate_per_s"],
                rise_rate=data["rise_rate_per_s"],
                minimum_stimulation=data["minimum_stimulation"],
            )
        except InputError as err:
            raise InputError(f"{where}: {err}") from None

    def to_dict(self) -> dict[str, Any]:
        def rate(r: float) -> float | str:
            return r if math.isfinite(r) else "inf"

        return {
            "off_times_s": dict(zip(MUSCLE_NAMES, self.off_times, strict=True)),
            "on_times_s": dict(zip(MUSCLE_NAMES, self.on_times, strict=True)),
            "drop_rate_per_s": rate(self.drop_rate),
            "rise_rate_per_s": rate(self.rise_rate),
            "minimum_stimulation": dict(zip(MUSCLE_NAMES, self.minimum_stimulation, strict=True)),
        }


# ----------------------------------------------------------------------------- models


def countermovement_parameters(parameters: ModelParameters | str = "revised") -> ModelParameters:
    """A parameter set (or its name) with the heel contact switched on."""
    if not isinstance(parameters, ModelParameters):
        parameters = load_parameters(parameters)
    return parameters.with_heel_contact(True)


def load_countermovement_model(
    name_or_path: str | ModelParameters = "revised", manipulations: Sequence[str] = ()
) -> Model:
    """A Model of a parameter set with the heel contact on (see
    :func:`countermovement_parameters`)."""
    return Model(countermovement_parameters(name_or_path), manipulations)


def standing_posture(model: Model) -> str | None:
    """The name of the model's standing posture (``standing``), or None (default posture)."""
    return STANDING_POSTURE if STANDING_POSTURE in model.parameters.postures else None


# ----------------------------------------------------------------------------- simulation


def set_countermovement_context(
    jumper: JumperDiagram, context, init: InitialState, control: CountermovementControl
) -> None:
    """Write time 0, the standing state at rest and the control into a root context."""
    set_initial_body_state(jumper, context, init)
    jumper.controller.set_control(
        jumper.controller.GetMyMutableContextFromRoot(context),
        control.off_times,
        control.on_times,
        control.drop_rate,
        control.rise_rate,
        init.stim0,
        control.minimum_stimulation,
    )


def advance_countermovement(
    jumper: JumperDiagram,
    context,
    simulator: Simulator,
    init: InitialState,
    control: CountermovementControl,
    max_time: float,
) -> bool:
    """Reset ``context`` to the start and simulate; True if the witness found take-off.

    As :func:`~drake_jump.sim.simulation.advance_to_takeoff`: the simulation stops exactly
    at every switch-off, switch-on and end of a ramp, and sets each MTC's phase for
    the steps that follow, so no step straddles a kink or jump of STIM.
    """
    set_countermovement_context(jumper, context, init, control)
    accuracy = simulator.get_integrator().get_target_accuracy()
    configure_simulator(simulator, context, accuracy)
    controller = jumper.controller
    controller_context = controller.GetMyMutableContextFromRoot(context)
    simulator.Initialize()
    breaks = [float(t) for t in control.break_times(init.stim0) if 0.0 < t < max_time]
    for t_break in [*breaks, max_time]:
        status = simulator.AdvanceTo(t_break)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            return True
        if t_break < max_time:
            controller.set_phase(controller_context, control.phases(t_break))
            simulator.Initialize()
    return False


@dataclass
class CountermovementResult(SimulationResult):
    """A countermovement jump, from standing at rest to take-off (or to ``max_time``
    for :func:`simulate_standing`). ``switch_times`` are the switch-on times and
    ``ramp_rate`` the rise rate; ``control`` holds everything."""

    control: CountermovementControl | None = None
    took_off: bool = True


def _prepare(model: Model, initial_state, posture) -> InitialState:
    if initial_state is None and posture is None:
        posture = standing_posture(model)
    return _initial_state(model, initial_state, posture)


def _run(model, control, init, max_time, accuracy) -> tuple[CountermovementResult, bool]:
    if not (isinstance(max_time, (int, float)) and math.isfinite(max_time) and max_time > 0):
        raise InputError(f"max_time: must be a positive number of seconds, got {max_time!r}")
    jumper, context, simulator = model.jumper_for("countermovement")
    configure_simulator(simulator, context, accuracy)
    for logger in jumper.loggers.values():
        logger.FindMutableLog(context).Clear()
    took_off = advance_countermovement(jumper, context, simulator, init, control, max_time)
    result = _collect(
        model,
        init,
        np.asarray(control.on_times),
        control.rise_rate,
        jumper,
        context,
        result_type=CountermovementResult,
        control=control,
        took_off=took_off,
    )
    result.summary.update(countermovement_summary(result))
    return result, took_off


def simulate_countermovement(
    model: Model,
    control: CountermovementControl,
    initial_state: InitialState | dict | None = None,
    posture: str | Sequence[float] | None = None,
    max_time: float = COUNTERMOVEMENT_MAX_TIME,
    accuracy: float = DEFAULT_ACCURACY,
) -> CountermovementResult:
    """Simulate a countermovement jump from rest to take-off on the model's Diagram.

    The start is ``initial_state`` or, when None, the static equilibrium of ``posture``
    (default: the set's ``standing`` posture, else its default posture); with the heel
    contact on, the heel carries its share of the weight there. Raises NoTakeoffError
    when the jump has not left the floor by ``max_time``.
    """
    if not isinstance(control, CountermovementControl):
        raise InputError(f"control: expected a CountermovementControl, got {control!r}")
    init = _prepare(model, initial_state, posture)
    result, took_off = _run(model, control, init, max_time, accuracy)
    if not took_off:
        raise NoTakeoffError(
            f"no take-off within {max_time} s (switch-off {list(control.off_times)}, "
            f"switch-on {list(control.on_times)}): the vertical ground force stayed positive"
        )
    return result


def simulate_standing(
    model: Model,
    duration: float = 1.0,
    posture: str | Sequence[float] | None = None,
    accuracy: float = DEFAULT_ACCURACY,
) -> CountermovementResult:
    """Stand at rest for ``duration`` s with STIM at the equilibrium levels throughout
    (every switch after the end): the test of a standing equilibrium."""
    init = _prepare(model, None, posture)
    later = [2.0 * duration + 1.0] * N
    control = CountermovementControl.create(later, later)
    result, _ = _run(model, control, init, duration, accuracy)
    return result


# ----------------------------------------------------------------------------- analysis


def lowest_cm(result: SimulationResult) -> tuple[int, float, float]:
    """(sample index, time s, height m) of the lowest CM position before take-off."""
    k = int(np.argmin(result.cm_position[:, 1]))
    return k, float(result.time[k]), float(result.cm_position[k, 1])


def start_of_shortening(result: SimulationResult) -> np.ndarray:
    """Per MTC, the sample index from which its CE shortens without interruption until
    the end of the push-off (the start of its final shortening), (6,) int."""
    v = result.ce_velocity
    out = np.zeros(N, dtype=int)
    for i in range(N):
        lengthening = np.flatnonzero(v[:, i] >= 0.0)
        out[i] = min(int(lengthening[-1]) + 1, v.shape[0] - 1) if lengthening.size else 0
    return out


def countermovement_summary(result: CountermovementResult) -> dict[str, Any]:
    """The summary keys a countermovement jump adds to :func:`~drake_jump.sim.simulation.summarize`."""
    k, t_low, z_low = lowest_cm(result)
    start = start_of_shortening(result)
    keyed = lambda values: {m: float(v) for m, v in zip(MUSCLE_NAMES, values, strict=True)}  # noqa: E731
    return {
        "jump": "countermovement",
        "took_off": bool(result.took_off),
        "control": result.control.to_dict(),
        "lowest_cm_height_m": z_low,
        "lowest_cm_time_s": t_low,
        "countermovement_depth_m": float(result.cm_position[0, 1] - z_low),
        "active_state_at_lowest_cm": keyed(result.active_state[k]),
        "start_of_shortening_s": keyed(result.time[start]),
        "active_state_at_start_of_shortening": keyed(result.active_state[start, np.arange(N)]),
    }


# ----------------------------------------------------------------------------- evaluators


class CountermovementDiagramEvaluator:
    """Apex heights of countermovement jumps on the model's Diagram (no loggers).

    Called with twelve times (off SOL..HAM, on SOL..HAM; s) and the initial state;
    the rates and minimum levels are fixed at construction.
    """

    def __init__(
        self,
        model: Model,
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
        accuracy: float = DEFAULT_ACCURACY,
        max_time: float = COUNTERMOVEMENT_MAX_TIME,
        minimum_cm_height: float | None = None,
    ) -> None:
        self.model = model
        self.options = {
            "drop_rate": drop_rate,
            "rise_rate": rise_rate,
            "minimum_stimulation": minimum_stimulation,
        }
        self.minimum_cm_height = minimum_cm_height
        self.jumper = build_jumper_diagram(
            model.parameters, log=False, stimulation="countermovement"
        )
        self.context = self.jumper.diagram.CreateDefaultContext()
        self.simulator = Simulator(self.jumper.diagram, self.context)
        configure_simulator(self.simulator, self.context, accuracy)
        self.max_time = max_time
        self.lowest_cm_height_m = math.inf
        """Lowest CM height (m) of the last jump, over its integrator steps."""
        plant = self.jumper.plant

        def monitor(root_context):
            z = plant.CalcCenterOfMassPositionInWorld(plant.GetMyContextFromRoot(root_context))[2]
            self.lowest_cm_height_m = min(self.lowest_cm_height_m, float(z))
            return EventStatus.DidNothing()

        self.simulator.set_monitor(monitor)

    def __call__(self, times: Sequence[float], initial_state: InitialState) -> JumpOutcome:
        control = CountermovementControl.from_vector(times, **self.options)
        self.lowest_cm_height_m = math.inf
        took_off = advance_countermovement(
            self.jumper, self.context, self.simulator, initial_state, control, self.max_time
        )
        plant = self.jumper.plant
        pc = plant.GetMyContextFromRoot(self.context)
        z = plant.CalcCenterOfMassPositionInWorld(pc)[2]
        vz = plant.CalcCenterOfMassTranslationalVelocityInWorld(pc)[2]
        if not took_off:
            return JumpOutcome(float(z) - NO_TAKEOFF_PENALTY_M, math.inf, False)
        apex = constrained_apex(apex_height(z, vz), self.lowest_cm_height_m, self.minimum_cm_height)
        return JumpOutcome(apex, self.context.get_time(), True)


def make_countermovement_evaluator(model: Model, engine: str = "compiled", **options: Any):
    """A countermovement evaluator of ``model`` on the named engine (one of
    :data:`ENGINES`): called with twelve times and the initial state, it returns a
    :class:`~drake_jump.sim.evaluator.JumpOutcome`. ``options``: ``drop_rate``,
    ``rise_rate``, ``minimum_stimulation`` and the engine's tolerances."""
    if engine == "diagram":
        return CountermovementDiagramEvaluator(model, **options)
    if engine == "compiled":
        from drake_jump.fast.compiled import CompiledCountermovementEvaluator

        return CompiledCountermovementEvaluator(model, **options)
    raise InputError(f"unknown engine {engine!r}: use one of {', '.join(ENGINES)}")


__all__ = [
    "CountermovementControl",
    "CountermovementDiagramEvaluator",
    "CountermovementResult",
    "advance_countermovement",
    "constrained_apex",
    "countermovement_parameters",
    "countermovement_summary",
    "load_countermovement_model",
    "make_countermovement_evaluator",
    "lowest_cm",
    "simulate_countermovement",
    "simulate_standing",
    "start_of_shortening",
]
