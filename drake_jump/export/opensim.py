"""The jumper as an OpenSim 4.6 model (``.osim``), a simulated jump as OpenSim files,
and the forward simulation of the exported model in OpenSim.

>>> to_opensim(load_model("revised"), "jumper.osim")          # the model, squat posture
>>> write_opensim_jump(result, "jump")                         # jump_coordinates.mot, ...

OpenSim is imported only inside the functions that need it (``pip install
drake_jump[opensim]``); without it they raise a one-line InputError saying so.

Mapping (also written into the ``.osim`` file's ``publications`` notes, and in the README)
------------------------------------------------------------------------------------------

**Axes.** Our sagittal plane is x (forward) - z (up), the hinges turn about -y. OpenSim's
y is up and its pin joints turn about the joint frames' z axis. A point (x, y, z) of ours
is the point (x, z, -y) of OpenSim (a rotation of +90 deg about x): forward stays X, up is
Y, and our -y (the hinge axis) is OpenSim's +Z. So a positive OpenSim pin coordinate turns
counter-clockwise in the X-Y plane seen from +Z, exactly as a positive Drake coordinate
turns in the x-z plane, and the coordinates are ours unchanged:

    q_toe = phi1, q_ankle = phi2 - phi1, q_knee = phi3 - phi2, q_hip = phi4 - phi3  (rad)

(docs/model.md 1; not the anatomical angles). Gravity is (0, -9.81, 0).

**Bodies.** foot, shank, thigh, hat with the plant's mass, CM and inertia about the CM
(rotated into OpenSim's axes, I' = R I R^T); each body frame has its origin at the
segment's distal joint and its X axis along the segment, as in the SDF. The joints are
pins toe (ground-foot, at the origin), ankle, knee and hip, placed at the plant's joint
frames. Default values: the posture's q; ranges: :data:`COORDINATE_RANGES` (widened to
hold the posture), not clamped.

**Paths.** Each MTC's origin-to-insertion length l_OI = sum_j (a0_j + a1_j x_j + a2_j
x_j^2) (docs/model.md 2.1) is a polynomial in the geometry angles x_j = q_ankle, q_knee,
q_hip, i.e. in OpenSim's coordinates themselves: a ``FunctionBasedPath`` whose length
function is a ``MultivariatePolynomialFunction`` of the spanned coordinates, its
coefficients the a's in OpenSim's monomial order (:func:`polynomial_terms`), the
constants summed. Length, lengthening speed and moment arms (-dl/dq) are then those of
drake_jump to rounding error.

**Muscles.** ``DeGrooteFregly2016Muscle``: max_isometric_force = F_max,
optimal_fiber_length = l_CE,opt, tendon_slack_length = l_SE,slack,
tendon_strain_at_one_norm_force = the SE strain at F_max (0.04), max_contraction_velocity
= b_rel / a_rel (l_CE,opt/s: our unloaded CE velocity at full activation, 12.68),
pennation 0, passive_fiber_strain_at_one_norm_force = the strain at which our PE carries
F_max, r_PE + sqrt(2) (1 + width - r_PE) - 1.

**What does not map.** The curves are OpenSim's, not ours: the van Soest & Bobbert (1993)
CE (force-length parabola of half-width 0.56, Hill hyperbola with a* and b* depending on
length and active state, the eccentric branch with its kink at v = 0 and linear tail)
becomes DeGroote-Fregly's Gaussian force-length and sinh force-velocity curves; our
quadratic SE becomes their exponential tendon curve (same strain at F_max); our PE (zero
below r_PE l_CE,opt) their exponential passive curve. Hatze's excitation dynamics
(calcium with rate m, active state a sigmoid of calcium with length-dependent sensitivity)
becomes their first-order activation dynamics (time constants 15 ms / 60 ms): STIM is not
their excitation, and the exported jump writes our STIM and our active state
side by side. The toe is a pin: nothing in OpenSim ends the push-off at take-off, and the
ground reaction file is for display (with the toe pinned, applying it would count it twice).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.control.base import Control
from drake_jump.model import physics
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, MuscleParameters
from drake_jump.model.skeleton import GRAVITY, JOINTS, SEGMENTS, posture_to_positions
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.util.errors import InputError
from drake_jump.util.files import atomic_write_bytes, check_output_file

INSTALL_HINT = "pip install drake_jump[opensim]"

COORDINATES: tuple[str, ...] = tuple(f"q_{name}" for name in JOINTS)
"""OpenSim coordinate names, in the order of our q: q_toe, q_ankle, q_knee, q_hip."""

COORDINATE_RANGES: dict[str, tuple[float, float]] = {
    "q_toe": (1.0, math.pi),
    "q_ankle": (-2.4, 0.0),
    "q_knee": (0.0, 2.6),
    "q_hip": (-2.6, 0.35),
}
"""rad: the GUI's slider ranges (anatomical ankle 42-180, knee 31-180, hip 31-200 deg;
the toe from the foot raised 57 deg to flat behind the toe): they hold every shipped
posture and the push-offs of the optimal jumps."""

R_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Rotation from our axes to OpenSim's: (x, y, z) -> (x, z, -y)."""

