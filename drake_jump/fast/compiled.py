"""The fast path: the jumper's right-hand side compiled from the MultibodyPlant.

Nothing of the skeleton is written by hand here. The plant built from the SDF is
converted to its symbolic form (``plant.ToSymbolic()``); its mass matrix, bias and
gravity terms and the CM kinematics are evaluated symbolically at symbolic q and v,
turned into SymPy, reduced by common-subexpression elimination and printed as a numba
function. That function, the muscles' kernel (:mod:`drake_jump.model.physics`, shared with
the Diagram) and a compiled Dormand-Prince integrator with exact take-off location
(:mod:`drake_jump.fast.integrator`) simulate a push-off in about a millisecond.

The generated module is written to a cache folder (``$DRAKE_JUMP_CACHE``, default
``~/.cache/drake_jump``) named by the hash of its source, so numba's on-disk cache
makes later processes start fast. The tests check this path against the Diagram.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pydrake.symbolic as sym
import sympy
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from sympy.printing.pycode import PythonCodePrinter

from drake_jump.control.countermovement import (
    COUNTERMOVEMENT_MAX_TIME,
    NO_TAKEOFF_PENALTY_M,
    CountermovementControl,
    constrained_apex,
)
from drake_jump.fast import integrator as core
from drake_jump.model import physics
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.model.skeleton import GRAVITY, posture_to_positions, total_mass
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.sim.simulation import DEFAULT_MAX_TIME, Model, apex_height

DEFAULT_RTOL = 1e-6
"""Relative tolerance of the compiled integrator: apex within 0.01 mm of a run at
1e-10 (benchmarks/bench_simulate.py)."""
DEFAULT_ATOL = 1e-8

_STATE_SCALE = np.concatenate([np.ones(20), np.full(12, 100.0)])
"""Absolute-tolerance scale per state: work integrals (J) are ~100 times larger."""


HEEL_FUNCTION = "skeleton_heel_terms"
"""Name of the generated function with the heel kinematics (see generate_skeleton_source)."""


def generate_skeleton_source(plant: MultibodyPlant, heel: bool = False) -> str:
    """Python/numba source of ``skeleton_terms(q, v, M, h, cm, jac, bias)`` for ``plant``.

    The expressions are the plant's own: CalcMassMatrix, CalcBiasTerm,
    CalcGravityGeneralizedForces, CalcCenterOfMassPositionInWorld and the CM Jacobian
    and bias acceleration, evaluated on ``plant.ToSymbolic()``.

    With ``heel`` the function is ``skeleton_heel_terms(q, v, heel_point, M, h, cm, jac,
    bias, heel)``: it also takes a point of the foot (``heel_point``: x, z in the foot
    frame, m) and writes its height above the floor (``heel[0]``, m) and the vertical
    row of its translational Jacobian (``heel[1:]``, m/rad), from the symbolic plant's
    CalcPointsPositions and CalcJacobianTranslationalVelocity at a symbolic point.
    """
    nq = plant.num_positions()
    sp = plant.ToSymbolic()
    ctx = sp.CreateDefaultContext()
    q = sym.MakeVectorVariable(nq, "q")
    v = sym.MakeVectorVariable(nq, "v")
    sp.SetPositions(ctx, q)
    sp.SetVelocities(ctx, v)
    world = sp.world_frame()
    mass_matrix = sp.CalcMassMatrix(ctx)
    gravity, coriolis = sp.CalcGravityGeneralizedForces(ctx), sp.CalcBiasTerm(ctx)
    h = [gravity[i] - coriolis[i] for i in range(nq)]
    cm = sp.CalcCenterOfMassPositionInWorld(ctx)
    jac = sp.CalcJacobianCenterOfMassTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, world, world
    )
    bias = sp.CalcBiasCenterOfMassTranslationalAcceleration(
        ctx, JacobianWrtVariable.kV, world, world
    )
    memo: dict = {}
    for i in range(nq):
        for var, name in ((q[i], f"q{i}"), (v[i], f"v{i}")):
            s = sympy.Symbol(name, real=True)
            memo[var.get_id()] = s
            memo[s] = var
    heel_targets: list[tuple[str, object]] = []
    if heel:
        foot = sp.GetBodyByName("foot").body_frame()
        point = sym.MakeVectorVariable(2, "heel")
        p_foot = np.array(
            [[sym.Expression(point[0])], [sym.Expression(0.0)], [sym.Expression(point[1])]]
        )
        p_world = sp.CalcPointsPositions(ctx, foot, p_foot, world)
        jac_heel = sp.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, foot, p_foot, world, world
        )
        heel_targets.append(("heel[0]", p_world[2, 0]))
        heel_targets += [(f"heel[{1 + i}]", jac_heel[2, i]) for i in range(nq)]
        for i, name in enumerate(("hx", "hz")):
            s = sympy.Symbol(name, real=True)
            memo[point[i].get_id()] = s
            memo[s] = point[i]
    targets: list[tuple[str, object]] = []
    for i in range(nq):
        for j in range(nq):
            targets.append((f"M[{i}, {j}]", mass_matrix[i, j]))
    targets += [(f"h[{i}]", h[i]) for i in range(nq)]
    targets += [("cm[0]", cm[0]), ("cm[1]", cm[2])]
    for row, axis in ((0, 0), (1, 2)):
        targets += [(f"jac[{row}, {i}]", jac[axis, i]) for i in range(nq)]
    targets += [("bias[0]", bias[0]), ("bias[1]", bias[2])]
    targets += heel_targets

    def to_sympy(e):
        if isinstance(e, sym.Expression):
            return sympy.sympify(sym.to_sympy(e, memo=memo))
        return sympy.Float(float(e))

    exprs = [to_sympy(e) for _, e in targets]
    replacements, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("t"))
    printer = PythonCodePrinter({"fully_qualified_modules": True})
    lines = [
        '"""Generated by drake_jump.fast.compiled from a MultibodyPlant: do not edit."""',
        "import math",
        "",
        "import numba",
        "",
        "",
        "@numba.njit(cache=True, nogil=True)",
        f"def {HEEL_FUNCTION}(q, v, heel_point, M, h, cm, jac, bias, heel):"
        if heel
        else "def skeleton_terms(q, v, M, h, cm, jac, bias):",
    ]
    lines += [f"    q{i} = q[{i}]" for i in range(nq)]
    lines += [f"    v{i} = v[{i}]" for i in range(nq)]
    if heel:
        lines += ["    hx = heel_point[0]", "    hz = heel_point[1]"]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in replacements]
    lines += [
        f"    {name} = {printer.doprint(e)}" for (name, _), e in zip(targets, reduced, strict=True)
    ]
    return "\n".join(lines) + "\n"


def cache_directory() -> Path:
    """Folder of the generated modules (``$DRAKE_JUMP_CACHE`` or ``~/.cache/drake_jump``)."""
    root = os.environ.get("DRAKE_JUMP_CACHE") or Path.home() / ".cache" / "drake_jump"
    path = Path(root) / "compiled"
    path.mkdir(parents=True, exist_ok=True)
    return path


_LOADED: dict[str, object] = {}


def load_skeleton_terms(plant: MultibodyPlant, heel: bool = False):
    """The compiled ``skeleton_terms`` of ``plant`` (generated, written, imported once);
    with ``heel`` its ``skeleton_heel_terms`` (see :func:`generate_skeleton_source`)."""
    source = generate_skeleton_source(plant, heel=heel)
    digest = hashlib.sha256(source.encode()).hexdigest()[:16]
    if digest in _LOADED:
        return _LOADED[digest]
    path = cache_directory() / f"skeleton_{digest}.py"
    if not path.exists() or path.read_text() != source:
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)
    name = f"drake_jump_generated_skeleton_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    function = getattr(module, HEEL_FUNCTION if heel else "skeleton_terms")
    _LOADED[digest] = function
    return function


@dataclass(frozen=True)
class CompiledTakeoff:
    """State at take-off from the compiled path."""

    took_off: bool
    time_s: float
    cm_height_m: float
    cm_vertical_velocity_m_s: float
    apex_height_m: float
    mtc_work_J: np.ndarray
    ce_work_J: np.ndarray
    state: np.ndarray
    evaluations: int
    lowest_cm_height_m: float | None = None
    """m, over the accepted steps (countermovement path only)."""


class CompiledEvaluator:
    """Apex heights of a Model's jumps on the compiled path (same call as the Diagram's
    :class:`~drake_jump.sim.evaluator.DiagramEvaluator`).

    With the heel contact on, a squat jump runs on the countermovement path
    (:class:`CompiledCountermovementEvaluator`, which has the heel) as the special
    case whose switch-off and switch-on coincide and whose minimum level is STIM0:
    STIM is then STIM0 up to the switch and ``min(1, STIM0 + r (t - t_switch))`` after,
    the same numbers as :func:`~drake_jump.model.physics.stimulation`.
    """

    def __init__(
        self,
        model: Model,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        max_time: float = DEFAULT_MAX_TIME,
    ) -> None:
        self.model = model
        plant = model.jumper.plant
        self.terms = load_skeleton_terms(plant)
        self.table, self.const = physics.pack(model.parameters)
        self.mass = total_mass(plant)
        self.rtol, self.atol, self.max_time = rtol, atol, max_time
        self._with_heel = None
        if model.parameters.heel_contact.enabled:
            self._with_heel = CompiledCountermovementEvaluator(
                model, rtol=rtol, atol=atol, max_time=max_time
            )

    def initial_vector(self, init: InitialState) -> np.ndarray:
        """The 32-state vector at rest in ``init``."""
        y = np.zeros(core.N_STATES)
        y[core.Q : core.Q + 4] = posture_to_positions(init.posture_phi)
        y[core.GAMMA : core.GAMMA + 6] = np.asarray(init.gamma0) / self.const[physics.HATZE_C]
        y[core.LCE : core.LCE + 6] = init.lce_rel0
        return y

    def takeoff(
        self, switch_times, initial_state: InitialState, ramp_rate: float = math.inf
    ) -> CompiledTakeoff:
        """Integrate to take-off and return the state there."""
        ts = np.asarray(switch_times, dtype=float)
        stim0 = np.asarray(initial_state.stim0, dtype=float)
        if self._with_heel is not None:
            control = CountermovementControl.create(
                ts, ts, drop_rate=math.inf, rise_rate=ramp_rate, minimum_stimulation=stim0
            )
            return self._with_heel.takeoff(control, initial_state)
        breaks = list(ts)
        if math.isfinite(ramp_rate):
            breaks += list(ts + (1.0 - stim0) / ramp_rate)
        breakpoints = np.unique(np.array(breaks, dtype=float))
        code, t, y, _, evals = core.integrate_to_takeoff(
            self.terms,
            self.initial_vector(initial_state),
            stim0,
            ts,
            float(ramp_rate),
            breakpoints,
            self.table,
            self.const,
            self.mass,
            GRAVITY,
            self.max_time,
            self.rtol,
            self.atol,
            _STATE_SCALE,
        )
        z, vz = self.cm_height_velocity(y)
        took_off = code == core.TOOK_OFF
        return CompiledTakeoff(
            took_off=took_off,
            time_s=float(t) if took_off else math.inf,
            cm_height_m=z,
            cm_vertical_velocity_m_s=vz,
            apex_height_m=apex_height(z, vz) if took_off else z,
            mtc_work_J=y[core.WMTC : core.WMTC + 6].copy(),
            ce_work_J=y[core.WCE : core.WCE + 6].copy(),
            state=y,
            evaluations=int(evals),
        )

    def cm_height_velocity(self, y: np.ndarray) -> tuple[float, float]:
        """CM height (m) and vertical velocity (m/s) of a state vector."""
        m = np.empty((4, 4))
        h = np.empty(4)
        cm = np.empty(2)
        jac = np.empty((2, 4))
        bias = np.empty(2)
        self.terms(y[:4], y[4:8], m, h, cm, jac, bias)
        return float(cm[1]), float(jac[1] @ y[4:8])

    def __call__(
        self, switch_times, initial_state: InitialState, ramp_rate: float = math.inf
    ) -> JumpOutcome:
        r = self.takeoff(switch_times, initial_state, ramp_rate)
        return JumpOutcome(r.apex_height_m, r.time_s, r.took_off)


_STATE_SCALE_HEEL = np.concatenate([_STATE_SCALE, [100.0]])
"""Absolute-tolerance scale of the countermovement state (33): the heel work (J) last."""


class CompiledCountermovementEvaluator:
    """Countermovement jumps on the compiled path (the counterpart of
    :class:`~drake_jump.control.countermovement.CountermovementDiagramEvaluator`).

    The skeleton *and* the heel's kinematics come from the plant's symbolic form
    (``generate_skeleton_source(plant, heel=True)``); STIM is
    :func:`~drake_jump.model.physics.countermovement_stimulation` and the heel force
    :func:`~drake_jump.model.physics.heel_normal_force`, the functions the Diagram's systems
    call. The state has 33 entries: those of the squat path and the heel work (J).
    Called with twelve times (off SOL..HAM, on SOL..HAM; s) and the initial state.
    """

    def __init__(
        self,
        model: Model,
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = 0.0,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        max_time: float = COUNTERMOVEMENT_MAX_TIME,
        minimum_cm_height: float | None = None,
    ) -> None:
        self.model = model
        self.minimum_cm_height = minimum_cm_height
        self.options = {
            "drop_rate": drop_rate,
            "rise_rate": rise_rate,
            "minimum_stimulation": minimum_stimulation,
        }
        plant = model.jumper.plant
        self.terms = load_skeleton_terms(plant, heel=True)
        self.table, self.const = physics.pack(model.parameters)
        self.mass = total_mass(plant)
        heel = model.parameters.heel_contact
        self.heel_point = np.array(heel.heel_in_foot)
        self.heel = (float(heel.stiffness), float(heel.dissipation), bool(heel.enabled))
        self.rtol, self.atol, self.max_time = rtol, atol, max_time

    def initial_vector(self, init: InitialState) -> np.ndarray:
        """The 33-state vector at rest in ``init``."""
        y = np.zeros(core.N_STATES_HEEL)
        y[core.Q : core.Q + 4] = posture_to_positions(init.posture_phi)
        y[core.GAMMA : core.GAMMA + 6] = np.asarray(init.gamma0) / self.const[physics.HATZE_C]
        y[core.LCE : core.LCE + 6] = init.lce_rel0
        return y

    def control(self, times) -> CountermovementControl:
        """The control of twelve times (or a CountermovementControl, unchanged)."""
        if isinstance(times, CountermovementControl):
            return times
        return CountermovementControl.from_vector(times, **self.options)

    def takeoff(self, times, initial_state: InitialState) -> CompiledTakeoff:
        """Integrate to take-off and return the state there (``state[32]``: heel work, J)."""
        control = self.control(times)
        stim0 = np.asarray(initial_state.stim0, dtype=float)
        k, c, on = self.heel
        lowest = np.array([np.inf])
        args = (
            np.zeros(6),
            stim0,
            np.asarray(control.minimum_stimulation, dtype=float),
            np.asarray(control.off_times, dtype=float),
            np.asarray(control.on_times, dtype=float),
            float(control.drop_rate),
            float(control.rise_rate),
            self.table,
            self.const,
            self.mass,
            GRAVITY,
            self.heel_point,
            k,
            c,
            on,
            lowest,
        )
        code, t, y, _, evals = core.integrate_countermovement_to_takeoff(
            self.terms,
            self.initial_vector(initial_state),
            args,
            control.break_times(stim0),
            self.max_time,
            self.rtol,
            self.atol,
            _STATE_SCALE_HEEL,
        )
        z, vz = self.cm_height_velocity(y)
        took_off = code == core.TOOK_OFF
        return CompiledTakeoff(
            took_off=took_off,
            time_s=float(t) if took_off else math.inf,
            cm_height_m=z,
            cm_vertical_velocity_m_s=vz,
            apex_height_m=apex_height(z, vz) if took_off else z,
            mtc_work_J=y[core.WMTC : core.WMTC + 6].copy(),
            ce_work_J=y[core.WCE : core.WCE + 6].copy(),
            state=y,
            evaluations=int(evals),
            lowest_cm_height_m=float(lowest[0]),
        )

    def cm_height_velocity(self, y: np.ndarray) -> tuple[float, float]:
        """CM height (m) and vertical velocity (m/s) of a state vector."""
        m = np.empty((4, 4))
        h = np.empty(4)
        cm = np.empty(2)
        jac = np.empty((2, 4))
        bias = np.empty(2)
        heel = np.empty(5)
        self.terms(y[:4], y[4:8], self.heel_point, m, h, cm, jac, bias, heel)
        return float(cm[1]), float(jac[1] @ y[4:8])

    def __call__(self, times, initial_state: InitialState) -> JumpOutcome:
        """The outcome of twelve times; a jump that never took off scores its CM height
        at the time limit minus :data:`~drake_jump.control.countermovement.NO_TAKEOFF_PENALTY_M`,
        one deeper than ``minimum_cm_height`` its
        :func:`~drake_jump.control.countermovement.constrained_apex`."""
        r = self.takeoff(times, initial_state)
        if not r.took_off:
            return JumpOutcome(r.apex_height_m - NO_TAKEOFF_PENALTY_M, r.time_s, False)
        apex = constrained_apex(r.apex_height_m, r.lowest_cm_height_m, self.minimum_cm_height)
        return JumpOutcome(apex, r.time_s, r.took_off)


__all__ = [
    "CompiledCountermovementEvaluator",
    "CompiledEvaluator",
    "CompiledTakeoff",
    "MUSCLE_NAMES",
    "generate_skeleton_source",
]
