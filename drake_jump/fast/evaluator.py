"""The fast path's evaluator: a jump to take-off in about a millisecond.

The skeleton comes from the plant's symbolic form (:mod:`drake_jump.fast.codegen`),
the muscles and STIM from the kernels the Diagram's systems call, and the integrator
from :mod:`drake_jump.fast.integrator`: nothing of the model is written twice. Called
as the Diagram's :class:`~drake_jump.sim.evaluator.DiagramEvaluator`, with a control of
any family and an initial state; the tests check the two against each other.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass

import numpy as np

from drake_jump.control.base import Control, StimulationKernel
from drake_jump.fast import integrator as core
from drake_jump.fast.codegen import jump_module, load_skeleton_terms
from drake_jump.fast.integrator import STATE_SCALE, RhsArgs, State
from drake_jump.model import physics
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.skeleton import GRAVITY, apex_height, posture_to_positions, total_mass
from drake_jump.sim.evaluator import JumpOutcome
from drake_jump.sim.model import Model
from drake_jump.sim.simulation import check_max_time

DEFAULT_RTOL = 1e-6
"""Relative tolerance of the compiled integrator: apex within 0.010 mm of the Diagram at
accuracy 1e-8 over the 20 jumps of benchmarks/bench_simulate.py (its table's largest apex
error; 0.020 mm at rtol 1e-5)."""
DEFAULT_ATOL = 1e-8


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
    heel_work_J: float
    state: np.ndarray
    """(33,) the state vector (:class:`~drake_jump.fast.integrator.State`)."""
    evaluations: int
    lowest_cm_height_m: float
    """m, over the accepted steps."""
    peak_pe_force_N: float
    """N: the largest parallel elastic force over the accepted steps."""
    work_limit: bool = False
    """Whether the jump ended on the evaluator's bound of right-hand-side evaluations."""


class CompiledEvaluator:
    """Apex heights of a Model's jumps on the compiled path (the same call as the
    Diagram's evaluator). ``max_time`` (s) defaults to each control family's; a jump
    that needs more than ``max_evaluations`` right-hand-side evaluations (a model too
    stiff for the explicit integrator) ends there, not taken off, with
    :attr:`CompiledTakeoff.work_limit` set."""

    def __init__(
        self,
        model: Model,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        max_time: float | None = None,
        max_evaluations: int = core.MAX_RHS_EVALUATIONS,
    ) -> None:
        self.model = model
        plant = model.plant
        heel = model.parameters.heel_contact
        self._terms = None
        self._modules: dict[StimulationKernel, types.ModuleType] = {}
        self.table, self.const = physics.pack(model.parameters)
        self.mass = total_mass(plant)
        self.heel_point = np.array(heel.heel_in_foot, dtype=float)
        self.heel = (float(heel.stiffness), float(heel.dissipation), bool(heel.enabled))
        self.rtol, self.atol = rtol, atol
        self.max_evaluations = int(max_evaluations)
        self.max_time = None if max_time is None else check_max_time(max_time)

    @property
    def terms(self):
        """The compiled skeleton terms of the model (loaded on first use)."""
        if self._terms is None:
            heel = self.model.parameters.heel_contact
            self._terms = load_skeleton_terms(self.model.plant, heel=heel.enabled)
        return self._terms

    def compiled(self, kernel: StimulationKernel) -> types.ModuleType:
        """The generated module of the model's skeleton and the family ``kernel``
        (:func:`~drake_jump.fast.codegen.jump_module`; loaded once per evaluator)."""
        if kernel not in self._modules:
            heel = self.model.parameters.heel_contact.enabled
            self._modules[kernel] = jump_module(self.model.plant, heel, kernel)
        return self._modules[kernel]

    def initial_vector(self, init: InitialState, const: np.ndarray | None = None) -> np.ndarray:
        """The state vector at rest in ``init`` (``const``: the muscles' common constants,
        default the model's)."""
        const = self.const if const is None else const
        y = np.zeros(State.SIZE)
        y[State.Q : State.Q + 4] = posture_to_positions(init.posture_phi)
        y[State.GAMMA : State.GAMMA + 6] = np.asarray(init.gamma0) / const[physics.HATZE_C]
        y[State.LCE : State.LCE + 6] = init.lce_rel0
        return y

    def args(self, control: Control, init: InitialState) -> RhsArgs:
        """The right-hand side's record for ``control`` started from ``init``."""
        k, c, on = self.heel
        return RhsArgs(
            stim_parameters=control.parameters(np.asarray(init.stim0, dtype=float)),
            phase=np.zeros(physics.N_MUSCLES),
            table=self.table,
            const=self.const,
            mass=self.mass,
            gravity=GRAVITY,
            heel_point=self.heel_point,
            heel_stiffness=k,
            heel_dissipation=c,
            heel_on=on,
            cm_height=np.zeros(1),
            lowest_cm=np.array([np.inf]),
            peak_pe_force=np.zeros(1),
        )

    def takeoff(
        self,
        control: Control,
        initial_state: InitialState,
        trace: core.StepTrace | None = None,
        args: RhsArgs | None = None,
    ) -> CompiledTakeoff:
        """Integrate to take-off and return the state there; ``trace``
        (:class:`~drake_jump.fast.integrator.StepTrace`) receives the accepted steps when
        it has rows for them; ``args``: the right-hand side's record (default
        :meth:`args`; e.g. with the muscle table of a manipulated set on this skeleton)."""
        max_time = control.max_time_s if self.max_time is None else self.max_time
        args = self.args(control, initial_state) if args is None else args
        compiled = self.compiled(control.kernel)
        code, t, y, _, evals = compiled.integrate(
            self.initial_vector(initial_state, args.const),
            args,
            control.breakpoints(initial_state.stim0),
            max_time,
            self.rtol,
            self.atol,
            STATE_SCALE,
            self.max_evaluations,
            core.StepTrace.empty() if trace is None else trace,
        )
        z, vz = self._cm_height_velocity(compiled.skeleton_terms, y)
        took_off = code == core.TOOK_OFF
        return CompiledTakeoff(
            took_off=took_off,
            time_s=float(t) if took_off else math.inf,
            cm_height_m=z,
            cm_vertical_velocity_m_s=vz,
            apex_height_m=apex_height(z, vz) if took_off else z,
            mtc_work_J=y[State.WMTC : State.WMTC + 6].copy(),
            ce_work_J=y[State.WCE : State.WCE + 6].copy(),
            heel_work_J=float(y[State.WHEEL]),
            state=y,
            evaluations=int(evals),
            lowest_cm_height_m=float(args.lowest_cm[0]),
            peak_pe_force_N=float(args.peak_pe_force[0]),
            work_limit=code == core.WORK_LIMIT,
        )

    def cm_height_velocity(self, y: np.ndarray) -> tuple[float, float]:
        """CM height (m) and vertical velocity (m/s) of a state vector."""
        return self._cm_height_velocity(self.terms, y)

    def _cm_height_velocity(self, terms, y: np.ndarray) -> tuple[float, float]:
        m = np.empty((4, 4))
        h = np.empty(4)
        cm = np.empty(2)
        jac = np.empty((2, 4))
        bias = np.empty(2)
        heel = np.empty(5)
        terms(y[:4], y[4:8], self.heel_point, m, h, cm, jac, bias, heel)
        return float(cm[1]), float(jac[1] @ y[4:8])

    def __call__(self, control: Control, initial_state: InitialState) -> JumpOutcome:
        r = self.takeoff(control, initial_state)
        return JumpOutcome(
            r.apex_height_m, r.time_s, r.took_off, r.lowest_cm_height_m, r.peak_pe_force_N
        )