SWITCH_RISE_S = 1e-3
"""s: an instant switch of the exported excitation is a linear rise over this time (the
OpenSim integrator needs a continuous control)."""


def import_opensim():
    """The ``opensim`` module, else a one-line InputError naming the extra to install."""
    try:
        import opensim
    except ImportError as err:
        raise InputError(f"OpenSim is not installed ({err}): {INSTALL_HINT}") from None
    # OpenSim logs to ./opensim.log by default: a file in whatever folder the user is in
    opensim.Logger.removeFileSink()
    return opensim


def to_opensim_axes(vector) -> np.ndarray:
    """A vector of ours in OpenSim's axes."""
    return R_OPENSIM @ np.asarray(vector, dtype=float)


# ----------------------------------------------------------------------------- paths


def polynomial_terms(dimension: int, order: int) -> list[tuple[int, ...]]:
    """The exponents of each monomial of OpenSim's MultivariatePolynomialFunction, in
    the order of its coefficients: the first variable's exponent outermost, ascending,
    each inner variable's ascending within the total order (e.g. dimension 2, order 2:
    1, y, y^2, x, xy, x^2)."""

    def rest(dim: int, left: int) -> list[tuple[int, ...]]:
        if dim == 0:
            return [()]
        return [(e, *tail) for e in range(left + 1) for tail in rest(dim - 1, left - e)]

    return rest(dimension, order)


@dataclass(frozen=True)
class PathPolynomial:
    """l_OI of one MTC as a polynomial of the OpenSim coordinates it spans."""

    joints: tuple[int, ...]
    """Indices into :data:`~drake_jump.model.params.JOINT_NAMES` of the spanned joints."""
    order: int
    coefficients: tuple[float, ...]
    """In the order of :func:`polynomial_terms` (len(joints), order)."""

    @property
    def coordinates(self) -> tuple[str, ...]:
        return tuple(f"q_{JOINT_NAMES[j]}" for j in self.joints)


def path_polynomial(muscle: MuscleParameters) -> PathPolynomial:
    """The exact monomial expansion of ``muscle``'s l_OI (docs/model.md 2.1) in the
    coordinates of the joints it spans (a joint whose a1 and a2 are zero adds only its
    constant). An MTC spanning none keeps the ankle with zero slope."""
    coefs = [muscle.mtc_length[j] for j in JOINT_NAMES]
    joints = tuple(j for j, (_, a1, a2) in enumerate(coefs) if a1 != 0.0 or a2 != 0.0) or (0,)
    order = 2 if any(coefs[j][2] != 0.0 for j in joints) else 1
    constant = math.fsum(c[0] for c in coefs)
    out = []
    for exponents in polynomial_terms(len(joints), order):
        nonzero = [(k, e) for k, e in enumerate(exponents) if e > 0]
        if not nonzero:
            out.append(constant)
        elif len(nonzero) == 1:
            k, e = nonzero[0]
            out.append(float(coefs[joints[k]][e]))
        else:
            out.append(0.0)  # l_OI is a sum over joints: no cross terms
    return PathPolynomial(joints, order, tuple(out))


# ----------------------------------------------------------------------------- the model


