"""One push-off of the demonstration model, its energies at take-off, and the sweep over
wire length (docs/model.md section 4 applied to the model of :mod:`drake_jump.demo.model`).

Energy decomposition (König's theorem, as in :mod:`drake_jump.analysis.bookkeeping`):
the kinetic plus gravitational energy is the effective energy (PE + vertical CM KE),
the horizontal CM KE, the segments' rotational KE and the KE of their translation
relative to the CM. After take-off the rail pushes only horizontally, so the CM's
vertical motion is ballistic and ``apex = z_CM + vz_CM^2 / (2 g)``, as for the jumper.

Energy balance at take-off: spring energy released = change of (kinetic + gravitational
energy) + energy stored in the wire + the toe's work (zero for the exact constraint, up
to the integration error; reported). ``energy_residual_J`` is the difference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, SimulatorConfig

from drake_jump.demo.model import (
    POINTS,
    SEGMENTS,
    DemoDiagram,
    DemoParameters,
    build_demo_diagram,
    knee_flexion,
    spring_energy,
    wire_energy,
)
from drake_jump.model.skeleton import GRAVITY, apex_height, effective_energy
from drake_jump.util.errors import InputError


@dataclass(frozen=True)
class DemoJump:
    """One push-off from release to take-off (or to ``max_time``)."""

    wire_length: float
    """m (inf: no wire)."""
    took_off: bool
    time: np.ndarray
    """s, (n,): the integrator's steps, the last at take-off."""
    q: np.ndarray
    """(n, 4): rail (m), hip, knee, ankle (rad)."""
    v: np.ndarray
    """(n, 4)."""
    toe_force: np.ndarray
    """Force of the floor on the toe (x, z), N, (n, 2)."""
    wire_force: np.ndarray
    """Wire tension, N, (n,)."""
    points: np.ndarray
    """Stick points of :data:`~drake_jump.demo.model.POINTS`, (x, z) m, (n, 5, 2)."""
    wire_points: np.ndarray
    """Wire attachment points (thigh, heel), (x, z) m, (n, 2, 2)."""
    cm: np.ndarray
    """Whole-body CM position (x, z), m, (n, 2)."""
    numbers: dict
    """Scalars at take-off: see :func:`takeoff_numbers`."""


def _reset(demo: DemoDiagram, wire_length: float) -> None:
    plant, forces, ctx = demo.plant, demo.forces, demo.context
    pc = plant.GetMyMutableContextFromRoot(ctx)
    fc = forces.GetMyMutableContextFromRoot(ctx)
    ctx.SetTime(0.0)
    plant.SetPositions(pc, demo.initial_positions())
    plant.SetVelocities(pc, np.zeros(plant.num_velocities()))
    toe = plant.CalcPointsPositions(
        pc, plant.GetFrameByName("foot"), np.zeros(3), plant.world_frame()
    )
    forces.set_toe_anchor(fc, toe[[0, 2], 0])
    forces.set_wire_length(fc, wire_length)
    fc.get_mutable_continuous_state_vector().SetFromVector(np.zeros(2))
    for logger in demo.loggers.values():
        logger.FindMutableLog(ctx).Clear()
    # a fresh integrator: a run must not depend on the previous run's step size
    config = SimulatorConfig(
        integration_scheme="runge_kutta5", accuracy=demo.params.accuracy, max_step_size=0.005
    )
    ApplySimulatorConfig(config, demo.simulator)
    ctx.SetAccuracy(demo.params.accuracy)


def initial_wire_distance(demo: DemoDiagram) -> float:
    """Distance (m) between the wire's attachment points at release: the shortest wire
    that leaves the model its posture (a wire of this length is just taut)."""
    plant = demo.plant
    pc = plant.CreateDefaultContext()
    plant.SetPositions(pc, demo.initial_positions())
    a, b = (
        plant.CalcPointsPositions(pc, plant.GetFrameByName(n), np.zeros(3), plant.world_frame())
        for n in ("wire_thigh", "wire_heel")
    )
    return float(np.linalg.norm(b - a))


def simulate_demo(demo: DemoDiagram, wire_length: float) -> DemoJump:
    """Release the model with a wire of ``wire_length`` (m; inf: none) and simulate to
    take-off (the vertical toe force reaching zero) or ``params.max_time``."""
    if not wire_length >= initial_wire_distance(demo) - 1e-12:
        raise InputError(
            f"wire length {wire_length} m: shorter than the attachment distance at release "
            f"({initial_wire_distance(demo):.4f} m), the model cannot start in its posture"
        )
    _reset(demo, wire_length)
    demo.simulator.Initialize()
    status = demo.simulator.AdvanceTo(demo.params.max_time)
    took_off = status.reason() == status.ReturnReason.kReachedTerminationCondition
    return _collect(demo, wire_length, took_off)


