"""The planar skeleton: loading the SDF into a MultibodyPlant and the one angle mapping.

The SDF (``sdf/jumper_*.sdf``) chains foot, shank, thigh and HAT from the ground up,
with the hinges toe (foot to world), ankle, knee and hip, all turning about -y so that
positive coordinates turn counter-clockwise in the x-z plane. Hence the *only* mapping
between Drake's coordinates q and the angles of docs/model.md section 1 is

    q = [phi1, phi2 - phi1, phi3 - phi2, phi4 - phi3]

where phi1..phi4 are the absolute segment angles; q[1:] are the geometry angles of
the MTC length polynomials (ankle, knee, hip). Everything converts through the
functions of this module.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_jump.model.params import (
    SKELETON_JOINTS,
    ModelParameters,
    SegmentOverride,
    skeleton_file,
)
from drake_jump.model.resources import make_parser
from drake_jump.util.errors import ParameterError

GRAVITY = 9.81
"""m/s^2, along -z (Drake's default, docs/model.md section 1)."""

JOINTS: tuple[str, ...] = tuple(name for name, _, _ in SKELETON_JOINTS)
"""Plant joints, in the order of q and v: toe, ankle, knee, hip."""

SEGMENTS: tuple[str, ...] = ("foot", "shank", "thigh", "hat")


def posture_to_positions(phi) -> np.ndarray:
    """Drake joint coordinates q (4,) from absolute segment angles phi1..phi4 (rad)."""
    phi = np.asarray(phi, dtype=float)
    return np.array([phi[0], phi[1] - phi[0], phi[2] - phi[1], phi[3] - phi[2]])


def positions_to_posture(q) -> np.ndarray:
    """Absolute segment angles phi1..phi4 (rad) from joint coordinates q (..., 4)."""
    return np.cumsum(np.asarray(q, dtype=float), axis=-1)


def geometry_angles(q) -> np.ndarray:
    """Geometry angles (ankle, knee, hip) of docs/model.md from q (..., 4): q[..., 1:]."""
    return np.asarray(q, dtype=float)[..., 1:4]


def anatomical_angles(q) -> np.ndarray:
    """Anatomical joint angles (ankle, knee, hip), rad, 180 deg = extended, from q (..., 4)."""
    g = geometry_angles(q)
    return np.stack([math.pi + g[..., 0], math.pi - g[..., 1], math.pi + g[..., 2]], axis=-1)


@dataclass
class Skeleton:
    """The plant and the handles the rest of the package needs."""

    plant: MultibodyPlant
    scene_graph: object
    body_names: tuple[str, ...]
    segment_lengths: np.ndarray
    """Segment lengths (foot, shank, thigh, HAT), m, read from the plant's joint frames."""


def add_skeleton(builder: DiagramBuilder, params: ModelParameters) -> Skeleton:
    """Parse the skeleton SDF of ``params`` into a continuous plant in ``builder``.

    The file is checked first (:func:`~drake_jump.model.params.skeleton_file`), and
    whatever Drake's parser still rejects is a one-line ParameterError naming the file.
    """
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    source = skeleton_file(params.skeleton, params.source)
    with _parsing(source, " with the set's segments overrides" if params.segments else ""):
        if params.segments:
            # pydrake has no setter of a body's *default* inertia, so the overrides are
            # written into the SDF text before parsing (the SDF holds only primitives)
            try:
                text = Path(source).read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as err:
                raise ParameterError(f"skeleton {source}: cannot read it ({err})") from None
            text = sdf_with_segment_overrides(text, params.segments)
            make_parser(plant).AddModelsFromString(text, "sdf")
        else:
            make_parser(plant).AddModels(str(source))
        plant.Finalize()
        for i, name in enumerate(JOINTS):
            joint = plant.GetJointByName(name)
            if not (joint.position_start() == i and joint.velocity_start() == i):
                raise ParameterError(
                    f"skeleton {source}: joint {name!r} is coordinate {joint.position_start()} "
                    f"of the plant, expected {i} (one hinge each of {', '.join(JOINTS)})"
                )
    lengths = []
    for name in JOINTS[1:]:
        joint = plant.GetJointByName(name)
        x_pj: RigidTransform = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        lengths.append(float(np.linalg.norm(x_pj.translation())))
    lengths.append(0.5)  # the HAT has no joint above it; its drawn length (docs/model.md 1)
    return Skeleton(plant, scene_graph, SEGMENTS, np.array(lengths))


def sdf_with_segment_overrides(sdf_text: str, segments: Mapping[str, SegmentOverride]) -> str:
    """The SDF text with the mass (kg) and inertia about the CM (kg m^2) of some links replaced.

    ``segments`` maps link names to :class:`~drake_jump.model.params.SegmentOverride`; a None
    field keeps the file's value. As in the shipped SDFs, the planar inertia Iyy is
    also written to Ixx and Izz (only Iyy acts in the plane) and products stay zero.
    """
    try:
        root = ElementTree.fromstring(sdf_text)
    except ElementTree.ParseError as err:
        raise ParameterError(f"segments: the skeleton is not valid XML ({err})") from None
    links = {link.get("name"): link for link in root.iter("link")}
    for seg, override in segments.items():
        if seg not in links:
            raise ParameterError(f"segments: the skeleton has no link {seg!r}")
        inertial = links[seg].find("inertial")
        if inertial is None or inertial.find("mass") is None or inertial.find("inertia") is None:
            raise ParameterError(f"segments.{seg}: the skeleton's link has no mass and inertia")
        if override.mass is not None:
            inertial.find("mass").text = repr(float(override.mass))
        if override.inertia is not None:
            inertia = inertial.find("inertia")
            for axis in ("ixx", "iyy", "izz"):
                inertia.find(axis).text = repr(float(override.inertia))
    return ElementTree.tostring(root, encoding="unicode")


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@contextlib.contextmanager
def _parsing(source: Path, what: str = "") -> Iterator[None]:
    """Drake's parser errors as one ParameterError naming ``source`` (and ``what`` was
    changed in it).

    The SDFormat messages Drake logs while parsing are held back: on an error they
    join the one line (so nothing else is printed), on success they are logged as usual.
    """
    log = logging.getLogger("drake")
    held = _Records()
    with _PARSING:  # one parse at a time swaps the logger's handlers (threaded workers)
        handlers, propagate = log.handlers, log.propagate
        log.handlers, log.propagate = [held], False
        try:
            yield
        except RuntimeError as err:
            lines = [_first_line(str(err))]
            lines += [
                _first_line(r.getMessage()) for r in held.records if r.levelno >= logging.ERROR
            ]
            raise ParameterError(
                f"skeleton {source}{what}: Drake cannot parse it ({'; '.join(lines)})"
            ) from None
        finally:
            log.handlers, log.propagate = handlers, propagate
    for record in held.records:
        log.handle(record)


_PARSING = threading.Lock()


def _first_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[0] if lines else "no message"


def segment_com_offsets(plant: MultibodyPlant) -> np.ndarray:
    """Distance (m) of each segment's CM from its distal joint, from the plant."""
    return np.array(
        [plant.GetBodyByName(s).default_spatial_inertia().get_com()[0] for s in SEGMENTS]
    )


def total_mass(plant: MultibodyPlant) -> float:
    """Total mass, kg, of the four segments."""
    return float(sum(plant.GetBodyByName(s).default_mass() for s in SEGMENTS))


def apex_height(z: float, vz: float) -> float:
    """Apex of the CM (m) after take-off at height ``z`` with vertical velocity ``vz``."""
    return z + max(vz, 0.0) ** 2 / (2.0 * GRAVITY)


def effective_energy(mass: float, z, vz):
    """Effective energy (J) of a body of ``mass`` (kg) whose CM is at height ``z`` (m)
    with vertical velocity ``vz`` (m/s): potential energy plus the kinetic energy of the
    vertical CM velocity, the part of the energy that raises the CM after take-off
    (docs/model.md section 4). Elementwise for arrays."""
    return mass * GRAVITY * z + 0.5 * mass * vz**2
