"""What the explorer computes: the state of its controls, checked, and the jump of a state
on the compiled engine, with the time series the page plots.

An :class:`ExploreState` is what the page's controls say: per MTC factors of F_max,
l_CE,opt and SE compliance, the six switch times, the parameter set, the start posture
(a named posture or a squat depth), the STIM rise rate, monoarticular GAS and one leg.
:func:`check_state` turns the raw values of the page into a state, or into the list of
reasons why not (a value out of its range is never sent to the model).

A state is a parameter set plus manipulation strings (:meth:`ExploreState.manipulations`,
the strings of a study file's condition), so what the page shows is what
``drake_jump.simulate`` and ``drake-jump study`` give for the same condition.

:class:`JumpEngine` simulates a state in a few milliseconds: one skeleton (plant and
compiled module) per parameter set and leg count, built once; the muscles' parameters
packed per state; the start's static equilibrium cached per state; and the compiled
Dormand-Prince integrator of :mod:`drake_jump.fast.integrator_template` keeps its
accepted steps (:class:`~drake_jump.fast.integrator.StepTrace`) and the generated
module's ``series`` gives the time series at them, so the page has the time series
without the Diagram's 150 ms.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from drake_jump.control.switch_time import (
    DEFAULT_LOWER_S,
    DEFAULT_UPPER_S,
    RUN_A_SWITCH_TIMES,
    SwitchTimeControl,
)
from drake_jump.fast import integrator as core
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.fast.integrator import WCE, WMTC, State, StepTrace
from drake_jump.model import physics
from drake_jump.model.equilibrium import solve_equilibrium
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.model.params import MUSCLE_NAMES, SEGMENT_NAMES, load_parameters
from drake_jump.model.posture import squat_depth_posture
from drake_jump.model.skeleton import GRAVITY, apex_height, effective_energy
from drake_jump.sim.model import Model, manipulated_model
from drake_jump.util.errors import InputError

MUSCLES = MUSCLE_NAMES
PARAMETER_SETS = ("revised", "original")
DEPTH = "depth"
"""The posture choice that means a squat depth
(:func:`~drake_jump.model.posture.squat_depth_posture`)."""

RANGES: dict[str, tuple[float, float]] = {
    "fmax": (0.25, 4.0),
    "lce_opt": (0.5, 2.0),
    "compliance": (0.25, 4.0),
    "switch": (DEFAULT_LOWER_S, DEFAULT_UPPER_S),
    "depth": (0.5, 1.5),
    "ramp_rate": (1.0, 1e4),
}
"""Allowed range of each kind of control (factors; s; depth; 1/s)."""
LABELS = {
    "fmax": "F_max factor",
    "lce_opt": "l_CE,opt factor",
    "compliance": "SE compliance factor",
    "switch": "switch time (s)",
    "depth": "squat depth",
    "ramp_rate": "STIM rise rate (1/s)",
}
MAX_RECORDED_STEPS = 20_000
"""Accepted steps a recorded jump may take; more ends it (the page says so)."""
CACHE_SIZE = 256


@dataclass(frozen=True)
class ExploreState:
    """What the explorer's controls say (factors relative to the parameter set)."""

    parameter_set: str = "revised"
    """A set's name (``revised``, ``original``) or a parameter file."""
    fmax: tuple[float, ...] = (1.0,) * 6
    lce_opt: tuple[float, ...] = (1.0,) * 6
    compliance: tuple[float, ...] = (1.0,) * 6
    switch_times: tuple[float, ...] = RUN_A_SWITCH_TIMES
    """s, SOL..HAM."""
    posture: str = "squat"
    """A named posture of the set, or :data:`DEPTH`."""
    depth: float = 1.0
    ramp_rate: float = math.inf
    monoarticular_gas: bool = False
    one_leg: bool = False

    def skeleton_manipulations(self) -> list[str]:
        """The manipulations that change the skeleton (a plant of its own)."""
        return ["one-leg"] if self.one_leg else []

    def muscle_manipulations(self) -> list[str]:
        """The manipulations of the muscles (F_max, l_CE,opt, SE compliance)."""
        out = []
        for i, m in enumerate(MUSCLES):
            if self.fmax[i] != 1.0:
                out.append(f"strengthen:{m}:{self.fmax[i]:g}")
            if self.compliance[i] != 1.0:
                out.append(f"tendon-compliance:{m}:{self.compliance[i]:g}")
            if self.lce_opt[i] != 1.0:
                out.append(f"scale:muscles.{m}.optimal_ce_length={self.lce_opt[i]:g}")
        return out

    def posture_manipulation(self) -> str:
        return (
            f"posture:depth={self.depth:g}" if self.posture == DEPTH else f"posture:{self.posture}"
        )

    def manipulations(self) -> list[str]:
        """The manipulation strings of this state (a study condition's ``manipulations``)."""
        out = self.skeleton_manipulations() + self.muscle_manipulations()
        out.append(self.posture_manipulation())
        if self.monoarticular_gas:
            out.append("monoarticular-gas")
        if math.isfinite(self.ramp_rate):
            out.append(f"ramp-rate:{self.ramp_rate:g}")
        return out

    def control(self) -> SwitchTimeControl:
        return SwitchTimeControl.create(self.switch_times, self.ramp_rate)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["ramp_rate"] = None if math.isinf(self.ramp_rate) else self.ramp_rate
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ExploreState:
        state, errors = check_state(values)
        if state is None:
            raise InputError("; ".join(errors))
        return state


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, str):
        value = value.strip()
        if not value:
            return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def check_value(kind: str, value: Any, label: str) -> tuple[float | None, str | None]:
    """(value, None) for a number within ``RANGES[kind]``, else (None, the reason)."""
    lo, hi = RANGES[kind]
    x = _number(value)
    if x is None:
        return None, f"{label}: {value!r} is not a number (allowed {lo:g} to {hi:g})"
    if not lo <= x <= hi:
        return None, f"{label}: {x:g} is out of range (allowed {lo:g} to {hi:g})"
    return x, None