def mapping_notes(model: Model) -> str:
    """The text of the mapping written into the ``.osim`` file."""
    ce = model.parameters.contractile
    return (
        f"drake_jump parameter set {model.name!r}"
        + (f" with {', '.join(model.manipulations)}" if model.manipulations else "")
        + ". Coordinates q_toe = phi1, q_ankle = phi2 - phi1, q_knee = phi3 - phi2, "
        "q_hip = phi4 - phi3 (rad; the geometry angles of drake_jump's docs/model.md 1, "
        "not anatomical). Axes: drake_jump's (x, y, z) is OpenSim's (x, z, -y); the hinges "
        "turn about +Z. MTC paths: FunctionBasedPath, the MultivariatePolynomialFunction "
        "of drake_jump's l_OI polynomial in the spanned coordinates (exact). Muscles: "
        "DeGrooteFregly2016Muscle with max_isometric_force = F_max, optimal_fiber_length "
        "= l_CE,opt, tendon_slack_length = l_SE,slack, tendon_strain_at_one_norm_force = "
        "SE strain at F_max, max_contraction_velocity = b_rel/a_rel = "
        f"{ce.hill_b_rel / ce.hill_a_rel:.4g} l_opt/s, pennation 0, "
        "passive_fiber_strain_at_one_norm_force = strain where drake_jump's PE carries "
        "F_max. Not mapped: the van Soest & Bobbert (1993) contractile element "
        "(parabolic force-length, Hill hyperbola with length- and activation-dependent "
        "a and b, eccentric branch), the quadratic tendon and PE (OpenSim's curves are "
        "used), and Hatze's excitation dynamics with length-dependent calcium "
        "sensitivity (OpenSim's first-order activation is used: drake_jump's STIM is "
        "not its excitation)."
    )


def _check_joint(plant, name: str):
    joint = plant.GetJointByName(name)
    axis = np.asarray(joint.revolute_axis())
    poses = (
        joint.frame_on_parent().GetFixedPoseInBodyFrame(),
        joint.frame_on_child().GetFixedPoseInBodyFrame(),
    )
    if not np.allclose(axis, [0.0, -1.0, 0.0]) or any(
        not np.allclose(p.rotation().matrix(), np.eye(3)) for p in poses
    ):
        raise InputError(
            f"skeleton joint {name!r}: OpenSim export needs a hinge about -y between frames "
            "aligned with the bodies (as in the shipped SDFs)"
        )
    return joint, poses[0].translation(), poses[1].translation()


def _vec3(osim, values) -> Any:
    v = [float(x) for x in values]
    return osim.Vec3(v[0], v[1], v[2])


def build_opensim_model(model: Model, posture: str | Sequence[float] | None = None):
    """The jumper as an ``opensim.Model`` (see the module docstring), the coordinates'
    defaults at ``posture`` (a name of the set, four segment angles, or the default)."""
    osim = import_opensim()
    name, phi = model.resolve_posture(posture)
    q0 = posture_to_positions(phi)
    plant = model.plant
    om = osim.Model()
    om.setName(f"drake_jump_{model.name}")
    om.set_gravity(osim.Vec3(0.0, -GRAVITY, 0.0))
    om.set_credits("drake_jump (van Soest & Bobbert 1993; Bobbert 2009)")
    om.set_publications(mapping_notes(model) + f" Default posture: {name}.")
    bodies = {"world": om.getGround()}
    for seg in SEGMENTS:
        body = plant.GetBodyByName(seg)
        m_bo = body.default_spatial_inertia()
        com = m_bo.get_com()
        inertia = m_bo.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
        inertia = R_OPENSIM @ inertia @ R_OPENSIM.T
        ob = osim.Body(
            seg,
            float(body.default_mass()),
            _vec3(osim, to_opensim_axes(com)),
            osim.Inertia(
                inertia[0, 0],
                inertia[1, 1],
                inertia[2, 2],
                inertia[0, 1],
                inertia[0, 2],
                inertia[1, 2],
            ),
        )
        om.addBody(ob)
        bodies[seg] = ob
    zero = osim.Vec3(0.0, 0.0, 0.0)
    for i, jname in enumerate(JOINTS):
        joint, p_parent, p_child = _check_joint(plant, jname)
        pj = osim.PinJoint(
            jname,
            bodies[joint.parent_body().name()],
            _vec3(osim, to_opensim_axes(p_parent)),
            zero,
            bodies[joint.child_body().name()],
            _vec3(osim, to_opensim_axes(p_child)),
            zero,
        )
        coord = pj.updCoordinate()
        coord.setName(COORDINATES[i])
        lo, hi = COORDINATE_RANGES[COORDINATES[i]]
        coord.setRangeMin(min(lo, float(q0[i])))
        coord.setRangeMax(max(hi, float(q0[i])))
        coord.setDefaultValue(float(q0[i]))
        coord.setDefaultClamped(False)
        om.addJoint(pj)
    ce = model.parameters.contractile
    vmax = ce.hill_b_rel / ce.hill_a_rel
    for muscle in model.parameters.muscles:
        om.addForce(_muscle(osim, muscle, vmax, ce.pe_rest_length_rel))
    om.finalizeConnections()
    return om


