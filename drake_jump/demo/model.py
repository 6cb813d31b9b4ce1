"""The physical demonstration model of the efficacy ratio, as a Drake Diagram.

Bobbert (2009) explains the efficacy ratio with a physical model (Bobbert et al. 1987):
four rigid links like the jumper's, the top link sliding along a vertical rail, one
actuator, a spring crossing the knee that is loaded by pushing the model down, and an
inextensible wire embedded like the gastrocnemius (from behind the knee on the thigh to
the heel) whose length can be set. Released from one initial height, the model jumps
highest at an intermediate wire length although the spring always releases the same
energy: at the other lengths more of that energy ends as segment rotation.

The model (``sdf/demo_efficacy.sdf``: the jumper's segment lengths, masses and inertias,
revised geometry):

- **Rail.** A tree rooted at the rail: the top link (the jumper's HAT) is the child of
  the world on the prismatic joint ``rail`` (along world z, no rotation), and the hinges
  hip, knee and ankle go down to the foot. The rail is exact (a joint), frictionless,
  and does no work.
- **Toe.** While the toe is on the floor it is a hinge: its two translations are held by
  a point constraint of :class:`DemoForces` whose force is solved exactly from the
  plant's mass matrix, bias, gravity and applied forces at every evaluation (the
  closed-loop dynamics, ``J vdot + Jdot v = a_stab``, with Baumgarte terms of rate
  :attr:`DemoParameters.toe_stabilization_rate` against drift). The toe leaves the floor
  when the vertical component of that force falls to zero (a witness function ends the
  push-off there).
- **Knee spring.** A torsional spring of our own: ``tau = k (f - f_free)`` towards
  extension while the knee flexion ``f`` exceeds ``f_free``, slack below (a spring that
  can only push the knee open, as a loaded band that goes slack). Drake's
  RevoluteSpring is linear on both sides of its reference: past the reference it
  would brake the knee, so the energy it releases by take-off would depend on the
  take-off posture. This one releases exactly ``k (f0 - f_free)^2 / 2`` once the knee
  has opened past ``f_free``, whatever the wire length (in the default sweep the longest
  wires take off with the knee up to 2.4 deg short of it: 0.2 % less is released).
- **Wire.** A tension-only spring between the frames ``wire_thigh`` and ``wire_heel``:
  ``F = k_w max(d - L, 0)`` along the line between them (``L`` the wire length, a
  numeric parameter of the context, so one Diagram serves a whole sweep; ``L = inf`` is
  the model without a wire). It pulls only when taut, never pushes, and is very stiff
  (``k_w`` 1e6 N/m: 1 mm of stretch is 1 kN). It is elastic: what it stores is counted.

**Why this closure of the loop.** The rail and the toe hinge close a kinematic loop.
The energy check of the demonstration (the mechanical energy gained by take-off equals
the spring energy released, to 1e-6 of it) must be honest, which rules out a
compliant or regularised toe: Drake's discrete SAP constraints and a stiff compliant
contact both store or dissipate energy in the toe, of a size set by their
regularisation rather than by the model. An exact constraint force on a continuous
plant does no work on a motion that satisfies the constraint; what the Baumgarte terms
do on the integrator's residual drift is integrated as the state ``toe_work`` and
reported (it is of the order of the integration error). Rooting the tree at the rail
keeps the rail exact for ever and leaves the toe, the one contact that ends, as the
constraint that can be switched off; a tree rooted at the toe would instead need a
constraint for the rail that outlives the contact. The stiff wire is elastic for the
same reason: an inextensible wire that tautens would be an impact, which loses energy
by an amount set by a restitution law of one's choosing.

**Energy at take-off** (docs/model.md section 4, applied to this model): the energy the
spring has released equals the change of kinetic plus gravitational energy plus the
energy stored in the wire at take-off (plus the toe's work, zero up to the integration
error). The efficacy ratio is the effective-energy gain over the spring energy released.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import (
    BasicVector,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    PublishEvent,
    ValueProducer,
    WitnessFunctionDirection,
)
from pydrake.systems.primitives import LogVectorOutput

from drake_jump.model.resources import make_parser, model_directory
from drake_jump.util.errors import InputError

DEMO_SDF = "demo_efficacy.sdf"
"""The demonstration model's SDF file in the package's model folder (``sdf/``)."""

SEGMENTS: tuple[str, ...] = ("foot", "shank", "thigh", "hat")
"""Links from the floor up, as in the jumper."""

JOINTS: tuple[str, ...] = ("rail", "hip", "knee", "ankle")
"""Plant joints, in the order of q and v: from the rail down to the ankle."""

POINTS: tuple[str, ...] = ("toe", "ankle", "knee", "hip", "top")
"""Points of a stick figure, from the floor up."""


@dataclass(frozen=True)
class DemoParameters:
    """The numbers of the demonstration model that are not in its SDF."""

    spring_stiffness: float = 450.0
    """k, N m/rad: knee moment per radian of flexion beyond ``spring_free_flexion``."""
    spring_free_flexion: float = math.radians(40.0)
    """f_free, rad: knee flexion (0 = straight) below which the spring is slack."""
    wire_stiffness: float = 1.0e6
    """k_w, N/m: wire force per metre of stretch beyond its length (very stiff)."""
    wire_damping: float = 0.0
    """c_w, s/m: Hunt-Crossley damping of the wire, ``F = k_w s max(1 + c_w ds/dt, 0)``
    for a stretch s > 0 (0: elastic). What it dissipates is the state ``wire_loss``."""
    initial_posture: tuple[float, float, float] = (2.5277, 0.8295, 2.5385)
    """phi1..phi3, rad: absolute angles of foot, shank and thigh (counter-clockwise from
    +x, as docs/model.md section 1) at release; the jumper's squat posture of the
    revised set. The top link stands upright on its rail."""
    toe_stabilization_rate: float = 200.0
    """omega, 1/s: Baumgarte rate of the toe constraint (critically damped drift)."""
    accuracy: float = 1e-10
    """Integrator (RK5 with error control) and witness accuracy."""
    max_time: float = 1.0
    """s: the push-off ends here if the toe has not left the floor."""

    def __post_init__(self) -> None:
        for name in ("spring_stiffness", "wire_stiffness", "toe_stabilization_rate", "max_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name}: must be a finite number > 0, got {value!r}")
        if not (0 <= self.spring_free_flexion < math.pi):
            raise InputError("spring_free_flexion: must lie in [0, pi) rad")
        if not (0 < self.accuracy < 1):
            raise InputError(f"accuracy: must lie in (0, 1), got {self.accuracy!r}")
        if len(self.initial_posture) != 3:
            raise InputError("initial_posture: three angles phi1, phi2, phi3 (rad)")

    @property
    def spring_energy(self) -> float:
        """J: what the spring stores at release and releases once the knee has opened past
        ``spring_free_flexion``."""
        f0 = self.initial_posture[2] - self.initial_posture[1]
        return 0.5 * self.spring_stiffness * max(f0 - self.spring_free_flexion, 0.0) ** 2


def knee_flexion(q: np.ndarray) -> np.ndarray:
    """Knee flexion f (rad, 0 = straight, > 0 flexed) from the plant's q (..., 4):
    ``-q_knee`` (the shank turns clockwise from the thigh as the knee flexes)."""
    return -np.asarray(q, dtype=float)[..., JOINTS.index("knee")]


def spring_torque(params: DemoParameters, flexion: float) -> float:
    """Extending knee moment of the spring, N m (>= 0)."""
    return params.spring_stiffness * max(flexion - params.spring_free_flexion, 0.0)


def spring_energy(params: DemoParameters, flexion) -> np.ndarray:
    """Energy stored in the knee spring, J, at knee flexion ``flexion`` (rad)."""
    stretch = np.maximum(np.asarray(flexion, dtype=float) - params.spring_free_flexion, 0.0)
    return 0.5 * params.spring_stiffness * stretch**2


def wire_force(params: DemoParameters, distance, wire_length: float) -> np.ndarray:
    """Tension of the wire, N (>= 0), at attachment distance ``distance`` (m)."""
    return params.wire_stiffness * np.maximum(np.asarray(distance, dtype=float) - wire_length, 0.0)


def wire_energy(params: DemoParameters, distance, wire_length: float) -> np.ndarray:
    """Elastic energy stored in the wire, J, at attachment distance ``distance`` (m)."""
    stretch = np.maximum(np.asarray(distance, dtype=float) - wire_length, 0.0)
    return 0.5 * params.wire_stiffness * stretch**2


@dataclass
class _Forces:
    generalized_force: np.ndarray = field(default_factory=lambda: np.zeros(4))
    toe_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    toe_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    wire_force: float = 0.0
    wire_loss_rate: float = 0.0
    wire_distance: float = 0.0
    spring_torque: float = 0.0


class DemoForces(LeafSystem):
    """Knee spring, wire and toe constraint of the demonstration model, one system.

    .. pydrake_system::

        name: forces
        input_ports:
        - multibody_state
        output_ports:
        - generalized_force
        - toe_force
        - wire_force
        - spring_torque

    ``multibody_state`` (8): the plant's q and v. ``generalized_force`` (4): spring,
    wire and toe constraint forces on the plant's coordinates. ``toe_force`` (2): force
    of the floor on the toe (x, z), N. ``wire_force`` (1): tension, N. ``spring_torque``
    (1): extending knee moment, N m. Numeric parameters: the wire length (m; inf for no
    wire) and the toe's position on the floor (x, z; m). Continuous state: ``toe_work``
    (1), the work of the toe's force (J), zero for a constraint kept exactly.
    """

    def __init__(self, plant: MultibodyPlant, params: DemoParameters) -> None:
        super().__init__()
        self.set_name("forces")
        self._plant = plant
        self._pc = plant.CreateDefaultContext()
        self._params = params
        self._foot = plant.GetFrameByName("foot")
        self._wire_a = plant.GetFrameByName("wire_thigh")
        self._wire_b = plant.GetFrameByName("wire_heel")
        self._knee = JOINTS.index("knee")
        self._state_port = self.DeclareVectorInputPort("multibody_state", 8)
        self._wire_length = self.DeclareNumericParameter(BasicVector([math.inf]))
        self._toe_anchor = self.DeclareNumericParameter(BasicVector([0.0, 0.0]))
        self.DeclareContinuousState(2)
        self._cache = self.DeclareCacheEntry(
            "forces",
            ValueProducer(allocate=lambda: AbstractValue.Make(_Forces()), calc=self._calc),
            {self.all_input_ports_ticket(), self.all_parameters_ticket()},
        )
        deps = {self._cache.ticket()}
        self.DeclareVectorOutputPort(
            "generalized_force", 4, self._out(lambda f: f.generalized_force), deps
        )
        self.DeclareVectorOutputPort("toe_force", 2, self._out(lambda f: f.toe_force), deps)
        self.DeclareVectorOutputPort("wire_force", 1, self._out(lambda f: [f.wire_force]), deps)
        self.DeclareVectorOutputPort(
            "spring_torque", 1, self._out(lambda f: [f.spring_torque]), deps
        )
        self._witness = self.MakeWitnessFunction(
            "takeoff: vertical toe force",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            self.vertical_toe_force,
            PublishEvent(self._on_takeoff),
        )

    # ------------------------------------------------------------------ parameters
    def set_wire_length(self, context, length: float) -> None:
        """The wire length (m) in this system's ``context``; inf for no wire."""
        if not (length > 0):
            raise InputError(f"wire length: must be > 0 m (or inf for none), got {length!r}")
        context.get_mutable_numeric_parameter(0).SetAtIndex(0, float(length))

    def set_toe_anchor(self, context, anchor: np.ndarray) -> None:
        """The toe's point on the floor (x, z; m) in this system's ``context``."""
        context.get_mutable_numeric_parameter(1).SetFromVector(np.asarray(anchor, dtype=float))

    # ------------------------------------------------------------------ dynamics
    def _calc(self, context, value) -> None:
        x = self._state_port.Eval(context)
        length = context.get_numeric_parameter(0).GetAtIndex(0)
        anchor = context.get_numeric_parameter(1).value()
        plant, pc, p = self._plant, self._pc, self._params
        plant.SetPositionsAndVelocities(pc, x)
        q, v = x[:4], x[4:]
        world = plant.world_frame()
        kv = JacobianWrtVariable.kV
        origin = np.zeros(3)
        tau = np.zeros(4)
        # knee spring
        torque = spring_torque(p, float(knee_flexion(q)))
        tau[self._knee] += torque  # flexion is -q_knee: an extending moment is +
        # wire
        pa = plant.CalcPointsPositions(pc, self._wire_a, origin, world)[:, 0]
        pb = plant.CalcPointsPositions(pc, self._wire_b, origin, world)[:, 0]
        d_vec = pb - pa
        d = float(np.linalg.norm(d_vec))
        tension = 0.0
        loss = 0.0
        if d > length:
            u = d_vec / d
            ja = plant.CalcJacobianTranslationalVelocity(pc, kv, self._wire_a, origin, world, world)
            jb = plant.CalcJacobianTranslationalVelocity(pc, kv, self._wire_b, origin, world, world)
            jd = (jb - ja).T @ u
            rate = float(jd @ v)
            elastic = p.wire_stiffness * (d - length)
            tension = elastic * max(1.0 + p.wire_damping * rate, 0.0)
            loss = (tension - elastic) * rate
            tau -= tension * jd
        # toe constraint: J vdot + Jdot v = -2 w J v - w^2 (p - p0)
        jt = plant.CalcJacobianTranslationalVelocity(pc, kv, self._foot, origin, world, world)
        jt = jt[[0, 2]]
        bias = plant.CalcBiasTranslationalAcceleration(pc, kv, self._foot, origin, world, world)
        bias = bias[[0, 2], 0]
        p_toe = plant.CalcPointsPositions(pc, self._foot, origin, world)[[0, 2], 0]
        v_toe = jt @ v
        w = p.toe_stabilization_rate
        a_wanted = -2.0 * w * v_toe - w * w * (p_toe - anchor)
        mass = plant.CalcMassMatrix(pc)
        free = plant.CalcGravityGeneralizedForces(pc) + tau - plant.CalcBiasTerm(pc)
        minv_jt = np.linalg.solve(mass, jt.T)
        vdot_free = np.linalg.solve(mass, free)
        lam = np.linalg.solve(jt @ minv_jt, a_wanted - bias - jt @ vdot_free)
        forces: _Forces = value.get_mutable_value()
        forces.generalized_force = tau + jt.T @ lam
        forces.toe_force = lam
        forces.toe_velocity = v_toe
        forces.wire_force = tension
        forces.wire_loss_rate = loss
        forces.wire_distance = d
        forces.spring_torque = torque

    def forces(self, context) -> _Forces:
        return self._cache.Eval(context)

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        f = self._cache.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(
            [float(f.toe_force @ f.toe_velocity), f.wire_loss_rate]
        )

    def DoGetWitnessFunctions(self, context):
        return [self._witness]

    def vertical_toe_force(self, context) -> float:
        """Witness: vertical force of the floor on the toe, N (take-off where it reaches 0)."""
        return float(self._cache.Eval(context).toe_force[1])

    def _out(self, get):
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(np.asarray(get(self._cache.Eval(context)), dtype=float))

        return calc

    def _on_takeoff(self, context, event):
        return EventStatus.ReachedTermination(self, "take-off")


