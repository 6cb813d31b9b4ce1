"""The analysis framework of docs/model.md section 4: energies, work and efficacy of a push-off.

Pure functions of a :class:`~drake_jump.sim.simulation.SimulationResult` (and of the
:class:`~drake_jump.sim.simulation.Model` whose MultibodyPlant made it). The segment
quantities come from the plant itself (body poses, spatial velocities and spatial
inertias), never from a second copy of the equations of motion; the muscle quantities
come from the recorded MTC outputs and the pure functions of :mod:`drake_jump.model.physics`.

>>> model = load_model("revised")
>>> result = simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> energy = energy_bookkeeping(result, model)
>>> energy.efficacy_ratio           # effective energy gain / total MTC work
>>> work = work_bookkeeping(result, model)
>>> work.ce.positive[-1]            # positive CE work per MTC at take-off, J (6,)

Energy decomposition (König's theorem, exact for any multibody system): with M the
total mass, v the whole-body CM velocity and, per segment i, mass m_i, CM velocity v_i,
angular velocity w_i and central inertia I_i,

    E_total = PE + 1/2 M v_z^2     (effective energy)
            + 1/2 M v_x^2          (horizontal kinetic energy of the CM)
            + sum 1/2 w_i . I_i w_i            (rotational energy)
            + sum 1/2 m_i |v_i - v|^2          (segment motion relative to the CM)

Work (docs/model.md section 4): MTC work = integral of F_SE d(-l_OI), CE work = integral of
F_CE d(-l_CE), SE work = MTC work - CE work (energy stored in and returned by the
tendon; it includes the parallel element's work, which is zero in squat jumps because
the PE carries no force there).
"""

from __future__ import annotations

import json
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.model import physics
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, SEGMENT_NAMES, parameters_from_dict
from drake_jump.model.skeleton import effective_energy, geometry_angles
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.summary import summarize
from drake_jump.util.errors import InputError

POINT_NAMES: tuple[str, ...] = ("toe", "ankle", "knee", "hip", "hat_top")
"""Points of a stick figure, from the ground up: the four hinges and the top of the HAT."""

ENERGY_COMPONENTS: tuple[str, ...] = (
    "effective",
    "cm_horizontal_kinetic",
    "rotational",
    "relative_motion",
)
"""The parts of the total mechanical energy, in the order of :class:`EnergyBookkeeping`."""

N_MUSCLES = len(MUSCLE_NAMES)
N_JOINTS = len(JOINT_NAMES)
N_SEGMENTS = len(SEGMENT_NAMES)


# ----------------------------------------------------------------------------- the model


_MODEL_CACHE: dict[str, Model] = {}


def cached_model(
    parameters: dict[str, Any], manipulations: Sequence[str] = (), where: str = "parameters"
) -> Model:
    """A Model of the parameter set ``parameters`` (a mapping in the YAML schema, as in
    ``SimulationResult.parameters`` and result files), built once per set and reused.

    Raises ParameterError naming ``where`` when the mapping is not a valid set.
    """
    params = parameters_from_dict(parameters, source=where)
    key = json.dumps([params.to_dict(), list(manipulations)], sort_keys=True, default=str)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = Model(params, tuple(manipulations))
    return _MODEL_CACHE[key]


def model_for(result: SimulationResult, model: Model | None = None) -> Model:
    """The Model whose plant made ``result``.

    ``model`` when given (it must hold the result's parameter set: energies and work
    computed with another set's masses or MTC geometry would be wrong silently), else
    :func:`cached_model` of ``result.parameters``, so that many analyses of one
    condition build its Diagram once.
    """
    if model is not None:
        if result.parameters and model.parameters.to_dict() != result.parameters:
            raise InputError(
                f"the model {model.name!r} does not hold the parameter set of this result "
                f"({result.model!r}): pass the result's own model or none"
            )
        return model
    if not result.parameters:
        raise InputError("the result carries no parameter set: pass its model explicitly")
    return cached_model(
        result.parameters, result.manipulations, where=f"<parameters of {result.model}>"
    )


# ----------------------------------------------------------------------------- kinematics


