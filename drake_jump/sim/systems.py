"""Drake systems of the jumper: muscles, stimulation controller, ground reaction.

Each is a thin shell around the pure functions of :mod:`drake_jump.model.physics`: it
gathers its inputs, calls a kernel once per context (a cache entry) and writes
derivatives and outputs from that one evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import (
    BasicVector,
    EventStatus,
    InputPortIndex,
    LeafSystem,
    PublishEvent,
    ValueProducer,
    WitnessFunctionDirection,
)

from drake_jump.model import physics
from drake_jump.model.params import MUSCLE_NAMES, HeelContactParameters, ModelParameters
from drake_jump.model.skeleton import GRAVITY

N = physics.N_MUSCLES


@dataclass
class MuscleStateView:
    """Named view of the MuscleTendonSystem's 24 continuous states.

    The physiological states are stored scaled so that all are of order one, which the
    integrator's error control needs (gamma is ~1e-5 mol/l): free calcium in units of
    its maximum c (``relative_calcium`` = gamma / c, which equals STIM at steady state)
    and CE length in units of its optimum (``ce_length_rel``). Then the cumulative MTC
    and CE work of each MTC, J (``mtc_work``, ``ce_work``): the integrals of the powers.
    """

    vector: np.ndarray
    max_calcium: float
    optimal_ce_length: np.ndarray

    @property
    def relative_calcium(self) -> np.ndarray:
        return self.vector[:N]

    @property
    def ce_length_rel(self) -> np.ndarray:
        return self.vector[N : 2 * N]

    @property
    def mtc_work(self) -> np.ndarray:
        """Cumulative MTC work per MTC, J (6,): the integral of ``mtc_power``."""
        return self.vector[2 * N : 3 * N]

    @property
    def ce_work(self) -> np.ndarray:
        """Cumulative CE work per MTC, J (6,): the integral of ``ce_power``."""
        return self.vector[3 * N : 4 * N]

    @property
    def calcium(self) -> np.ndarray:
        """Free calcium gamma per MTC, mol/l (6,)."""
        return self.vector[:N] * self.max_calcium

    @property
    def ce_length(self) -> np.ndarray:
        """CE length per MTC, m (6,)."""
        return self.vector[N : 2 * N] * self.optimal_ce_length


class MtcEvaluation:
    """Cache value: the kernel's per-MTC outputs and joint moments for one context, and
    what the derivatives and output ports read of them: the generalized force on the
    plant (nq) and the time derivatives of the states (24), whose last twelve are the
    MTC and CE powers (``mtc_power``, ``ce_power``)."""

    __slots__ = ("out", "torque", "generalized_force", "derivatives")

    def __init__(self, num_positions: int = 4) -> None:
        self.out = np.zeros((N, physics.N_OUTPUTS))
        self.torque = np.zeros(physics.N_JOINTS)
        self.generalized_force = np.zeros(num_positions)
        self.derivatives = np.zeros(4 * N)

    # views taken on access: the cache copies its value deeply, which would part stored
    # views from their base
    @property
    def mtc_power(self) -> np.ndarray:
        return self.derivatives[2 * N : 3 * N]

    @property
    def ce_power(self) -> np.ndarray:
        return self.derivatives[3 * N :]


@physics.jit
def evaluate_muscle_system(qv, x, stim, nq, table, const, c, lopt, ev_out, torque, tau, xdot):
    """One evaluation of the MuscleTendonSystem in one compiled call: the kernel
    :func:`~drake_jump.model.physics.evaluate_mtcs` on the plant's state ``qv`` (2 nq) and
    the muscle state ``x`` (24), then the generalized force ``tau`` (nq; zero on the toe)
    and the state derivatives ``xdot`` (24: the scaled states', then the MTC and CE
    powers), in place."""
    physics.evaluate_mtcs(
        qv[1:nq],
        qv[nq + 1 : 2 * nq],
        x[:N] * c,
        x[N : 2 * N] * lopt,
        stim,
        table,
        const,
        ev_out,
        torque,
    )
    tau[0] = 0.0
    for j in range(nq - 1):  # element by element: see drake_jump/fast/integrator_template.py
        tau[1 + j] = torque[j]
    for i in range(N):
        xdot[i] = ev_out[i, physics.OUT_DGAMMA] / c
        xdot[N + i] = ev_out[i, physics.OUT_V_CE] / lopt[i]
        xdot[2 * N + i] = -ev_out[i, physics.OUT_F_SE] * ev_out[i, physics.OUT_V_OI]
        xdot[3 * N + i] = -ev_out[i, physics.OUT_F_CE] * ev_out[i, physics.OUT_V_CE]


RECORDED_MUSCLE_QUANTITIES: tuple[str, ...] = (
    "tendon_force",
    "ce_force",
    "pe_force",
    "active_state",
    "calcium",
    "ce_length",
    "ce_velocity",
    "mtc_length",
    "mtc_work",
    "ce_work",
)
"""The per-MTC outputs the MuscleTendonSystem's ``recorded`` port holds, six entries
each, in this order."""


@physics.jit
def record_muscle_system(ev_out, x, c, lopt, record):
    """The ``recorded`` port's vector (:data:`RECORDED_MUSCLE_QUANTITIES`) from a kernel
    evaluation ``ev_out`` and the state ``x`` (24), in place."""
    for i in range(N):
        record[i] = ev_out[i, physics.OUT_F_SE]
        record[N + i] = ev_out[i, physics.OUT_F_CE]
        record[2 * N + i] = ev_out[i, physics.OUT_F_PE]
        record[3 * N + i] = ev_out[i, physics.OUT_Q]
        record[4 * N + i] = x[i] * c
        record[5 * N + i] = x[N + i] * lopt[i]
        record[6 * N + i] = ev_out[i, physics.OUT_V_CE]
        record[7 * N + i] = ev_out[i, physics.OUT_L_OI]
        record[8 * N + i] = x[2 * N + i]
        record[9 * N + i] = x[3 * N + i]


class MuscleTendonSystem(LeafSystem):
    """Six Hill-type MTCs (SOL, GAS, VAS, RF, GLU, HAM) with Hatze excitation dynamics.

    .. pydrake_system::

        name: muscles
        input_ports:
        - stimulation
        - multibody_state
        output_ports:
        - generalized_force
        - tendon_force
        - ce_force
        - pe_force
        - active_state
        - calcium
        - ce_length
        - ce_velocity
        - mtc_length
        - mtc_velocity
        - mtc_power
        - ce_power
        - mtc_work
        - ce_work
        - recorded

    Continuous state (24): free calcium gamma of the six MTCs in units of its maximum
    c, their CE lengths in units of l_CE,opt, then their cumulative MTC and CE work (J);
    see :class:`MuscleStateView`. The work integrals are states of this system (not
    Integrators fed by the power ports), so that a derivative evaluation is one
    kernel call and no port of it is evaluated for them.
    ``multibody_state`` is the plant's [q; v] (8); ``generalized_force`` (4, N m)
    goes to the plant's applied generalized force input: zero on the toe,
    ``-sum F_SE dl_OI/dx`` on ankle, knee and hip.
    All per-MTC outputs have six entries in SI units; ``mtc_power`` = F_SE (-dl_OI/dt)
    and ``ce_power`` = F_CE (-dl_CE/dt), W, whose integrals ``mtc_work`` and
    ``ce_work`` (J, from the state) are MTC and CE work. ``recorded`` (60) holds the
    outputs a simulation records at every step (:data:`RECORDED_MUSCLE_QUANTITIES`), so
    that one port and one logger record them.
    """

    def __init__(self, params: ModelParameters, num_positions: int = 4) -> None:
        super().__init__()
        self.set_name("muscles")
        self._table, self._const = physics.pack(params)
        self._nq = num_positions
        self._c = float(self._const[physics.HATZE_C])
        self._lopt = self._table[:, physics.LCE_OPT].copy()
        self.DeclareVectorInputPort("stimulation", N)
        self.DeclareVectorInputPort("multibody_state", 2 * num_positions)
        self.DeclareContinuousState(4 * N)
        self._cache = self.DeclareCacheEntry(
            "mtc_evaluation",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(MtcEvaluation(num_positions)),
                calc=self._calc,
            ),
            {self.xc_ticket(), self.all_input_ports_ticket()},
        )
        self._stimulation = self.get_input_port(0)
        self._multibody_state = self.get_input_port(1)
        self.DeclareVectorOutputPort(
            "generalized_force",
            num_positions,
            self._calc_generalized_force,
            {self._cache.ticket()},
        )
        for port, column in (
            ("tendon_force", physics.OUT_F_SE),
            ("ce_force", physics.OUT_F_CE),
            ("pe_force", physics.OUT_F_PE),
            ("active_state", physics.OUT_Q),
            ("ce_velocity", physics.OUT_V_CE),
            ("mtc_length", physics.OUT_L_OI),
            ("mtc_velocity", physics.OUT_V_OI),
        ):
            self.DeclareVectorOutputPort(
                port, N, self._column_output(column), {self._cache.ticket()}
            )
        self.DeclareVectorOutputPort(
            "calcium",
            N,
            lambda c, o: o.SetFromVector(self.state(c).calcium),
            {self.xc_ticket()},
        )
        self.DeclareVectorOutputPort(
            "ce_length",
            N,
            lambda c, o: o.SetFromVector(self.state(c).ce_length),
            {self.xc_ticket()},
        )
        self.DeclareVectorOutputPort("mtc_power", N, self._calc_mtc_power, {self._cache.ticket()})
        self.DeclareVectorOutputPort("ce_power", N, self._calc_ce_power, {self._cache.ticket()})
        self.DeclareVectorOutputPort(
            "mtc_work",
            N,
            lambda c, o: o.SetFromVector(self.state(c).mtc_work),
            {self.xc_ticket()},
        )
        self.DeclareVectorOutputPort(
            "ce_work",
            N,
            lambda c, o: o.SetFromVector(self.state(c).ce_work),
            {self.xc_ticket()},
        )
        self.DeclareVectorOutputPort(
            "recorded",
            len(RECORDED_MUSCLE_QUANTITIES) * N,
            self._calc_record,
            {self._cache.ticket(), self.xc_ticket()},
        )

    # -- state helpers
    def state(self, context) -> MuscleStateView:
        """Named view of the continuous state in ``context`` (a copy)."""
        return MuscleStateView(
            context.get_continuous_state_vector().CopyToVector(), self._c, self._lopt
        )

    def set_state(self, context, calcium, ce_length, mtc_work=None, ce_work=None) -> None:
        """Write gamma (mol/l), CE length (m) and the work done so far (J, default zero)
        per MTC into ``context``."""
        zero = np.zeros(N)
        context.SetContinuousState(
            np.concatenate(
                [
                    np.asarray(calcium) / self._c,
                    np.asarray(ce_length) / self._lopt,
                    zero if mtc_work is None else np.asarray(mtc_work, dtype=float),
                    zero if ce_work is None else np.asarray(ce_work, dtype=float),
                ]
            )
        )

    def evaluate(self, context) -> MtcEvaluation:
        """The cached kernel evaluation for ``context``."""
        return self._cache.Eval(context)

    def largest_pe_force(self, context) -> float:
        """The largest parallel elastic force of the six MTCs in ``context`` (N)."""
        x = context.get_continuous_state_vector().CopyToVector()
        return physics.largest_pe_force(x[N : 2 * N], self._table, self._const)

    # -- calculations
    def _calc(self, context, value) -> None:
        ev = value.get_mutable_value()
        evaluate_muscle_system(
            self._multibody_state.EvalBasicVector(context).value(),
            context.get_continuous_state_vector().value(),
            self._stimulation.EvalBasicVector(context).value(),
            self._nq,
            self._table,
            self._const,
            self._c,
            self._lopt,
            ev.out,
            ev.torque,
            ev.generalized_force,
            ev.derivatives,
        )

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        derivatives.get_mutable_vector().SetFromVector(self._cache.Eval(context).derivatives)

    def _calc_generalized_force(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._cache.Eval(context).generalized_force)

    def _column_output(self, column: int):
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(self._cache.Eval(context).out[:, column])

        return calc

    def _calc_record(self, context, output: BasicVector) -> None:
        record_muscle_system(
            self._cache.Eval(context).out,
            context.get_continuous_state_vector().value(),
            self._c,
            self._lopt,
            output.get_mutable_value(),
        )

    def _calc_mtc_power(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._cache.Eval(context).mtc_power)

    def _calc_ce_power(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._cache.Eval(context).ce_power)


class StimulationController(LeafSystem):
    """STIM(t) of one stimulation family (:mod:`drake_jump.control`) per MTC.

    .. pydrake_system::

        name: controller
        output_ports:
        - stimulation

    Numeric parameters of the context (the decision variables of the optimisers live in
    the first): ``parameters`` (the control's parameter vector,
    :meth:`~drake_jump.control.base.Control.parameters`) and ``phase`` (6), which a
    simulation loop that stops exactly at every breakpoint of the control sets for the
    steps that start there (the family's ``segment`` function): a step never straddles
    a jump or kink of STIM, and no stage of a step ending at a switch sees the new
    level. STIM is the family's compiled ``stimulation`` function, the one the compiled
    path calls.
    """

    PARAMETERS, PHASE = 0, 1

    def __init__(self, kernel) -> None:
        super().__init__()
        self.set_name("controller")
        self.kernel = kernel
        self.DeclareNumericParameter(BasicVector(np.zeros(kernel.n_parameters)))
        self.DeclareNumericParameter(BasicVector(np.zeros(N)))
        # copies of the parameters, made when they change: the kernel takes the same
        # arrays at every evaluation (fresh arrays cost a compiled call ~0.7 us each)
        n = kernel.n_parameters
        self._parameters = self.DeclareCacheEntry(
            "parameters",
            ValueProducer(
                allocate=lambda: AbstractValue.Make((np.zeros(n), np.zeros(N), np.zeros(N))),
                calc=self._copy_parameters,
            ),
            {self.all_parameters_ticket()},
        )
        self.DeclareVectorOutputPort(
            "stimulation", N, self._calc, {self.time_ticket(), self._parameters.ticket()}
        )

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        """No continuous state. Defined so that the Diagram's derivative evaluation,
        which calls this on every subsystem, finds a Python method: without one
        pydrake's lookup of it raises and catches a C++ exception at every evaluation."""

    def set_control(self, context, control, initial_stimulation) -> None:
        """Write a control (started from the levels ``initial_stimulation``) into
        ``context``, with the phase of its first segment (t = 0)."""
        p = control.parameters(initial_stimulation)
        context.get_mutable_numeric_parameter(self.PARAMETERS).SetFromVector(p)
        self.start_segment(context, 0.0)

    def start_segment(self, context, t: float) -> None:
        """Set the phase for the smooth segment of STIM that starts at ``t``."""
        p = context.get_numeric_parameter(self.PARAMETERS).CopyToVector()
        phase = np.zeros(N)
        self.kernel.segment(float(t), p, phase)
        context.get_mutable_numeric_parameter(self.PHASE).SetFromVector(phase)

    def _copy_parameters(self, context, value) -> None:
        p, phase, _ = value.get_mutable_value()
        p[:] = context.get_numeric_parameter(self.PARAMETERS).value()
        phase[:] = context.get_numeric_parameter(self.PHASE).value()

    def _calc(self, context, output: BasicVector) -> None:
        p, phase, out = self._parameters.Eval(context)
        self.kernel.stimulation(context.get_time(), p, phase, out)
        output.SetFromVector(out)


class HeelEvaluation:
    """Cache value: the heel's height (m), vertical velocity (m/s), the vertical row of
    its translational Jacobian (nv,), and the floor's vertical force on it (N)."""

    __slots__ = ("height", "vertical_velocity", "jacobian_z", "force")

    def __init__(self, nv: int = 4) -> None:
        self.height = 0.0
        self.vertical_velocity = 0.0
        self.jacobian_z = np.zeros(nv)
        self.force = 0.0


class HeelContact(LeafSystem):
    """Unilateral compliant contact of the heel with the floor (optional; docs/model.md 1).

    .. pydrake_system::

        name: heel_contact
        input_ports:
        - multibody_state
        output_ports:
        - generalized_force
        - heel_force
        - heel_power
        - heel_height

    The heel is a point of the foot (``HeelContactParameters.heel_in_foot``). Its height
    and vertical velocity come from the plant's kinematics (``CalcPointsPositions`` and
    the translational Jacobian ``J_heel``); the floor's vertical force on it is
    :func:`drake_jump.model.physics.heel_normal_force`, and ``generalized_force`` (nv, N m) is
    ``J_heel,z^T F``, summed with the muscles' into the plant's applied generalized
    force. ``heel_force`` (2: x, z; N) is the force on the heel, ``heel_power`` (1, W)
    its power ``F v_z`` (whose integral is the work the contact does on the body: the
    energy stored in its spring and lost in its damper, with the sign reversed) and
    ``heel_height`` (1, m) the heel's height above the floor (negative: penetration).
    """

    def __init__(self, plant: MultibodyPlant, heel: HeelContactParameters) -> None:
        super().__init__()
        self.set_name("heel_contact")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._foot = plant.GetBodyByName("foot").body_frame()
        x, z = heel.heel_in_foot
        self.point_in_foot = np.array([x, 0.0, z])
        """Heel point in the foot frame (x, y, z), m."""
        self._k = float(heel.stiffness)
        self._c = float(heel.dissipation)
        nq, nv = plant.num_positions(), plant.num_velocities()
        self._nq = nq
        self.DeclareVectorInputPort("multibody_state", nq + nv)
        self._cache = self.DeclareCacheEntry(
            "heel_evaluation",
            ValueProducer(allocate=lambda: AbstractValue.Make(HeelEvaluation(nv)), calc=self._calc),
            {self.all_input_ports_ticket()},
        )
        ticket = {self._cache.ticket()}
        self.DeclareVectorOutputPort("generalized_force", nv, self._calc_tau, ticket)
        self.DeclareVectorOutputPort("heel_force", 2, self._calc_force, ticket)
        self.DeclareVectorOutputPort("heel_power", 1, self._calc_power, ticket)
        self.DeclareVectorOutputPort("heel_height", 1, self._calc_height, ticket)

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        """No continuous state. Defined so that the Diagram's derivative evaluation,
        which calls this on every subsystem, finds a Python method: without one
        pydrake's lookup of it raises and catches a C++ exception at every evaluation."""

    def evaluate(self, context) -> HeelEvaluation:
        """The cached heel evaluation for ``context``."""
        return self._cache.Eval(context)

    def _calc(self, context, value) -> None:
        ev = value.get_mutable_value()
        x = self.get_input_port(0).Eval(context)
        plant, pc = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(pc, x)
        world = plant.world_frame()
        p = plant.CalcPointsPositions(pc, self._foot, self.point_in_foot, world)
        jac = plant.CalcJacobianTranslationalVelocity(
            pc, JacobianWrtVariable.kV, self._foot, self.point_in_foot, world, world
        )
        ev.height = float(p[2, 0])
        ev.jacobian_z = jac[2].copy()
        ev.vertical_velocity = float(ev.jacobian_z @ x[self._nq :])
        ev.force = physics.heel_normal_force(ev.height, ev.vertical_velocity, self._k, self._c)

    def _calc_tau(self, context, output: BasicVector) -> None:
        ev = self._cache.Eval(context)
        output.SetFromVector(ev.jacobian_z * ev.force)

    def _calc_force(self, context, output: BasicVector) -> None:
        output.SetFromVector([0.0, self._cache.Eval(context).force])

    def _calc_power(self, context, output: BasicVector) -> None:
        ev = self._cache.Eval(context)
        output.SetFromVector([ev.force * ev.vertical_velocity])

    def _calc_height(self, context, output: BasicVector) -> None:
        output.SetFromVector([self._cache.Eval(context).height])


class GroundReaction(LeafSystem):
    """Force of the floor on the toe, and the take-off witness.

    .. pydrake_system::

        name: ground_reaction
        input_ports:
        - multibody_state
        - generalized_acceleration
        - heel_force (only with the heel contact)
        output_ports:
        - ground_reaction_force

    The total force of the floor on the body is total mass times (CM acceleration +
    g), with the CM acceleration ``J_cm vdot + Jdot_cm v`` from the plant's
    kinematics. Without heel contact the toe hinge is the only contact, so that is the
    force on the toe; with it (``heel=True``) the force on the heel (its ``heel_force``
    input) is subtracted. ``ground_reaction_force`` (2: horizontal x, vertical z; N) is
    the force on the toe, applied at the toe. A witness function ends the simulation
    where the *total* vertical force (toe + heel) goes from positive to non-positive
    (take-off, docs/model.md section 1): the heel can only push, so then the toe is unloaded
    and the heel is off the floor as well. Without heel contact this is the vertical
    toe force.
    """

    def __init__(self, plant: MultibodyPlant, heel: bool = False) -> None:
        super().__init__()
        self.set_name("ground_reaction")
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._mass = plant.CalcTotalMass(self._plant_context)
        self._heel = bool(heel)
        nq = plant.num_positions()
        self.DeclareVectorInputPort("multibody_state", 2 * nq)
        self.DeclareVectorInputPort("generalized_acceleration", plant.num_velocities())
        if self._heel:
            self.DeclareVectorInputPort("heel_force", 2)
        # the total force, computed once per context: the witness (at the end of a step
        # and again at the start of the next) and the output read it
        self._cache = self.DeclareCacheEntry(
            "total_force",
            ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(2)), calc=self._calc_total),
            {self.input_port_ticket(InputPortIndex(0)), self.input_port_ticket(InputPortIndex(1))},
        )
        self._state_port = self.get_input_port(0)
        self._acceleration_port = self.get_input_port(1)
        self.DeclareVectorOutputPort(
            "ground_reaction_force", 2, self._calc_output, {self._cache.ticket()}
        )
        self._witness = self.MakeWitnessFunction(
            "takeoff: vertical ground force (toe + heel)"
            if self._heel
            else "takeoff: vertical toe force",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            self.vertical_force,
            PublishEvent(self._on_takeoff),
        )

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        """No continuous state. Defined so that the Diagram's derivative evaluation,
        which calls this on every subsystem, finds a Python method: without one
        pydrake's lookup of it raises and catches a C++ exception at every evaluation."""

    def DoGetWitnessFunctions(self, context):
        return [self._witness]

    def _calc_total(self, context, value) -> None:
        x = self._state_port.EvalBasicVector(context).value()
        vdot = self._acceleration_port.EvalBasicVector(context).value()
        plant, pc = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(pc, x)
        world = plant.world_frame()
        jac = plant.CalcJacobianCenterOfMassTranslationalVelocity(
            pc, JacobianWrtVariable.kV, world, world
        )
        bias = plant.CalcBiasCenterOfMassTranslationalAcceleration(
            pc, JacobianWrtVariable.kV, world, world
        )
        a_cm = jac @ vdot + bias
        value.set_value(self._mass * np.array([a_cm[0], a_cm[2] + GRAVITY]))

    def total_force(self, context) -> np.ndarray:
        """Total force of the floor on the body (x, z), N: toe plus heel (a copy of the
        cache entry computed once per context)."""
        return self._cache.Eval(context).copy()

    def force(self, context) -> np.ndarray:
        """Ground reaction force on the toe (x, z), N."""
        total = self._cache.Eval(context)
        if self._heel:
            return total - self.GetInputPort("heel_force").Eval(context)
        return total.copy()

    def vertical_force(self, context) -> float:
        """Witness: total vertical ground reaction force, N (take-off where it reaches 0)."""
        return float(self._cache.Eval(context)[1])

    def _calc_output(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.force(context))

    def _on_takeoff(self, context, event):
        return EventStatus.ReachedTermination(self, "take-off")


__all__ = [
    "MUSCLE_NAMES",
    "RECORDED_MUSCLE_QUANTITIES",
    "GroundReaction",
    "HeelContact",
    "HeelEvaluation",
    "MuscleStateView",
    "MuscleTendonSystem",
    "StimulationController",
]