def _collect(demo: DemoDiagram, wire_length: float, took_off: bool) -> DemoJump:
    ctx, plant, forces, p = demo.context, demo.plant, demo.forces, demo.params
    pc = plant.GetMyMutableContextFromRoot(ctx)
    fc = forces.GetMyMutableContextFromRoot(ctx)
    logs = {name: lg.FindLog(ctx) for name, lg in demo.loggers.items()}
    t = logs["state"].sample_times().copy()
    x = logs["state"].data().T.copy()
    toe = logs["toe_force"].data().T.copy()
    wire = logs["wire_force"].data()[0].copy()
    # the state at the end (take-off) if the last step's sample is not there
    if t.size == 0 or ctx.get_time() > t[-1]:
        f = forces.forces(fc)
        t = np.append(t, ctx.get_time())
        x = np.vstack([x, plant.GetPositionsAndVelocities(pc)])
        toe = np.vstack([toe, f.toe_force])
        wire = np.append(wire, f.wire_force)
    toe_work, wire_loss = fc.get_continuous_state_vector().CopyToVector()
    kin = _kinematics(demo, x)
    n = len(t)
    q, v = x[:, :4], x[:, 4:]
    distance = np.linalg.norm(kin["wire"][:, 1] - kin["wire"][:, 0], axis=1)
    numbers = takeoff_numbers(p, kin, knee_flexion(q), distance, wire_length)
    numbers.update(
        {
            "took_off": bool(took_off),
            "takeoff_time_s": float(t[-1]),
            "toe_work_J": float(toe_work),
            "wire_loss_J": float(wire_loss),
            "min_wire_force_N": float(wire.min()) if n else 0.0,
            "max_wire_force_N": float(wire.max()) if n else 0.0,
        }
    )
    numbers["energy_residual_J"] = (
        numbers["kinetic_energy_J"]
        + numbers["potential_energy_gain_J"]
        + numbers["wire_energy_J"]
        + numbers["wire_loss_J"]
        - numbers["toe_work_J"]
        - numbers["spring_energy_released_J"]
    )
    numbers["energy_residual_fraction"] = (
        numbers["energy_residual_J"] / numbers["spring_energy_released_J"]
    )
    return DemoJump(
        wire_length=float(wire_length),
        took_off=took_off,
        time=t,
        q=q,
        v=v,
        toe_force=toe,
        wire_force=wire,
        points=kin["points"],
        wire_points=kin["wire"],
        cm=kin["cm"],
        numbers=numbers,
    )


def _kinematics(demo: DemoDiagram, x: np.ndarray) -> dict[str, np.ndarray]:
    """Per sample: stick points, wire points, segment CM positions and velocities,
    angular velocities, masses and central inertias (Iyy), from the plant."""
    plant = demo.plant
    pc = plant.CreateDefaultContext()
    bodies = [plant.GetBodyByName(s) for s in SEGMENTS]
    spatial = [b.CalcSpatialInertiaInBodyFrame(pc) for b in bodies]
    masses = np.array([s.get_mass() for s in spatial])
    com = [s.get_com() for s in spatial]
    inertia = np.array(
        [
            s.CalcRotationalInertia()
            .ShiftToCenterOfMass(s.get_mass(), s.get_com())
            .CopyToFullMatrix3()[1, 1]
            for s in spatial
        ]
    )
    top = np.array([0.5, 0.0, 0.0])
    n = len(x)
    out = {
        "points": np.zeros((n, len(POINTS), 2)),
        "wire": np.zeros((n, 2, 2)),
        "seg_cm": np.zeros((n, 4, 2)),
        "seg_v": np.zeros((n, 4, 2)),
        "omega": np.zeros((n, 4)),
    }
    frames = [plant.GetFrameByName(f) for f in ("wire_thigh", "wire_heel")]
    for k in range(n):
        plant.SetPositionsAndVelocities(pc, x[k])
        for i, body in enumerate(bodies):
            pose = body.EvalPoseInWorld(pc)
            vel = body.EvalSpatialVelocityInWorld(pc)
            out["points"][k, i] = pose.translation()[[0, 2]]
            out["seg_cm"][k, i] = pose.multiply(com[i])[[0, 2]]
            out["seg_v"][k, i] = vel.Shift(pose.rotation().multiply(com[i])).translational()[[0, 2]]
            out["omega"][k, i] = -vel.rotational()[1]
        out["points"][k, 4] = bodies[3].EvalPoseInWorld(pc).multiply(top)[[0, 2]]
        for j, frame in enumerate(frames):
            out["wire"][k, j] = frame.CalcPoseInWorld(pc).translation()[[0, 2]]
    out["cm"] = np.einsum("s,nsk->nk", masses, out["seg_cm"]) / masses.sum()
    out["cm_v"] = np.einsum("s,nsk->nk", masses, out["seg_v"]) / masses.sum()
    out["masses"] = masses
    out["inertia"] = inertia
    return out