def _muscle(osim, muscle: MuscleParameters, vmax: float, r_pe: float):
    poly = path_polynomial(muscle)
    function = osim.MultivariatePolynomialFunction()
    function.setDimension(len(poly.joints))
    function.setOrder(poly.order)
    coefs = osim.Vector(len(poly.coefficients), 0.0)
    for k, c in enumerate(poly.coefficients):
        coefs.set(k, float(c))
    function.setCoefficients(coefs)
    path = osim.FunctionBasedPath()
    path.setName("path")
    coordinate_paths = [f"/jointset/{c[2:]}/{c}" for c in poly.coordinates]
    # a list, not osim.StdVectorString: once ezc3d has converted a list of strings (a C3D
    # file's labels), SWIG's shared record of std::vector<std::string> is ezc3d's, and
    # OpenSim then refuses its own StdVectorString (a list is converted either way)
    path.setCoordinatePaths(list(coordinate_paths))
    path.setLengthFunction(function)
    m = osim.DeGrooteFregly2016Muscle()
    m.setName(muscle.name)
    m.set_path(path)
    m.set_max_isometric_force(muscle.max_isometric_force)
    m.set_optimal_fiber_length(muscle.optimal_ce_length)
    m.set_tendon_slack_length(muscle.tendon_slack_length)
    m.set_tendon_strain_at_one_norm_force(muscle.tendon_strain_at_max_force)
    m.set_max_contraction_velocity(vmax)
    m.set_pennation_angle_at_optimal(0.0)
    width = muscle.force_length_width
    m.set_passive_fiber_strain_at_one_norm_force(r_pe + math.sqrt(2.0) * (1 + width - r_pe) - 1)
    m.set_ignore_tendon_compliance(False)
    m.set_tendon_compliance_dynamics_mode("explicit")
    m.set_default_activation(0.01)
    return m


def _write_via_temporary(path: Path, write: Callable[[str], Any]) -> Path:
    """Let ``write(tmp_path)`` (an OpenSim printer) write a file, then move its bytes
    to ``path`` atomically."""
    with tempfile.TemporaryDirectory(prefix="drake_jump_opensim_") as folder:
        tmp = os.path.join(folder, path.name)
        write(tmp)
        data = Path(tmp).read_bytes()
    atomic_write_bytes(path, data)
    return path


def to_opensim(
    model: Model, path: str | Path, posture: str | Sequence[float] | None = None
) -> Path:
    """Write ``model`` as an OpenSim 4.6 model file (``.osim``) at ``path``; its
    coordinates default to ``posture`` (the set's default posture when None). The
    destination is checked first (one-line InputError). Returns the path written."""
    path = Path(path)
    check_output_file(path, "the OpenSim model", stdout=False)
    om = build_opensim_model(model, posture)
    om.initSystem()  # an inconsistent model fails here, before anything is written
    return _write_via_temporary(path, om.printToXML)


# ----------------------------------------------------------------------------- a jump


def jump_file_names(stem: str | Path) -> dict[str, Path]:
    """The files :func:`write_opensim_jump` writes for ``stem``."""
    stem = Path(stem)
    return {
        kind: stem.with_name(f"{stem.name}_{kind}{suffix}")
        for kind, suffix in (
            ("coordinates", ".mot"),
            ("excitations", ".sto"),
            ("activations", ".sto"),
            ("grf", ".mot"),
            ("external_loads", ".xml"),
        )
    }