# ----------------------------------------------------------------------------- the Diagram


@dataclass
class DemoDiagram:
    """The built demonstration model and its named parts."""

    diagram: object
    plant: MultibodyPlant
    forces: DemoForces
    params: DemoParameters
    loggers: dict
    """Log at every integration step: ``state`` (the plant's q, v), ``toe_force``,
    ``wire_force`` and ``spring_torque`` (the outputs of :class:`DemoForces`)."""
    context: object
    simulator: Simulator

    def initial_positions(self) -> np.ndarray:
        """q (4,) at release: the posture of :attr:`DemoParameters.initial_posture` with
        the top link upright and the hip on the rail."""
        return initial_positions(self.plant, self.params)


def demo_sdf_path() -> str:
    """Path of ``sdf/demo_efficacy.sdf`` (inside the installed package or the source tree)."""
    return str(model_directory() / DEMO_SDF)


def add_demo_plant(builder: DiagramBuilder) -> MultibodyPlant:
    """Parse the demonstration model into a continuous plant (no SceneGraph) in ``builder``."""
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    plant.set_name("plant")
    make_parser(plant).AddModels(demo_sdf_path())
    plant.Finalize()
    for i, name in enumerate(JOINTS):
        joint = plant.GetJointByName(name)
        assert joint.position_start() == i and joint.velocity_start() == i, name
    return plant