@dataclass(frozen=True)
class SegmentKinematics:
    """Positions, velocities and energies of the four segments, from the plant.

    ``n`` instants; segments in the order of :data:`~drake_jump.model.params.SEGMENT_NAMES`;
    planar vectors are (x, z) in the world frame (the jumper faces +x, gravity is -z).
    """

    time: np.ndarray
    """s, (n,)."""
    joint_positions: np.ndarray
    """Points of :data:`POINT_NAMES` (toe, ankle, knee, hip, top of HAT), m, (n, 5, 2)."""
    cm_positions: np.ndarray
    """Segment centres of mass, m, (n, 4, 2)."""
    cm_velocities: np.ndarray
    """Segment CM velocities, m/s, (n, 4, 2)."""
    angular_velocities: np.ndarray
    """Segment angular velocities, rad/s, counter-clockwise in the x-z plane, (n, 4)."""
    masses: np.ndarray
    """Segment masses, kg, (4,)."""
    potential_energy: np.ndarray
    """m_i g z_i relative to the floor, J, (n, 4) (the plant's gravity field)."""
    translational_kinetic_energy: np.ndarray
    """1/2 m_i |v_i|^2, J, (n, 4)."""
    rotational_kinetic_energy: np.ndarray
    """1/2 w_i . I_i w_i with I_i about the segment's CM, J, (n, 4)."""

    @property
    def whole_body_cm_position(self) -> np.ndarray:
        """Mass-weighted mean of the segment CMs, m, (n, 2)."""
        return np.einsum("s,nsk->nk", self.masses, self.cm_positions) / self.masses.sum()

    @property
    def whole_body_cm_velocity(self) -> np.ndarray:
        """Mass-weighted mean of the segment CM velocities, m/s, (n, 2)."""
        return np.einsum("s,nsk->nk", self.masses, self.cm_velocities) / self.masses.sum()