def _table(osim, time_s: np.ndarray, labels: Sequence[str], values: np.ndarray, degrees=None):
    table = osim.TimeSeriesTable()
    table.setColumnLabels(list(labels))
    for t, row in zip(time_s, values, strict=True):
        table.appendRow(float(t), osim.RowVector([float(x) for x in row]))
    if degrees is not None:
        table.addTableMetaDataString("inDegrees", "yes" if degrees else "no")
    return table


def write_opensim_jump(result: SimulationResult, stem: str | Path) -> dict[str, Path]:
    """Write a simulated jump for OpenSim beside ``stem`` (``STEM_coordinates.mot``: q over
    time in rad under the coordinate names; ``STEM_excitations.sto``: our STIM per MTC;
    ``STEM_activations.sto``: our active state per MTC; ``STEM_grf.mot``: the force of
    the floor on the toe, applied at the toe (ground_force_v*, _p*, ground_torque_*), and
    ``STEM_external_loads.xml`` naming it for the foot). Load the model, then the
    coordinates as a motion, to replay the push-off in the OpenSim GUI. Every
    destination is checked first; returns the paths written."""
    osim = import_opensim()
    files = jump_file_names(stem)
    for where in files.values():
        check_output_file(where, "the OpenSim jump", stdout=False)
    t = np.asarray(result.time, dtype=float)
    keep = np.concatenate([np.diff(t) > 0, [True]])
    t = t[keep]
    grf = np.asarray(result.ground_reaction_force, dtype=float)[keep]
    n = len(t)
    loads = np.zeros((n, 9))
    loads[:, 0] = grf[:, 0]  # X forward
    loads[:, 1] = grf[:, 1]  # Y up; the toe (point and torque columns) at the origin
    grf_labels = [f"ground_force_v{a}" for a in "xyz"]
    grf_labels += [f"ground_force_p{a}" for a in "xyz"]
    grf_labels += [f"ground_torque_{a}" for a in "xyz"]
    tables = {
        "coordinates": _table(osim, t, COORDINATES, np.asarray(result.q)[keep], degrees=False),
        "excitations": _table(osim, t, MUSCLE_NAMES, np.asarray(result.stim)[keep]),
        "activations": _table(osim, t, MUSCLE_NAMES, np.asarray(result.active_state)[keep]),
        "grf": _table(osim, t, grf_labels, loads),
    }
    for kind, table in tables.items():
        write = osim.STOFileAdapter.write
        _write_via_temporary(files[kind], lambda p, table=table, write=write: write(table, p))
    external = osim.ExternalLoads()
    external.setName("toe_reaction")
    external.setDataFileName(files["grf"].name)
    force = osim.ExternalForce()
    force.setName("toe_reaction")
    force.set_applied_to_body("foot")
    force.set_force_expressed_in_body("ground")
    force.set_point_expressed_in_body("ground")
    force.set_force_identifier("ground_force_v")
    force.set_point_identifier("ground_force_p")
    force.set_torque_identifier("ground_torque_")
    external.cloneAndAppend(force)
    _write_via_temporary(files["external_loads"], external.printToXML)
    return files


# ----------------------------------------------------------------------------- OpenSim runs


def initial_tendon_forces(model: Model, init: InitialState) -> np.ndarray:
    """F_SE (N) of each MTC in the initial state ``init`` (docs/model.md 2.2)."""
    table, _ = physics.pack(model.parameters)
    angles = posture_to_positions(init.posture_phi)[1:]
    out = np.zeros(len(MUSCLE_NAMES))
    for i in range(len(MUSCLE_NAMES)):
        row = table[i]
        l_oi = physics.mtc_length(row[physics.COEF : physics.COEF + 9], angles)
        l_ce = init.lce_rel0[i] * row[physics.LCE_OPT]
        out[i] = physics.se_force(l_oi - l_ce, row[physics.LSE_SLACK], row[physics.KSE])
    return out


