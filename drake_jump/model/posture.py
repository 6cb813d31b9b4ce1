"""Posture geometry of a parameter set: segment masses, the whole-body CM, balance on
the toe and squat-depth postures.

Each function reads the MultibodyPlant built from a
:class:`~drake_jump.model.params.ModelParameters` (SDF values with the set's segment
overrides applied). Postures are absolute segment angles phi1..phi4 (rad,
docs/model.md section 1). The manipulations ``posture:depth=D`` and ``one-leg``
(:mod:`drake_jump.model.manipulations`) are built on these.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drake_jump.model.params import SEGMENT_NAMES, ModelParameters
from drake_jump.model.skeleton import JOINTS, SEGMENTS, add_skeleton, posture_to_positions
from drake_jump.util.errors import InputError


def segment_mass_properties(parameters: ModelParameters) -> dict[str, tuple[float, float]]:
    """(mass kg, inertia about the CM about the hinge axis kg m^2) per segment, from the plant.

    Read from the MultibodyPlant built from ``parameters`` (SDF values with the set's
    ``segments`` overrides applied), keyed by :data:`~drake_jump.model.params.SEGMENT_NAMES`.
    """
    plant = _plant(parameters)
    out = {}
    for seg in SEGMENT_NAMES:
        spatial = plant.GetBodyByName(seg).default_spatial_inertia()
        mass = float(spatial.get_mass())
        central = spatial.CalcRotationalInertia().ShiftToCenterOfMass(mass, spatial.get_com())
        out[seg] = (mass, float(central[1, 1]))
    return out


class _Plant:
    """A MultibodyPlant of a parameter set with one context, for posture geometry."""

    def __init__(self, parameters: ModelParameters) -> None:

        self.plant = _plant(parameters)
        self.context = self.plant.CreateDefaultContext()
        self.bodies = [self.plant.GetBodyByName(s) for s in SEGMENTS]

    def set(self, phi: Sequence[float]) -> None:

        self.plant.SetPositions(self.context, posture_to_positions(phi))

    def cm(self) -> np.ndarray:
        """Whole-body CM in world (x, y, z), m."""
        return self.plant.CalcCenterOfMassPositionInWorld(self.context)

    def joints(self) -> np.ndarray:
        """World positions (4, 3) of toe, ankle, knee and hip, m: each segment's origin."""
        return np.array([b.EvalPoseInWorld(self.context).translation() for b in self.bodies])


def _plant(parameters: ModelParameters):
    from pydrake.systems.framework import DiagramBuilder

    return add_skeleton(DiagramBuilder(), parameters).plant


def cm_offset_from_toe(parameters: ModelParameters, posture_phi: Sequence[float]) -> float:
    """Horizontal distance (m) of the whole-body CM in front of (+x) the toe in a posture."""
    plant = _Plant(parameters)
    plant.set(posture_phi)
    return float(plant.cm()[0] - plant.joints()[0][0])


def balance_on_toe(
    parameters: ModelParameters, posture_phi: Sequence[float]
) -> tuple[float, float, float, float]:
    """The posture with the same joint angles, turned about the toe so the CM is above it.

    The toe hinge carries no moment and no MTC spans it, so only a posture with the
    whole-body CM vertically above the toe is static. Changing phi1 (rad) with the
    joint angles fixed turns the body rigidly about the toe, so phi1 is corrected by
    pi/2 minus the angle of the toe-to-CM vector (from the plant's CM), which puts the
    CM's x on the toe's. Raises InputError if a joint then lies at or below the floor.
    """
    return _balance(_Plant(parameters), posture_phi)


def _balance(plant: _Plant, posture_phi: Sequence[float]) -> tuple[float, float, float, float]:
    phi = np.asarray(posture_phi, dtype=float)
    if phi.shape != (4,) or not np.all(np.isfinite(phi)):
        raise InputError(f"posture: expected 4 finite segment angles (rad), got {posture_phi!r}")
    plant.set(phi)
    rel = plant.cm() - plant.joints()[0]
    turn = math.pi / 2 - math.atan2(rel[2], rel[0])
    phi = phi + math.remainder(turn, 2 * math.pi)  # the smallest turn, in [-pi, pi]
    plant.set(phi)
    joints = plant.joints()
    offset = plant.cm()[0] - joints[0][0]
    if abs(offset) > 1e-9:  # a rigid rotation is exact; this guards the toe-hinge assumption
        raise InputError(f"posture: could not balance the CM above the toe (offset {offset} m)")

    for name, point in zip(JOINTS[1:], joints[1:], strict=True):
        if point[2] <= joints[0][2]:
            raise InputError(
                f"posture {[round(float(a), 4) for a in phi]}: balanced on the toe, the "
                f"{name} is at or below the floor (z = {point[2]:.3f} m)"
            )
    return tuple(float(v) for v in phi)


def squat_depth_posture(
    parameters: ModelParameters, depth: float, reference: str | Sequence[float] | None = None
) -> tuple[float, float, float, float]:
    """A squat ``depth`` times as deep as ``reference``, balanced on the toe (rad).

    Depth scales the flexion of all three joints from full extension: each geometry
    angle (ankle, knee, hip; 0 = anatomical 180 deg) of the reference posture (a name,
    four angles phi1..phi4 in rad, or the set's default posture) is multiplied by
    ``depth`` (> 0; 1 = the reference, < 1 shallower, > 1 deeper), then phi1 is solved
    with :func:`balance_on_toe` so the CM stays above the toe. A shallower squat is
    thus also less dorsiflexed at the ankle, with the heel higher (the model has no
    heel contact). At depth 1 the result differs from the reference only by the
    re-balancing of phi1 (1e-5 rad for the revised squat, whose CM is 1e-5 m behind
    the toe).
    """
    return squat_depth_series(parameters, [depth], reference)[0]


def squat_depth_series(
    parameters: ModelParameters,
    depths: Sequence[float],
    reference: str | Sequence[float] | None = None,
) -> list[tuple[float, float, float, float]]:
    """Postures (phi1..phi4, rad) of a series of squat depths, each balanced on the toe.

    One :func:`squat_depth_posture` per entry of ``depths`` (e.g. 0.7 shallow ... 1.1
    deep), in the given order, on one plant of ``parameters``.
    """
    if reference is None or isinstance(reference, str):
        ref = np.asarray(parameters.posture(reference), dtype=float)
    else:
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (4,) or not np.all(np.isfinite(ref)):
            raise InputError(
                f"reference posture: expected 4 finite angles (rad), got {reference!r}"
            )
    plant = _Plant(parameters)
    out = []
    for depth in depths:
        if not (_is_real(depth) and math.isfinite(depth) and depth > 0):
            raise InputError(f"squat depth: must be a finite number > 0, got {depth!r}")
        joint_angles = np.diff(ref) * depth  # geometry angles phi_{i+1} - phi_i, scaled
        if np.any(np.abs(joint_angles) >= math.pi):
            raise InputError(
                f"squat depth {depth}: flexes a joint by 180 deg or more "
                f"(geometry angles {[round(float(a), 3) for a in joint_angles]} rad)"
            )
        phi = np.concatenate([[ref[0]], ref[0] + np.cumsum(joint_angles)])
        out.append(_balance(plant, phi))
    return out


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


__all__ = [
    "balance_on_toe",
    "cm_offset_from_toe",
    "segment_mass_properties",
    "squat_depth_posture",
    "squat_depth_series",
]