def build_demo_diagram(params: DemoParameters | None = None) -> DemoDiagram:
    """The Diagram plant + :class:`DemoForces` (+ a state logger), with its context and
    a Simulator (RK5 with error control at ``params.accuracy``)."""
    params = params or DemoParameters()
    builder = DiagramBuilder()
    plant = add_demo_plant(builder)
    forces = builder.AddSystem(DemoForces(plant, params))
    builder.Connect(plant.get_state_output_port(), forces.GetInputPort("multibody_state"))
    builder.Connect(
        forces.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
    )
    loggers = {"state": LogVectorOutput(plant.get_state_output_port(), builder)}
    for name in ("toe_force", "wire_force", "spring_torque"):
        loggers[name] = LogVectorOutput(forces.GetOutputPort(name), builder)
    for name, logger in loggers.items():
        logger.set_name(f"{name}_logger")
    diagram = builder.Build()
    diagram.set_name("efficacy_demo")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    config = SimulatorConfig(
        integration_scheme="runge_kutta5", accuracy=params.accuracy, max_step_size=0.005
    )
    ApplySimulatorConfig(config, simulator)
    context.SetAccuracy(params.accuracy)
    return DemoDiagram(diagram, plant, forces, params, loggers, context, simulator)


def segment_points(lengths: dict[str, float], phi: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """Toe, ankle, knee, hip and top (x, z; m, (5, 2)) from the absolute segment angles
    phi (4,) and the toe's position."""
    pts = [np.asarray(toe, dtype=float)]
    for seg, angle in zip(SEGMENTS, phi, strict=True):
        pts.append(pts[-1] + lengths[seg] * np.array([math.cos(angle), math.sin(angle)]))
    return np.array(pts)


def segment_lengths(plant: MultibodyPlant) -> dict[str, float]:
    """Segment lengths, m, from the plant's joint frames (the top link: 0.5 m, drawn)."""
    out = {}
    for seg, joint in (("foot", "ankle"), ("shank", "knee"), ("thigh", "hip")):
        out[seg] = float(
            np.linalg.norm(
                plant.GetJointByName(joint).frame_on_child().GetFixedPoseInBodyFrame().translation()
            )
        )
    out["hat"] = 0.5
    return out


def initial_positions(plant: MultibodyPlant, params: DemoParameters) -> np.ndarray:
    """q (4,) of the posture at release: foot, shank and thigh at ``params.initial_posture``,
    the top link upright (phi4 = pi/2) on the rail, which passes through the hip."""
    phi1, phi2, phi3 = params.initial_posture
    phi4 = math.pi / 2
    lengths = segment_lengths(plant)
    hip = segment_points(lengths, np.array([phi1, phi2, phi3, phi4]), np.zeros(2))[3]
    pc = plant.CreateDefaultContext()
    hat_origin = plant.GetFrameByName("hat").CalcPoseInWorld(pc).translation()
    # the top link at q = 0 is upright with its origin (the hip) at hat_origin; the floor
    # is z = 0, so the rail coordinate is the hip's height above it minus hat_origin's
    return np.array([hip[1] - hat_origin[2], phi3 - phi4, phi2 - phi3, phi1 - phi2])