@dataclass
class OpenSimJump:
    """A push-off of the exported model simulated in OpenSim, to a given end time."""

    time: np.ndarray
    """s, (n,): the states OpenSim's Manager recorded."""
    q: np.ndarray
    """rad, (n, 4): q_toe, q_ankle, q_knee, q_hip."""
    cm_position: np.ndarray
    """Whole-body CM (x, z in our axes), m, (n, 2)."""
    cm_velocity: np.ndarray
    """m/s, (n, 2)."""
    vertical_force: np.ndarray
    """N, (n,): the vertical force of the floor on the toe, M (a_CM,z + g); OpenSim's pin
    pulls too, where ours would have taken off."""
    excitation: np.ndarray
    """(n, 6): the excitation OpenSim's controller gave each MTC."""
    activation: np.ndarray
    """(n, 6): OpenSim's activation of each MTC."""
    initial_activation: np.ndarray
    """(6,): the OpenSim activations (and excitations before each switch) whose tendon
    forces at the start equal ours."""
    initial_tendon_force: np.ndarray
    """N (6,): OpenSim's tendon forces at the start."""
    wall_time_s: float
    """s: loading the model with its controller, initSystem, the start state and the
    integration (not the search of the initial activations)."""
    integration_time_s: float
    """s: the Manager's initialisation and integration alone."""

    @property
    def apex_height_m(self) -> float:
        """The apex of the CM after the end state (m): z + max(vz, 0)^2 / (2 g)."""
        return self.apex_at(len(self.time) - 1)

    def apex_at(self, k: int) -> float:
        """The apex of the CM (m) after the recorded state ``k``."""
        z, vz = float(self.cm_position[k, 1]), float(self.cm_velocity[k, 1])
        return z + max(vz, 0.0) ** 2 / (2.0 * GRAVITY)

    @property
    def takeoff_index(self) -> int | None:
        """The first recorded state whose vertical floor force is <= 0 (its own take-off,
        to the recorded states' resolution), else None."""
        below = np.nonzero(self.vertical_force <= 0.0)[0]
        return int(below[0]) if len(below) else None


def _activation_for_force(osim_model, state, muscle, target: float) -> float:
    """The activation at which ``muscle`` in equilibrium pulls with ``target`` N."""

    def force(a: float) -> float:
        muscle.setActivation(state, a)
        osim_model.equilibrateMuscles(state)
        osim_model.realizeDynamics(state)
        return muscle.getTendonForce(state) - target

    lo, hi = muscle.get_min_control(), 1.0
    f_lo, f_hi = force(lo), force(hi)
    if f_lo >= 0.0 or f_hi <= 0.0:
        return lo if f_lo >= 0.0 else hi
    for _ in range(60):  # bisection: equilibrateMuscles has its own tolerance
        mid = 0.5 * (lo + hi)
        if force(mid) > 0.0:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-10:
            break
    return 0.5 * (lo + hi)


def _set_posture(om, state, q) -> None:
    coords = om.getCoordinateSet()
    for i, name in enumerate(COORDINATES):
        coords.get(name).setValue(state, float(q[i]), False)
        coords.get(name).setSpeedValue(state, 0.0)
    om.realizeVelocity(state)


def initial_activations(path: str | Path, q, tendon_forces) -> np.ndarray:
    """Per MTC, the activation at which the exported model ``path`` in posture ``q``
    (rad), its muscles in equilibrium, pulls with ``tendon_forces`` (N)."""
    osim = import_opensim()
    om = osim.Model(str(path))
    state = om.initSystem()
    _set_posture(om, state, q)
    muscles = om.getMuscles()
    return np.array(
        [
            _activation_for_force(om, state, muscles.get(name), float(tendon_forces[i]))
            for i, name in enumerate(MUSCLE_NAMES)
        ]
    )


_TIME_EPS, _LEVEL_EPS = 1e-12, 1e-12
"""s and STIM: two points of an excitation closer than this are one (rounding of sums)."""


def _level_map(level: np.ndarray, stim0: float, a0: float) -> np.ndarray:
    """Our STIM levels as OpenSim excitations: piecewise linear through (0, 0),
    (STIM0, a0) and (1, 1), so the start is OpenSim's static one and 0 and 1 stay."""
    level = np.asarray(level, dtype=float)
    below = level * (a0 / stim0) if stim0 > 0.0 else np.zeros_like(level)
    above = a0 + (level - stim0) * ((1.0 - a0) / (1.0 - stim0)) if stim0 < 1.0 else level
    return np.where(level < stim0, below, above)