def _interpolate(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Column-wise linear interpolation of ``values`` (n, k) at the instants ``at`` (m,)."""
    return np.stack([np.interp(at, time, values[:, j]) for j in range(values.shape[1])], axis=1)


_AT_SAMPLES: dict[int, tuple[weakref.ref, Any, SegmentKinematics]] = {}
"""id(result) -> (the result, the plant, its kinematics at every sample): a report,
its tables and figures read the same result's kinematics many times."""


def segment_kinematics(
    result: SimulationResult, model: Model | None = None, times: np.ndarray | None = None
) -> SegmentKinematics:
    """Segment poses, velocities and energies at every sample (or at ``times``, s).

    The plant is set to the recorded state (q, v) of each instant; with ``times`` the
    state is first interpolated linearly between samples (for stick figures and
    animations at fixed intervals). Per body B: its pose X_WB (origin at the segment's
    distal joint, x axis along the segment), the translational velocity of its CM and
    its spatial velocity, and its spatial inertia.

    At every sample (no ``times``) the kinematics of a result are computed once per
    plant and kept while the result lives (results are not changed once made); their
    arrays are read-only.
    """
    model = model_for(result, model)
    plant = model.jumper.plant
    if times is None:
        key = id(result)
        kept = _AT_SAMPLES.get(key)
        if kept is not None and kept[0]() is result and kept[1] is plant:
            return kept[2]
        kin = _segment_kinematics(result, model, None)
        for array in vars(kin).values():
            if isinstance(array, np.ndarray):
                array.setflags(write=False)
        _AT_SAMPLES[key] = (
            weakref.ref(result, lambda _, k=key: _AT_SAMPLES.pop(k, None)),
            plant,
            kin,
        )
        return kin
    return _segment_kinematics(result, model, times)


def _segment_kinematics(
    result: SimulationResult, model: Model, times: np.ndarray | None
) -> SegmentKinematics:
    plant = model.jumper.plant
    if times is None:
        t, q, v = result.time, result.q, result.v
    else:
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if t.size and (t.min() < result.time[0] - 1e-12 or t.max() > result.time[-1] + 1e-12):
            raise InputError(
                f"times must lie within the push-off [{result.time[0]}, {result.time[-1]}] s"
            )
        q, v = _interpolate(result.time, result.q, t), _interpolate(result.time, result.v, t)
    pc = plant.CreateDefaultContext()
    bodies = [plant.GetBodyByName(name) for name in SEGMENT_NAMES]
    gravity = plant.gravity_field().gravity_vector()
    masses = np.empty(N_SEGMENTS)
    com_in_body, central_inertia = [], []
    for i, body in enumerate(bodies):
        inertia = body.CalcSpatialInertiaInBodyFrame(pc)
        masses[i] = inertia.get_mass()
        com_in_body.append(inertia.get_com())
        central_inertia.append(
            inertia.CalcRotationalInertia().ShiftToCenterOfMass(masses[i], inertia.get_com())
        )
    hat_length = float(model.jumper.skeleton.segment_lengths[SEGMENT_NAMES.index("hat")])
    hat_top_in_body = np.array([hat_length, 0.0, 0.0])

    n = len(t)
    points = np.zeros((n, len(POINT_NAMES), 2))
    cm_p, cm_v = np.zeros((n, N_SEGMENTS, 2)), np.zeros((n, N_SEGMENTS, 2))
    omega = np.zeros((n, N_SEGMENTS))
    pe, ke_t, ke_r = (np.zeros((n, N_SEGMENTS)) for _ in range(3))
    xz = [0, 2]
    for k in range(n):
        plant.SetPositionsAndVelocities(pc, np.concatenate([q[k], v[k]]))
        for i, body in enumerate(bodies):
            pose = body.EvalPoseInWorld(pc)
            spatial_velocity = body.body_frame().CalcSpatialVelocityInWorld(pc)
            p_cm = pose.multiply(com_in_body[i])
            v_cm = spatial_velocity.Shift(pose.rotation().multiply(com_in_body[i])).translational()
            w = spatial_velocity.rotational()
            inertia_world = central_inertia[i].ReExpress(pose.rotation()).CopyToFullMatrix3()
            points[k, i] = pose.translation()[xz]
            if i == N_SEGMENTS - 1:
                points[k, i + 1] = pose.multiply(hat_top_in_body)[xz]
            cm_p[k, i] = p_cm[xz]
            cm_v[k, i] = v_cm[xz]
            # the hinges turn about -y: counter-clockwise in the x-z plane is -w_y
            omega[k, i] = -w[1]
            pe[k, i] = -masses[i] * float(gravity @ p_cm)
            ke_t[k, i] = 0.5 * masses[i] * float(v_cm @ v_cm)
            ke_r[k, i] = 0.5 * float(w @ inertia_world @ w)
    return SegmentKinematics(t.copy(), points, cm_p, cm_v, omega, masses, pe, ke_t, ke_r)


def ground_reaction(
    result: SimulationResult, model: Model | None = None, times: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Total force of the floor on the body (x, z; N, (m, 2)) and its centre of pressure
    (x, z; m, (m, 2)), at every sample or at ``times`` (s, interpolated).

    In the reference model the toe hinge is the only contact: the force is
    ``result.ground_reaction_force`` and the centre of pressure is the toe. A result
    with a heel contact (``heel_force`` not None) adds the heel's force, and the centre
    of pressure is the mean of the toe and heel points weighted by their vertical
    forces.
    """
    model = model_for(result, model)
    t = result.time if times is None else np.atleast_1d(np.asarray(times, dtype=float))
    toe_force = _interpolate(result.time, result.ground_reaction_force, t)
    kin = segment_kinematics(result, model, None if times is None else t)
    toe = kin.joint_positions[:, POINT_NAMES.index("toe")]
    heel_force = result.heel_force
    if heel_force is None:
        return toe_force, toe.copy()
    heel_force = _interpolate(result.time, np.asarray(heel_force, dtype=float), t)
    heel = _heel_positions(result, model, t)
    total = toe_force + heel_force
    vertical = np.clip(np.stack([toe_force[:, 1], heel_force[:, 1]], axis=1), 0.0, None)
    carried = vertical.sum(axis=1)
    share = np.divide(vertical[:, 1], carried, out=np.zeros_like(carried), where=carried > 0)
    return total, toe + share[:, None] * (heel - toe)


def _heel_positions(result: SimulationResult, model: Model, times: np.ndarray) -> np.ndarray:
    """World (x, z) of the heel point of ``model.parameters.heel_contact``, m, (m, 2)."""
    x, z = model.parameters.heel_contact.heel_in_foot
    plant = model.jumper.plant
    pc = plant.CreateDefaultContext()
    foot = plant.GetBodyByName("foot")
    q = _interpolate(result.time, result.q, times)
    out = np.zeros((len(times), 2))
    for k in range(len(times)):
        plant.SetPositions(pc, q[k])
        out[k] = foot.EvalPoseInWorld(pc).multiply(np.array([x, 0.0, z]))[[0, 2]]
    return out


# ----------------------------------------------------------------------------- energies


@dataclass(frozen=True)
class EnergyBookkeeping:
    """Mechanical energy of the jumper over the push-off and its decomposition (J, (n,)).

    The four components of :data:`ENERGY_COMPONENTS` sum to :attr:`total` (König's
    theorem; see the module docstring).
    """

    time: np.ndarray
    """s, (n,)."""
    segments: SegmentKinematics
    effective: np.ndarray
    """Potential energy + vertical kinetic energy of the whole-body CM, J."""
    cm_horizontal_kinetic: np.ndarray
    """Kinetic energy of the horizontal CM velocity, J."""
    rotational: np.ndarray
    """Sum of the segments' rotational kinetic energies about their CMs, J."""
    relative_motion: np.ndarray
    """Sum of 1/2 m_i |v_i - v_CM|^2: segment translation relative to the CM, J."""
    total_mtc_work: np.ndarray
    """Cumulative work of all six MTCs (the integrator state of the Diagram), J."""
    external_work: np.ndarray
    """Cumulative work done on the segments, J: the MTCs' and, with a heel contact, the
    heel's (the toe hinge does none)."""

    @property
    def potential(self) -> np.ndarray:
        """J, (n,)."""
        return self.segments.potential_energy.sum(axis=1)

    @property
    def kinetic(self) -> np.ndarray:
        """J, (n,)."""
        return self.segments.translational_kinetic_energy.sum(
            axis=1
        ) + self.segments.rotational_kinetic_energy.sum(axis=1)

    @property
    def total(self) -> np.ndarray:
        """Total mechanical energy of the segments, J, (n,)."""
        return self.potential + self.kinetic

    def component(self, name: str) -> np.ndarray:
        """One of :data:`ENERGY_COMPONENTS` by name, J, (n,)."""
        if name not in ENERGY_COMPONENTS:
            raise InputError(f"unknown energy component {name!r}: use one of {ENERGY_COMPONENTS}")
        return getattr(self, name)

    @property
    def residual(self) -> np.ndarray:
        """Energy-balance residual: change of total energy minus the work done on the
        segments (total MTC work, plus the heel's with a heel contact), J, (n,).

        The toe hinge does no work, so it is zero for an exact simulation (docs/model.md section 4).
        """
        return self.total - self.total[0] - self.external_work

    @property
    def efficacy_ratio(self) -> float:
        """(Effective energy at take-off - at the start) / total MTC work, dimensionless."""
        work = float(self.total_mtc_work[-1])
        gain = float(self.effective[-1] - self.effective[0])
        return gain / work if work > 0 else 0.0

    def at_takeoff(self) -> dict[str, float]:
        """The energies at take-off (last sample) and their changes from the start, J."""
        work = float(self.total_mtc_work[-1])
        external = float(self.external_work[-1])
        residual = float(self.residual[-1])
        out = {
            "effective_energy_start_J": float(self.effective[0]),
            "effective_energy_takeoff_J": float(self.effective[-1]),
            "effective_energy_gain_J": float(self.effective[-1] - self.effective[0]),
            "cm_horizontal_kinetic_energy_J": float(self.cm_horizontal_kinetic[-1]),
            "rotational_energy_J": float(self.rotational[-1]),
            "relative_motion_energy_J": float(self.relative_motion[-1]),
            "total_energy_gain_J": float(self.total[-1] - self.total[0]),
            "total_mtc_work_J": work,
            "efficacy_ratio": self.efficacy_ratio,
            "energy_balance_residual_J": residual,
            "energy_balance_residual_fraction": (
                residual / external if external > 0 else float("nan")
            ),
            "heel_work_J": external - work,
        }
        return out


def energy_bookkeeping(result: SimulationResult, model: Model | None = None) -> EnergyBookkeeping:
    """Energies per segment and the decomposition of docs/model.md section 4, at every sample."""
    seg = segment_kinematics(result, model)
    mass = seg.masses.sum()
    v_cm = seg.whole_body_cm_velocity
    relative = seg.cm_velocities - v_cm[:, None, :]
    horizontal, vertical = v_cm[:, 0], v_cm[:, 1]
    mtc_work = result.mtc_work.sum(axis=1)
    heel_work = result.heel_work
    return EnergyBookkeeping(
        time=seg.time,
        segments=seg,
        effective=effective_energy(mass, seg.whole_body_cm_position[:, 1], vertical),
        cm_horizontal_kinetic=0.5 * mass * horizontal**2,
        rotational=seg.rotational_kinetic_energy.sum(axis=1),
        relative_motion=0.5 * np.einsum("s,nsk,nsk->n", seg.masses, relative, relative),
        total_mtc_work=mtc_work,
        external_work=mtc_work if heel_work is None else mtc_work + np.asarray(heel_work),
    )


# ----------------------------------------------------------------------------- work


@dataclass(frozen=True)
class WorkSeries:
    """Power and cumulative work of k elements (MTCs or joints) over the push-off."""

    names: tuple[str, ...]
    """The k element names (:data:`MUSCLE_NAMES` or :data:`JOINT_NAMES`)."""
    power: np.ndarray
    """W at each sample, (n, k)."""
    total: np.ndarray
    """Cumulative work, J, (n, k)."""
    positive: np.ndarray
    """Cumulative work done while the power is positive, J, (n, k), >= 0."""
    negative: np.ndarray
    """Cumulative work done while the power is negative, J, (n, k), <= 0."""

    def at_takeoff(self, part: str = "total") -> dict[str, float]:
        """``total``, ``positive`` or ``negative`` work per element at take-off, J."""
        if part not in ("total", "positive", "negative"):
            raise InputError(f"unknown part {part!r}: use total, positive or negative")
        return {n: float(w) for n, w in zip(self.names, getattr(self, part)[-1], strict=True)}


@dataclass(frozen=True)
class WorkBookkeeping:
    """Work of the MTCs, their CEs and SEs, and of the joint moments over the push-off."""

    time: np.ndarray
    """s, (n,)."""
    mtc: WorkSeries
    """F_SE (-dl_OI/dt); cumulative work from the Diagram's exact work integrator."""
    ce: WorkSeries
    """F_CE (-dl_CE/dt); cumulative work from the Diagram's exact work integrator."""
    se: WorkSeries
    """MTC - CE: the tendon's (and PE's) power and work."""
    joint: WorkSeries
    """Joint moment times joint angular velocity (ankle, knee, hip), trapezoidal integral."""
    mtc_velocity: np.ndarray
    """d l_OI / dt per MTC, m/s, (n, 6), from the MTC length gradient and the joint
    angular velocities."""
    joint_moments: np.ndarray
    """Moment of each MTC about each joint, N m, (n, 6, 3): -F_SE dl_OI/dx_j, the
    generalized force on the geometry angle x_j (positive = counter-clockwise on the
    distal segment)."""

    @property
    def net_joint_moments(self) -> np.ndarray:
        """Sum over MTCs of the joint moments, N m, (n, 3)."""
        return self.joint_moments.sum(axis=1)


def cumulative_trapezoid(time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral of ``values`` (n, ...) over ``time`` (n,), from 0."""
    values = np.asarray(values, dtype=float)
    dt = np.diff(np.asarray(time, dtype=float)).reshape((-1,) + (1,) * (values.ndim - 1))
    steps = 0.5 * (values[1:] + values[:-1]) * dt
    return np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(steps, axis=0)])


def work_from_force_and_length(force: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Cumulative work of a force along a shortening length: integral of F d(-l), J.

    Trapezoidal in length; ``force`` (N) and ``length`` (m) are (n, k). It is the
    definition of docs/model.md section 4 (MTC: F_SE and l_OI; CE: F_CE and l_CE).
    """
    force = np.asarray(force, dtype=float)
    steps = 0.5 * (force[1:] + force[:-1]) * -np.diff(np.asarray(length, dtype=float), axis=0)
    return np.concatenate([np.zeros((1,) + force.shape[1:]), np.cumsum(steps, axis=0)])


def split_work(
    time: np.ndarray, power: np.ndarray, total: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative positive and negative work (J, (n, k) each) from sampled power (W, (n, k)).

    Between two samples the power is taken as linear, and a step in which it changes
    sign is split at its zero. With ``total`` (the exact cumulative work, (n, k)) each
    step's exact increment is shared between the two parts in proportion to their
    trapezoidal shares (without letting a part change sign), so that positive +
    negative == total at every sample.
    """
    power = np.asarray(power, dtype=float)
    p0, p1 = power[:-1], power[1:]
    dt = np.diff(np.asarray(time, dtype=float)).reshape((-1,) + (1,) * (power.ndim - 1))
    crossing = p0 * p1 < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(crossing, p0 / (p0 - p1), 0.0)  # fraction of the step before the zero
    # trapezoid of the linear interpolant, split at its zero
    whole = 0.5 * (p0 + p1) * dt
    first = np.where(crossing, 0.5 * p0 * s * dt, 0.0)
    second = np.where(crossing, 0.5 * p1 * (1.0 - s) * dt, 0.0)
    pos = np.where(crossing, np.maximum(first, 0) + np.maximum(second, 0), np.maximum(whole, 0))
    neg = np.where(crossing, np.minimum(first, 0) + np.minimum(second, 0), np.minimum(whole, 0))
    if total is not None:
        exact = np.diff(np.asarray(total, dtype=float), axis=0)
        delta = exact - (pos + neg)
        share = np.abs(pos) + np.abs(neg)
        with np.errstate(divide="ignore", invalid="ignore"):
            w_pos = np.where(share > 0, np.abs(pos) / share, (delta > 0).astype(float))
        pos = pos + delta * w_pos
        neg = neg + delta * (1.0 - w_pos)
        # where the correction exceeds a part (power ~ 0, rounding), it changes sides
        spill = np.maximum(neg, 0.0) + np.minimum(pos, 0.0)
        pos, neg = np.maximum(pos, 0.0), np.minimum(neg, 0.0)
        pos, neg = pos + np.maximum(spill, 0.0), neg + np.minimum(spill, 0.0)
    zero = np.zeros((1,) + power.shape[1:])
    return np.concatenate([zero, np.cumsum(pos, axis=0)]), np.concatenate(
        [zero, np.cumsum(neg, axis=0)]
    )


def _series(names, time, power, total) -> WorkSeries:
    pos, neg = split_work(time, power, total)
    return WorkSeries(tuple(names), power, total, pos, neg)


def mtc_length_gradients(result: SimulationResult, model: Model | None = None) -> np.ndarray:
    """d l_OI / d x_j (m/rad) of each MTC for the geometry angles, (n, 6, 3)."""
    model = model_for(result, model)
    table, _ = physics.pack(model.parameters)
    coefs = table[:, physics.COEF : physics.COEF + 3 * N_JOINTS]
    angles = geometry_angles(result.q)
    grad = np.zeros((len(result.time), N_MUSCLES, N_JOINTS))
    for k in range(len(result.time)):
        for i in range(N_MUSCLES):
            physics.mtc_length_gradient(coefs[i], angles[k], grad[k, i])
    return grad


def work_bookkeeping(result: SimulationResult, model: Model | None = None) -> WorkBookkeeping:
    """Power and work per MTC, CE, SE and joint over the push-off (docs/model.md section 4).

    Powers at the samples: MTC ``F_SE (-dl_OI/dt)``, CE ``F_CE (-dl_CE/dt)``, SE their
    difference, joint ``M_j dx_j/dt`` with ``M_j = -sum F_SE dl_OI/dx_j`` (whose sum over
    joints equals the sum of MTC powers: virtual work). Cumulative MTC and CE work are
    the Diagram's integrator states (exact up to the integrator accuracy); joint work
    is the trapezoidal integral of joint power.
    """
    grad = mtc_length_gradients(result, model)
    angular_velocity = geometry_angles(result.v)
    mtc_velocity = np.einsum("nmj,nj->nm", grad, angular_velocity)
    moments = -result.se_force[:, :, None] * grad
    mtc_power = -result.se_force * mtc_velocity
    ce_power = -result.ce_force * result.ce_velocity
    joint_power = moments.sum(axis=1) * angular_velocity
    t = result.time
    return WorkBookkeeping(
        time=t,
        mtc=_series(MUSCLE_NAMES, t, mtc_power, result.mtc_work),
        ce=_series(MUSCLE_NAMES, t, ce_power, result.ce_work),
        se=_series(MUSCLE_NAMES, t, mtc_power - ce_power, result.se_work),
        joint=_series(JOINT_NAMES, t, joint_power, cumulative_trapezoid(t, joint_power)),
        mtc_velocity=mtc_velocity,
        joint_moments=moments,
    )


def elastic_energies(
    result: SimulationResult, model: Model | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Energy stored in the SE and PE of each MTC, J, (n, 6) each.

    The integrals of the quadratic laws of docs/model.md section 2.2:
    ``k_SE (l_SE - l_slack)^3 / 3`` above slack and ``k_PE (l_CE - r_PE l_CE,opt)^3 / 3``
    above r_PE. The SE work of
    :func:`work_bookkeeping` equals the decrease of their sum (elastic elements return
    what they store), a check of the work integrals that needs no quadrature.
    """
    model = model_for(result, model)
    table, const = physics.pack(model.parameters)
    stretch = np.maximum(result.mtc_length - result.ce_length - table[:, physics.LSE_SLACK], 0.0)
    pe_stretch = np.maximum(result.ce_length - const[physics.R_PE] * table[:, physics.LCE_OPT], 0)
    return table[:, physics.KSE] * stretch**3 / 3.0, table[:, physics.KPE] * pe_stretch**3 / 3.0


# ----------------------------------------------------------------------------- together


@dataclass(frozen=True)
class JumpAnalysis:
    """Energies and work of one push-off, with the numbers its report tables show."""

    result: SimulationResult
    energy: EnergyBookkeeping
    work: WorkBookkeeping

    def takeoff_numbers(self) -> dict[str, Any]:
        """Scalars at take-off: jump summary, energies, efficacy and work per element."""
        s = self.result.summary or summarize(self.result)
        out: dict[str, Any] = {
            key: s[key]
            for key in (
                "apex_height_m",
                "initial_cm_height_m",
                "rise_m",
                "takeoff_time_s",
                "takeoff_cm_height_m",
                "takeoff_vertical_velocity_m_s",
                "takeoff_horizontal_velocity_m_s",
            )
            if key in s
        }
        out.update(self.energy.at_takeoff())
        for element in ("mtc", "ce", "se"):
            series: WorkSeries = getattr(self.work, element)
            for part in ("total", "positive", "negative"):
                out[f"{element}_work_{part}_J"] = series.at_takeoff(part)
        for part in ("total", "positive", "negative"):
            out[f"joint_work_{part}_J"] = self.work.joint.at_takeoff(part)
        return out


def analyse(result: SimulationResult, model: Model | None = None) -> JumpAnalysis:
    """Energies and work of ``result``: :func:`energy_bookkeeping`, :func:`work_bookkeeping`."""
    model = model_for(result, model)
    return JumpAnalysis(result, energy_bookkeeping(result, model), work_bookkeeping(result, model))