def check_state(
    values: Mapping[str, Any], parameter_sets: Sequence[str] = PARAMETER_SETS
) -> tuple[ExploreState | None, list[str]]:
    """The state the raw page values describe, or None and every reason it is refused.

    ``values`` has the keys of :class:`ExploreState`; per-MTC entries are sequences of six
    (SOL..HAM); ``ramp_rate`` None, empty or ``inf`` means an instant rise."""
    errors: list[str] = []
    default = ExploreState()
    out: dict[str, Any] = {}
    for key, kind in (("fmax", "fmax"), ("lce_opt", "lce_opt"), ("compliance", "compliance")):
        raw = values.get(key, getattr(default, key))
        if not isinstance(raw, list | tuple) or len(raw) != len(MUSCLES):
            errors.append(f"{LABELS[kind]}: expected six values")
            continue
        pairs = zip(MUSCLES, raw, strict=True)
        checked = [check_value(kind, v, f"{m} {LABELS[kind]}") for m, v in pairs]
        errors += [e for _, e in checked if e]
        out[key] = tuple(v for v, _ in checked)
    raw = values.get("switch_times", default.switch_times)
    if not isinstance(raw, list | tuple) or len(raw) != len(MUSCLES):
        errors.append("switch times: expected six values")
    else:
        pairs = zip(MUSCLES, raw, strict=True)
        checked = [check_value("switch", v, f"{m} {LABELS['switch']}") for m, v in pairs]
        errors += [e for _, e in checked if e]
        out["switch_times"] = tuple(v for v, _ in checked)
    pset = values.get("parameter_set", default.parameter_set)
    if not isinstance(pset, str) or pset not in parameter_sets:
        errors.append(f"parameter set: {pset!r} is not one of {', '.join(parameter_sets)}")
    out["parameter_set"] = pset
    posture = values.get("posture", default.posture)
    if not isinstance(posture, str) or not posture:
        errors.append(f"posture: {posture!r} is not a posture name")
    out["posture"] = posture
    if posture == DEPTH:
        depth, err = check_value("depth", values.get("depth", 1.0), LABELS["depth"])
        if err:
            errors.append(err)
        out["depth"] = depth
    rate = values.get("ramp_rate")
    if rate is None or (isinstance(rate, str) and rate.strip().lower() in ("", "inf")):
        out["ramp_rate"] = math.inf
    else:
        r, err = check_value("ramp_rate", rate, LABELS["ramp_rate"])
        if err:
            errors.append(err + "; leave it empty for an instant rise")
        out["ramp_rate"] = r
    out["monoarticular_gas"] = bool(values.get("monoarticular_gas", False))
    out["one_leg"] = bool(values.get("one_leg", False))
    if errors:
        return None, errors
    return replace(default, **out), []