def _stimulation_samples(
    control: Control, stim0: np.ndarray, end_time: float, tolerance: float = 1e-9
) -> list[tuple[float, np.ndarray]]:
    """``control``'s STIM (6,) from STIM0 just before t = 0 to ``end_time`` (s), as
    points of a piecewise linear function: both sides of every breakpoint (a step is two
    points at one time) and, between breakpoints, as many points as make the linear
    interpolation exact to ``tolerance`` (one per smooth segment for a ramp)."""
    kernel, p = control.kernel, control.parameters(stim0)
    breaks = [float(b) for b in control.breakpoints(stim0) if 0.0 < b < end_time]
    edges = [0.0, *breaks, float(end_time)]

    def value(t: float, start: float) -> np.ndarray:
        phase, out = np.zeros(len(stim0)), np.empty(len(stim0))
        kernel.segment(start, p, phase)
        kernel.stimulation(t, p, phase, out)
        return out

    points: list[tuple[float, np.ndarray]] = [(0.0, np.asarray(stim0, dtype=float))]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue

        va, vb = value(a, a), value(b, a)
        points.append((a, va))
        stack = [(a, va, b, vb, 0)]
        while stack:  # halve a piece until its midpoint is on the line of its ends
            t0, v0, t1, v1, depth = stack.pop()
            mid = 0.5 * (t0 + t1)
            vm = value(mid, a)
            if depth < 12 and np.max(np.abs(vm - 0.5 * (v0 + v1))) > tolerance:
                stack += [(mid, vm, t1, v1, depth + 1), (t0, v0, mid, vm, depth + 1)]
            else:
                points.append((t1, v1))
    return points


def excitation_points(
    control: Control, stim0: Sequence[float], a0: Sequence[float], end_time: float
) -> list[list[tuple[float, float]]]:
    """Per MTC, the points (s, excitation) of the piecewise linear excitation that
    :func:`simulate_in_opensim` prescribes for ``control``: its STIM(t) (any family,
    through its kernel and breakpoints), levels mapped by :func:`_level_map` (STIM0 ->
    ``a0``), every instant step a linear change over :data:`SWITCH_RISE_S` (OpenSim's
    integrator needs a continuous control), held beyond ``end_time``. For a switch-time
    control this is STIM0 -> a0 up to the switch and then a rise to 1 in the time ours
    takes (instant: SWITCH_RISE_S)."""
    s0 = np.asarray(stim0, dtype=float)
    samples = _stimulation_samples(control, s0, end_time)
    out = []
    for i in range(len(s0)):
        raw = [(t, float(v[i])) for t, v in samples]
        knots: list[tuple[float, float]] = [raw[0]]
        for t, v in raw[1:]:  # a knot where a piece crosses STIM0, the map's kink
            t0, v0 = knots[-1]
            crosses = min(v0, v) < s0[i] - _LEVEL_EPS and max(v0, v) > s0[i] + _LEVEL_EPS
            if t > t0 + _TIME_EPS and crosses:
                knots.append((t0 + (t - t0) * (s0[i] - v0) / (v - v0), float(s0[i])))
            knots.append((t, v))
        mapped = [(t, float(_level_map(np.array(v), s0[i], float(a0[i])))) for t, v in knots]
        out.append(_continuous(mapped, end_time))
    return out