def takeoff_numbers(
    params: DemoParameters,
    kin: dict[str, np.ndarray],
    flexion: np.ndarray,
    wire_distance: np.ndarray,
    wire_length: float,
) -> dict[str, float]:
    """Jump height, energies at take-off (the last sample) and the efficacy ratio."""
    m = kin["masses"]
    mass = float(m.sum())
    z, vx, vz = kin["cm"][:, 1], kin["cm_v"][:, 0], kin["cm_v"][:, 1]
    relative = kin["seg_v"] - kin["cm_v"][:, None, :]
    effective = effective_energy(mass, z, vz)
    rotational = 0.5 * (kin["inertia"] * kin["omega"] ** 2).sum(axis=1)
    horizontal = 0.5 * mass * vx**2
    relative_ke = 0.5 * np.einsum("s,nsk,nsk->n", m, relative, relative)
    kinetic = 0.5 * (vz**2 * mass) + horizontal + rotational + relative_ke
    potential = mass * GRAVITY * z
    released = float(spring_energy(params, flexion[0]) - spring_energy(params, flexion[-1]))
    gain = float(effective[-1] - effective[0])
    return {
        "wire_length_m": float(wire_length),
        "initial_cm_height_m": float(z[0]),
        "apex_height_m": apex_height(float(z[-1]), float(vz[-1])),
        "rise_m": apex_height(float(z[-1]), float(vz[-1])) - float(z[0]),
        "takeoff_cm_height_m": float(z[-1]),
        "takeoff_vertical_velocity_m_s": float(vz[-1]),
        "takeoff_knee_flexion_deg": math.degrees(float(flexion[-1])),
        "spring_energy_stored_J": float(spring_energy(params, flexion[0])),
        "spring_energy_released_J": released,
        "effective_energy_gain_J": gain,
        "rotational_energy_J": float(rotational[-1]),
        "cm_horizontal_kinetic_energy_J": float(horizontal[-1]),
        "relative_motion_energy_J": float(relative_ke[-1]),
        "kinetic_energy_J": float(kinetic[-1]),
        "potential_energy_gain_J": float(potential[-1] - potential[0]),
        "wire_energy_J": float(wire_energy(params, wire_distance[-1], wire_length)),
        "efficacy_ratio": gain / released if released > 0 else float("nan"),
    }


DEFAULT_SLACKS: tuple[float, ...] = (0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05)
"""Default sweep: wire lengths as slack at release, m (wire length minus the attachment
distance in the start posture), plus the model without a wire."""


def default_wire_lengths(demo: DemoDiagram) -> list[float]:
    """The default sweep's wire lengths, m: :data:`DEFAULT_SLACKS` beyond the attachment
    distance at release, and inf (no wire)."""
    d0 = initial_wire_distance(demo)
    return [round(d0 + s, 4) for s in DEFAULT_SLACKS] + [math.inf]


@dataclass(frozen=True)
class Sweep:
    """Jumps of the model over wire lengths, in the order given."""

    params: DemoParameters
    initial_wire_distance: float
    jumps: list[DemoJump]

    def table(self) -> list[dict]:
        return [j.numbers for j in self.jumps]

    def best(self) -> DemoJump:
        """The highest jump among those that left the floor."""
        return max((j for j in self.jumps if j.took_off), key=lambda j: j.numbers["apex_height_m"])

    def to_dict(self) -> dict:
        return {
            "parameters": asdict(self.params),
            "initial_wire_distance_m": self.initial_wire_distance,
            "jumps": self.table(),
        }


def sweep(
    wire_lengths: Sequence[float] | None = None,
    params: DemoParameters | None = None,
    demo: DemoDiagram | None = None,
) -> Sweep:
    """Simulate the model for each wire length (m; inf: none) on one Diagram."""
    demo = demo or build_demo_diagram(params)
    lengths = default_wire_lengths(demo) if wire_lengths is None else list(wire_lengths)
    if not lengths:
        raise InputError("wire lengths: give at least one")
    return Sweep(
        demo.params, initial_wire_distance(demo), [simulate_demo(demo, L) for L in lengths]
    )