# ----------------------------------------------------------------------------- the jump


@dataclass
class JumpView:
    """One jump of a state, as the page shows it."""

    state: ExploreState
    took_off: bool
    apex_height_m: float
    initial_cm_height_m: float
    rise_m: float
    takeoff_time_s: float
    efficacy_ratio: float
    mtc_work_J: np.ndarray
    ce_work_J: np.ndarray
    time: np.ndarray
    """s, (n,): the accepted steps, take-off last."""
    stim: np.ndarray
    """(n, 6)."""
    active_state: np.ndarray
    ce_force: np.ndarray
    """N, (n, 6)."""
    ce_velocity: np.ndarray
    """m/s, (n, 6), positive = lengthening."""
    ce_length: np.ndarray
    """m, (n, 6)."""
    vertical_grf: np.ndarray
    """N, (n,)."""
    q: np.ndarray
    """(n, 4) joint positions of the plant."""
    body_weight_N: float
    takeoff_cm_velocity_m_s: tuple[float, float] = (0.0, 0.0)
    """(x, z) at take-off."""
    simulation_s: float = 0.0
    note: str = ""
    frames: dict[str, Any] = field(default_factory=dict)

    @property
    def se_work_J(self) -> np.ndarray:
        return self.mtc_work_J - self.ce_work_J

    def summary(self) -> dict[str, Any]:
        return {
            "apex_height_m": self.apex_height_m,
            "rise_m": self.rise_m,
            "takeoff_time_s": self.takeoff_time_s,
            "efficacy_ratio": self.efficacy_ratio,
            "initial_cm_height_m": self.initial_cm_height_m,
            "took_off": self.took_off,
            "mtc_work_J": dict(zip(MUSCLES, map(float, self.mtc_work_J), strict=True)),
            "ce_work_J": dict(zip(MUSCLES, map(float, self.ce_work_J), strict=True)),
            "se_work_J": dict(zip(MUSCLES, map(float, self.se_work_J), strict=True)),
            "total_mtc_work_J": float(self.mtc_work_J.sum()),
        }


def _cm_horizontal_velocity(terms, heel_point: np.ndarray, y: np.ndarray) -> float:
    """m/s: the CM's horizontal velocity in state ``y`` (the compiled skeleton terms)."""
    m, h, cm = np.empty((4, 4)), np.empty(4), np.empty(2)
    jac, bias, heel = np.empty((2, 4)), np.empty(2), np.empty(5)
    terms(y[:4], y[4:8], heel_point, m, h, cm, jac, bias, heel)
    return float(jac[0] @ y[4:8])