def _continuous(points: list[tuple[float, float]], end_time: float) -> list[tuple[float, float]]:
    """``points`` (a step: two at one time) as strictly increasing times: each step a
    linear change over :data:`SWITCH_RISE_S` (less if the next point comes sooner), the
    flat stretches without inner points, the last level held a second beyond ``end_time``."""
    kept: list[tuple[float, float]] = []
    for k, (t, v) in enumerate(points):
        if kept and t <= kept[-1][0] + _TIME_EPS:
            if abs(v - kept[-1][1]) <= _LEVEL_EPS:
                continue
            later = [q for q in points[k + 1 :] if q[0] > kept[-1][0] + _TIME_EPS]
            t1 = kept[-1][0]
            rise = SWITCH_RISE_S if not later else min(SWITCH_RISE_S, 0.5 * (later[0][0] - t1))
            t2 = t1 + rise
            v2 = v if not later else v + (later[0][1] - v) * (t2 - t1) / (later[0][0] - t1)
            kept.append((t2, v2))
            continue
        kept.append((t, v))
    kept.append((max(end_time, kept[-1][0]) + 1.0, kept[-1][1]))
    simple = [kept[0]]
    for k in range(1, len(kept) - 1):  # no inner points of a straight stretch
        (ta, va), (t, v), (tb, vb) = simple[-1], kept[k], kept[k + 1]
        if abs(va + (vb - va) * (t - ta) / (tb - ta) - v) > _LEVEL_EPS:
            simple.append(kept[k])
    simple.append(kept[-1])
    return simple


def simulate_in_opensim(
    path: str | Path,
    model: Model,
    control: Control,
    init: InitialState,
    end_time: float,
    accuracy: float = 1e-6,
) -> OpenSimJump:
    """Simulate the exported model ``path`` in OpenSim from ``init``'s posture at rest to
    ``end_time`` (s) with ``control``'s STIM(t) as the excitations (any family).

    Each MTC's excitation starts at the activation whose equilibrium tendon force in
    OpenSim equals our initial F_SE (so the start is static there as in drake_jump) and
    then follows our STIM (:func:`excitation_points`: STIM0 maps to that activation, 0
    and 1 stay; an instant step is a rise over :data:`SWITCH_RISE_S`). OpenSim's default
    integrator (Runge-Kutta-Merson) at ``accuracy``."""
    osim = import_opensim()
    q0 = posture_to_positions(init.posture_phi)
    a0 = initial_activations(path, q0, initial_tendon_forces(model, init))
    points = excitation_points(control, init.stim0, a0, end_time)
    t0 = time.perf_counter()
    om = osim.Model(str(path))
    controller = osim.PrescribedController()
    controller.setName("stimulation")
    for i, name in enumerate(MUSCLE_NAMES):
        controller.addActuator(om.getMuscles().get(name))
        f = osim.PiecewiseLinearFunction()
        for t, e in points[i]:
            f.addPoint(t, e)
        controller.prescribeControlForActuator(name, f)
    om.addController(controller)
    state = om.initSystem()
    coords = om.getCoordinateSet()
    _set_posture(om, state, q0)
    muscles = om.getMuscles()
    for i, name in enumerate(MUSCLE_NAMES):
        muscles.get(name).setActivation(state, float(a0[i]))
    om.equilibrateMuscles(state)
    om.realizeDynamics(state)
    f0 = np.array([muscles.get(n).getTendonForce(state) for n in MUSCLE_NAMES])
    t1 = time.perf_counter()
    manager = osim.Manager(om)
    manager.setIntegratorAccuracy(accuracy)
    manager.setRecordStatesTrajectory(True)
    state.setTime(0.0)
    manager.initialize(state)
    manager.integrate(float(end_time))
    t2 = time.perf_counter()
    trajectory = manager.getStatesTrajectory()
    n = trajectory.getSize()
    times, qs, cm_p, cm_v = np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, 2))
    grf, activation = np.zeros(n), np.zeros((n, len(MUSCLE_NAMES)))
    excitation = np.zeros_like(activation)
    mass = om.getTotalMass(state)
    for k in range(n):
        s = trajectory.get(k)
        om.realizeAcceleration(s)
        grf[k] = mass * (om.calcMassCenterAcceleration(s).get(1) + GRAVITY)
        activation[k] = [muscles.get(name).getActivation(s) for name in MUSCLE_NAMES]
        excitation[k] = [muscles.get(name).getExcitation(s) for name in MUSCLE_NAMES]
        times[k] = s.getTime()
        qs[k] = [coords.get(c).getValue(s) for c in COORDINATES]
        p, v = om.calcMassCenterPosition(s), om.calcMassCenterVelocity(s)
        cm_p[k] = p.get(0), p.get(1)
        cm_v[k] = v.get(0), v.get(1)
    return OpenSimJump(times, qs, cm_p, cm_v, grf, excitation, activation, a0, f0, t2 - t0, t2 - t1)