class _Skeleton:
    """A parameter set's plant and compiled evaluator (shared by every state on it)."""

    def __init__(self, parameters) -> None:

        self.parameters = parameters
        self.model = Model(parameters)
        self.evaluator = CompiledEvaluator(self.model)
        self.gravity: dict[tuple[float, ...], np.ndarray] = {}
        self.depths: dict[float, tuple[float, ...]] = {}
        plant = self.model.plant
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.bodies = [plant.GetBodyByName(n) for n in SEGMENT_NAMES]
        hat = SEGMENT_NAMES.index("hat")
        self.hat_length = float(self.model.jumper.skeleton.segment_lengths[hat])
        self.lock = threading.Lock()

    def generalized_gravity(self, phi: tuple[float, ...]) -> np.ndarray:
        if phi not in self.gravity:
            self.gravity[phi] = self.model.gravity_generalized_forces(phi)
        return self.gravity[phi]

    def depth_posture(self, depth: float) -> tuple[float, ...]:
        if depth not in self.depths:
            self.depths[depth] = tuple(squat_depth_posture(self.parameters, depth))
        return self.depths[depth]

    def joint_points(self, q: np.ndarray) -> np.ndarray:
        """Toe, ankle, knee, hip and top of HAT (x, z), m, (n, 5, 2), of positions q (n, 4)."""
        out = np.zeros((len(q), 5, 2))
        top = np.array([self.hat_length, 0.0, 0.0])
        for k, qk in enumerate(q):
            self.plant.SetPositions(self.context, qk)
            for i, body in enumerate(self.bodies):
                pose = body.EvalPoseInWorld(self.context)
                out[k, i] = pose.translation()[[0, 2]]
            out[k, 4] = pose.multiply(top)[[0, 2]]
        return out

    def cm_points(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros((len(q), 2))
        for k, qk in enumerate(q):
            self.plant.SetPositions(self.context, qk)
            out[k] = self.plant.CalcCenterOfMassPositionInWorld(self.context)[[0, 2]]
        return out


class JumpEngine:
    """Jumps of explorer states, a few milliseconds each once a state's skeleton and
    equilibrium are known (thread-safe: the caches are locked, the jumps are not)."""

    def __init__(self, extra_sets: Sequence[str] = ()) -> None:
        self.parameter_sets = tuple(PARAMETER_SETS) + tuple(
            s for s in extra_sets if s not in PARAMETER_SETS
        )
        self._skeletons: dict[tuple, _Skeleton] = {}
        self._equilibria: OrderedDict[tuple, Any] = OrderedDict()
        self._lock = threading.RLock()

    def check(self, values: Mapping[str, Any]) -> tuple[ExploreState | None, list[str]]:
        return check_state(values, self.parameter_sets)

    def skeleton(self, state: ExploreState) -> _Skeleton:
        key = (state.parameter_set, state.one_leg)
        with self._lock:
            if key not in self._skeletons:
                params = load_parameters(state.parameter_set)
                if state.one_leg:
                    params = apply_manipulations(params, ["one-leg"]).parameters
                self._skeletons[key] = _Skeleton(params)
            return self._skeletons[key]

    def postures(self, parameter_set: str) -> list[str]:
        return list(self.skeleton(ExploreState(parameter_set=parameter_set)).parameters.postures)

    def start(self, state: ExploreState):
        """(skeleton, parameters, initial state) of a state; InputError,
        ParameterError or EquilibriumError for one the model refuses."""

        sk = self.skeleton(state)
        if state.posture == DEPTH:
            with sk.lock:
                phi = sk.depth_posture(state.depth)
            posture = "posture:" + ",".join(repr(float(v)) for v in phi)
            name = f"depth={state.depth:g}"
        else:
            if state.posture not in sk.parameters.postures:
                raise InputError(
                    f"posture {state.posture!r}: the set has {', '.join(sk.parameters.postures)}"
                )
            phi = tuple(sk.parameters.postures[state.posture])
            posture, name = f"posture:{state.posture}", state.posture
        strings = state.muscle_manipulations() + [posture]
        if state.monoarticular_gas:
            strings.append("monoarticular-gas")
        key = (state.parameter_set, state.one_leg, tuple(strings))
        with self._lock:
            cached = self._equilibria.get(key)
            if cached is not None:
                self._equilibria.move_to_end(key)
                return sk, cached[0], cached[1]
        applied = apply_manipulations(sk.parameters, strings)
        with sk.lock:
            gravity = sk.generalized_gravity(tuple(float(v) for v in phi))
        init = solve_equilibrium(applied.parameters, phi, gravity, name)
        with self._lock:
            self._equilibria[key] = (applied.parameters, init)
            while len(self._equilibria) > CACHE_SIZE:
                self._equilibria.popitem(last=False)
        return sk, applied.parameters, init

    def jump(self, state: ExploreState, frames: int = 8) -> JumpView:
        """The jump of ``state`` to take-off, with its time series and ``frames`` stick
        figures (equally spaced in time, the last at take-off)."""
        import time as _time

        sk, params, init = self.start(state)
        control = state.control()
        t0 = _time.perf_counter()
        ev = sk.evaluator
        table, const = physics.pack(params)
        args = ev.args(control, init)._replace(table=table, const=const)
        y0 = ev.initial_vector(init, const)
        with sk.lock:
            module = ev.compiled(control.kernel)
        trace = StepTrace.empty(MAX_RECORDED_STEPS)
        takeoff = ev.takeoff(control, init, trace, args)
        code = core.TOOK_OFF if takeoff.took_off else core.TIME_LIMIT
        y = takeoff.state
        t_end = takeoff.time_s if takeoff.took_off else control.max_time_s
        n = min(int(trace.count[0]), MAX_RECORDED_STEPS - 1) + 1
        ts, ys = np.empty(n), np.empty((n, State.SIZE))
        stims, outs = np.empty((n, 6)), np.empty((n, 6, physics.N_OUTPUTS))
        fzs = np.empty(n)
        if trace.count[0] <= MAX_RECORDED_STEPS:
            module.series(trace, y, t_end, args, ts, ys, stims, outs, fzs)
        else:  # too many steps to keep: the jump's numbers without its series
            n = 0
        z0, vz0 = ev._cm_height_velocity(module.skeleton_terms, y0)
        z1, vz1 = ev._cm_height_velocity(module.skeleton_terms, y)
        vx1 = _cm_horizontal_velocity(module.skeleton_terms, ev.heel_point, y)
        took_off = code == 0
        mass = ev.mass
        work = y[WMTC : WMTC + 6].copy()
        total = float(work.sum())
        gain = effective_energy(mass, z1, vz1) - effective_energy(mass, z0, vz0)
        apex = apex_height(z1, vz1) if took_off else z1
        elapsed = _time.perf_counter() - t0
        lopt = table[:, physics.LCE_OPT]
        view = JumpView(
            state=state,
            took_off=took_off,
            apex_height_m=float(apex),
            initial_cm_height_m=float(z0),
            rise_m=float(apex - z0),
            takeoff_time_s=float(t_end) if took_off else math.inf,
            efficacy_ratio=float(gain / total) if total > 0 else 0.0,
            mtc_work_J=work,
            ce_work_J=y[WCE : WCE + 6].copy(),
            time=ts[:n].copy(),
            stim=stims[:n].copy(),
            active_state=outs[:n, :, physics.OUT_Q].copy(),
            ce_force=outs[:n, :, physics.OUT_F_CE].copy(),
            ce_velocity=outs[:n, :, physics.OUT_V_CE].copy(),
            ce_length=ys[:n, State.LCE : State.LCE + 6] * lopt,
            vertical_grf=fzs[:n].copy(),
            q=ys[:n, :4].copy(),
            body_weight_N=float(mass * GRAVITY),
            takeoff_cm_velocity_m_s=(float(vx1), float(vz1)),
            simulation_s=elapsed,
            note="" if took_off else "no take-off within the time limit",
        )
        if n:
            at = np.linspace(0.0, view.time[-1], frames)
            idx = np.searchsorted(view.time, at).clip(0, n - 1)
            idx[-1] = n - 1
            with sk.lock:
                points = sk.joint_points(view.q[idx])
                cms = sk.cm_points(view.q[idx])
            view.frames = {
                "time": view.time[idx],
                "points": points,
                "cm": cms,
                "grf": view.vertical_grf[idx],
            }
        return view

    def simulation_model(self, state: ExploreState):
        """The Model and posture ``drake_jump.simulate`` and ``optimize`` take for ``state``
        (the public path: :func:`~drake_jump.sim.model.manipulated_model`)."""

        applied = apply_manipulations(load_parameters(state.parameter_set), state.manipulations())
        return manipulated_model(applied), applied.settings.posture_name
