"""A parameter set scaled to a subject: body mass, height, segment lengths and joint moments.

:func:`scale_parameters` turns a reference set (``revised`` by default) into a subject's
set in the same schema, with its own skeleton SDF; :func:`write_scaled` writes both
(the YAML names the SDF by a path relative to itself, so ``--model subject.yaml``
loads it). The rules, each a documented choice of ours:

- **Reference subject.** The reference set is taken to describe a subject of its own
  total mass (82.2522 kg for the shipped sets, from the SDF) and of height
  :data:`REFERENCE_HEIGHT_M` = 1.80 m: the revised shank (0.4449 m) and thigh
  (0.4451 m) are 0.247 H and 0.247 H at that height, Winter's (2009, table 4.1)
  0.246 H and 0.245 H. The HAT has no joint above it; its reference length, for
  scaling only, is hip (greater trochanter) to vertex, 0.470 H = 0.846 m (Winter:
  greater trochanter at 0.530 H).
- **Length scale per segment** ``s = L / L_ref``: from ``segment_lengths`` (foot toe
  to ankle, shank ankle to knee, thigh knee to hip, HAT hip to vertex, m) when given,
  else ``H / H_ref`` for every segment. A segment's joint positions, CM distance and
  drawn geometry scale with its s.
- **Mass and inertia.** Each segment's mass is proportional to body mass,
  ``m = m_ref M / M_ref``; its inertia about its CM scales with mass and length
  squared, ``I = I_ref (M / M_ref) s^2``.
- **MTC geometry.** Each MTC's l_OI polynomial (every coefficient of every joint, so
  its length and moment arms at every posture) scales with the segment it lies along
  (:data:`MUSCLE_SEGMENT`: SOL and GAS the shank, VAS, RF, GLU and HAM the thigh), and
  so do its l_CE,opt and l_SE,slack: at the same joint angles the MTC is at the same
  relative length, so the start posture's muscle state is that of the reference.
- **F_max by size** (no measured moment): PCSA = muscle volume / fibre length, with
  muscle volume proportional to body mass and fibre length to s, so
  ``F_max = F_max,ref (M / M_ref) / s`` (under geometric similarity, M^(2/3)).
- **F_max from measured moments** (``isometric_moments``, N m, per joint): each joint's
  moment is shared over its agonists (:data:`AGONISTS`: ankle SOL, GAS; knee VAS, RF;
  hip GLU, HAM; each MTC is an agonist at exactly one joint) in the proportions of the
  reference model, i.e. the shares ``F_max,ref r_ref / sum F_max,ref r_ref`` with the
  moment arms r = |d l_OI / dx| at the set's default posture: ``F_max = share M_meas /
  r_scaled``. The model's own moments are :func:`agonist_moments`; a joint without a
  measured moment keeps the size rule.
- **Postures** keep their joint angles. Scaled uniformly, the whole-body CM keeps its
  place relative to the toe (the squat stays balanced); with segments scaled unequally
  the default posture is turned rigidly about the toe until the CM is above it (as
  ``balance_on_toe`` does). The heel's distance behind the toe scales with the foot.
- Everything else (CE, SE and PE shape constants, the SE strain at F_max, excitation
  dynamics) is the reference's.

With the reference's own mass and height (and no lengths or moments, or its own
lengths and :func:`agonist_moments`) every factor is exactly 1 and the scaled set and
SDF hold the reference's numbers bit for bit (tests/test_scaling.py).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import yaml

from drake_jump.model.params import (
    JOINT_NAMES,
    MUSCLE_NAMES,
    SEGMENT_NAMES,
    ModelParameters,
    parameters_from_dict,
    skeleton_file,
)
from drake_jump.model.skeleton import geometry_angles, posture_to_positions
from drake_jump.util.errors import InputError, ParameterError
from drake_jump.util.files import atomic_write_text

REFERENCE_HEIGHT_M = 1.80
"""Body height of the reference subject, m (our choice, see the module docstring)."""

HAT_LENGTH_PER_HEIGHT = 0.470
"""Hip (greater trochanter) to vertex over body height (Winter 2009: trochanter at 0.530 H)."""

HEIGHT_RANGE_M = (1.0, 2.5)
"""Accepted body heights, m: a child of four years (WHO growth standards: 1.0 m) to
beyond the tallest people living (2.5 m; the tallest recorded, R. Wadlow, 2.72 m)."""

BODY_MASS_RANGE_KG = (12.0, 300.0)
"""Accepted body masses, kg: a child of 1.0 m (WHO growth standards, 3rd percentile at
four years: 12-13 kg) to beyond the heaviest athletes (sumo wrestlers, up to 290 kg)."""

BMI_RANGE = (10.0, 80.0)
"""Accepted body mass / height^2, kg/m^2: below 12 adults do not survive (WHO: severe
thinness below 16), and 80 is beyond class III obesity (from 40)."""

SEGMENT_LENGTH_PER_HEIGHT: dict[str, float] = {
    "foot": 0.092,
    "shank": 0.246,
    "thigh": 0.245,
    "hat": HAT_LENGTH_PER_HEIGHT,
}
"""Each segment's length over body height (Winter 2009, table 4.1: shank 0.246 H,
thigh 0.245 H, greater trochanter to vertex 0.470 H; foot toe (metatarsal heads) to
ankle, the model's 0.165 m at 1.80 m)."""

SEGMENT_LENGTH_RANGE = (0.6, 1.5)
"""A measured segment length may lie within these factors of its proportion of the
height (:data:`SEGMENT_LENGTH_PER_HEIGHT`): segment proportions vary by some 5-10 %
(one SD) between adults (Winter 2009; Drillis & Contini 1966), so this is many SD and
catches a length in the wrong unit or of another segment."""

MUSCLE_SEGMENT: dict[str, str] = {
    "SOL": "shank",
    "GAS": "shank",
    "VAS": "thigh",
    "RF": "thigh",
    "GLU": "thigh",
    "HAM": "thigh",
}
"""The segment each MTC lies along: its l_OI, l_CE,opt and l_SE,slack scale with it."""

AGONISTS: dict[str, tuple[str, ...]] = {
    "ankle": ("SOL", "GAS"),
    "knee": ("VAS", "RF"),
    "hip": ("GLU", "HAM"),
}
"""The extensors of each joint, which share a measured maximal isometric moment."""


@dataclass(frozen=True)
class SegmentGeometry:
    """One segment as the skeleton SDF holds it."""

    mass: float
    """kg."""
    inertia: float
    """About the CM, about the hinge axis, kg m^2."""
    com: float
    """Distance of the CM from the distal joint along the segment, m."""
    origin: float
    """x of the link frame (the distal joint) in the model frame, m."""


@dataclass(frozen=True)
class Subject:
    """What a subject's set is scaled to."""

    body_mass: float
    """kg, > 0."""
    height: float
    """m, in :data:`HEIGHT_RANGE_M`."""
    segment_lengths: tuple[float, float, float, float] | None = None
    """foot (toe-ankle), shank, thigh, HAT (hip-vertex), m; None: from the height."""
    isometric_moments: dict[str, float] = dataclasses.field(default_factory=dict)
    """Maximal isometric extension moment per joint (ankle, knee, hip), N m, > 0."""

    def __post_init__(self) -> None:
        mass, height = self.body_mass, self.height
        if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass > 0):
            raise InputError(f"body mass: must be a finite number > 0 kg, got {mass!r}")
        low, high = BODY_MASS_RANGE_KG
        if not low <= mass <= high:
            raise InputError(
                f"body mass: must lie in {low:g}-{high:g} kg (a child of 1.0 m to the "
                f"heaviest athletes), got {mass:g}"
            )
        low, high = HEIGHT_RANGE_M
        if not (isinstance(height, (int, float)) and low <= height <= high):
            raise InputError(f"height: must lie in {low}-{high} m, got {height!r}")
        bmi = mass / height**2
        low, high = BMI_RANGE
        if not low <= bmi <= high:
            raise InputError(
                f"body mass {mass:g} kg and height {height:g} m: the body mass index "
                f"{bmi:.1f} kg/m^2 lies outside the human range {low:g}-{high:g}"
            )
        if self.segment_lengths is not None:
            lengths = tuple(self.segment_lengths)
            if len(lengths) != 4:
                raise InputError(
                    f"segment lengths: expected 4 (foot, shank, thigh, HAT), got {len(lengths)}"
                )
            for name, value in zip(SEGMENT_NAMES, lengths, strict=True):
                if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                    raise InputError(f"segment length of the {name}: must be > 0 m, got {value!r}")
                typical = SEGMENT_LENGTH_PER_HEIGHT[name] * height
                low, high = (f * typical for f in SEGMENT_LENGTH_RANGE)
                if not low <= value <= high:
                    raise InputError(
                        f"segment length of the {name}: {value:g} m lies outside "
                        f"{low:.3f}-{high:.3f} m, {SEGMENT_LENGTH_RANGE[0]:g}-"
                        f"{SEGMENT_LENGTH_RANGE[1]:g} times the "
                        f"{SEGMENT_LENGTH_PER_HEIGHT[name]:g} H of a {height:g} m subject"
                    )
        for joint, value in self.isometric_moments.items():
            if joint not in JOINT_NAMES:
                raise InputError(
                    f"isometric moments: unknown joint {joint!r} (use {', '.join(JOINT_NAMES)})"
                )
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"isometric moment at the {joint}: must be > 0 N m, got {value!r}")


@dataclass(frozen=True)
class ScaledSet:
    """A scaled parameter set: the YAML mapping and the SDF text, and the factors used."""

    data: dict[str, Any]
    """The parameter set in the YAML schema (``skeleton`` still to be set by the writer)."""
    sdf_text: str
    length_scale: dict[str, float]
    """s per segment."""
    mass_scale: float
    """M / M_ref."""
    force_scale: dict[str, float]
    """F_max / F_max,ref per MTC."""
    reference: str
    """Source of the reference set."""


# ----------------------------------------------------------------------------- the reference


def _sdf_root(parameters: ModelParameters) -> ElementTree.Element:
    path = skeleton_file(parameters.skeleton, parameters.source)
    try:
        return ElementTree.fromstring(Path(path).read_bytes())
    except (OSError, ElementTree.ParseError) as err:
        raise ParameterError(f"skeleton {path}: cannot read it ({err})") from None


def _pose(element: ElementTree.Element | None) -> list[float]:
    text = "0 0 0 0 0 0" if element is None or element.text is None else element.text
    values = [float(v) for v in text.split()]
    return values + [0.0] * (6 - len(values))


def _links(root: ElementTree.Element) -> dict[str, ElementTree.Element]:
    return {link.get("name"): link for link in root.iter("link")}


def reference_geometry(parameters: ModelParameters) -> dict[str, SegmentGeometry]:
    """Mass, inertia, CM distance and origin per segment of the set's skeleton (with its
    ``segments`` overrides)."""
    links = _links(_sdf_root(parameters))
    out = {}
    for seg in SEGMENT_NAMES:
        link = links[seg]
        override = parameters.segments.get(seg)
        mass = float(link.findtext("inertial/mass"))
        inertia = float(link.findtext("inertial/inertia/iyy"))
        if override is not None and override.mass is not None:
            mass = override.mass
        if override is not None and override.inertia is not None:
            inertia = override.inertia
        out[seg] = SegmentGeometry(
            mass=mass,
            inertia=inertia,
            com=_pose(link.find("inertial/pose"))[0],
            origin=_pose(link.find("pose"))[0],
        )
    return out


def reference_segment_lengths(
    parameters: ModelParameters, height: float = REFERENCE_HEIGHT_M
) -> tuple[float, float, float, float]:
    """foot, shank, thigh (from the SDF) and HAT (hip to vertex, :data:`HAT_LENGTH_PER_HEIGHT`
    of ``height``) of the reference subject, m."""
    g = reference_geometry(parameters)
    return (
        g["shank"].origin - g["foot"].origin,
        g["thigh"].origin - g["shank"].origin,
        g["hat"].origin - g["thigh"].origin,
        HAT_LENGTH_PER_HEIGHT * height,
    )


def reference_mass(parameters: ModelParameters) -> float:
    """Total mass of the set, kg."""
    return float(sum(g.mass for g in reference_geometry(parameters).values()))


def moment_arms(parameters: ModelParameters, posture: Sequence[float] | None = None) -> np.ndarray:
    """|d l_OI / dx| (m) per MTC (rows SOL..HAM) and joint (columns ankle, knee, hip) at a
    posture (phi1..phi4, rad; default: the set's default posture)."""
    phi = parameters.posture() if posture is None else posture
    x = geometry_angles(posture_to_positions(phi))
    out = np.zeros((len(MUSCLE_NAMES), len(JOINT_NAMES)))
    for i, m in enumerate(parameters.muscles):
        for j, joint in enumerate(JOINT_NAMES):
            _, a1, a2 = m.mtc_length[joint]
            out[i, j] = abs(a1 + 2.0 * a2 * x[j])
    return out


def agonist_moments(parameters: ModelParameters) -> dict[str, float]:
    """Per joint, the extension moment of its agonists (:data:`AGONISTS`) at F_max, N m, at
    the set's default posture: sum of F_max r."""
    arms = moment_arms(parameters)
    out = {}
    for j, joint in enumerate(JOINT_NAMES):
        out[joint] = float(
            sum(
                parameters.muscle(m).max_isometric_force * arms[MUSCLE_NAMES.index(m), j]
                for m in AGONISTS[joint]
            )
        )
    return out


# ----------------------------------------------------------------------------- scaling


def scale_parameters(
    parameters: ModelParameters,
    subject: Subject,
    reference_height: float = REFERENCE_HEIGHT_M,
    name: str = "subject",
) -> ScaledSet:
    """The reference ``parameters`` scaled to ``subject`` (rules in the module docstring)."""
    if not (math.isfinite(reference_height) and reference_height > 0):
        raise InputError(f"reference height: must be > 0 m, got {reference_height!r}")
    geometry = reference_geometry(parameters)
    mass_scale = subject.body_mass / reference_mass(parameters)
    ref_lengths = reference_segment_lengths(parameters, reference_height)
    if subject.segment_lengths is None:
        factor = subject.height / reference_height
        s = {seg: factor for seg in SEGMENT_NAMES}
    else:
        s = {
            seg: length / ref
            for seg, length, ref in zip(
                SEGMENT_NAMES, subject.segment_lengths, ref_lengths, strict=True
            )
        }
    data = parameters.to_dict()
    data.pop("segments", None)  # folded into the SDF
    data["name"] = name
    data["description"] = _description(parameters, subject, reference_height)
    # MTC geometry and the size rule of F_max
    force_scale = {}
    for m in MUSCLE_NAMES:
        k = s[MUSCLE_SEGMENT[m]]
        entry = data["muscles"][m]
        entry["mtc_length"] = {
            j: [c * k for c in coefficients] for j, coefficients in entry["mtc_length"].items()
        }
        entry["optimal_ce_length"] *= k
        entry["tendon_slack_length"] *= k
        force_scale[m] = mass_scale / k
    # measured joint moments, shared in the reference model's proportions
    if subject.isometric_moments:
        arms = moment_arms(parameters)
        for joint, measured in subject.isometric_moments.items():
            j = JOINT_NAMES.index(joint)
            shares = {
                m: parameters.muscle(m).max_isometric_force * arms[MUSCLE_NAMES.index(m), j]
                for m in AGONISTS[joint]
            }
            total = sum(shares.values())
            for m, share in shares.items():
                r_scaled = arms[MUSCLE_NAMES.index(m), j] * s[MUSCLE_SEGMENT[m]]
                force = share / total * measured / r_scaled
                force_scale[m] = float(force / parameters.muscle(m).max_isometric_force)
    for m in MUSCLE_NAMES:
        data["muscles"][m]["max_isometric_force"] *= force_scale[m]
    data["heel_contact"]["toe_to_heel_distance"] *= s["foot"]
    sdf_text = _scaled_sdf(parameters, geometry, s, mass_scale)
    scaled_geometry = {
        seg: SegmentGeometry(
            mass=g.mass * mass_scale,
            inertia=g.inertia * mass_scale * s[seg] ** 2,
            com=g.com * s[seg],
            origin=_origin(geometry, s, seg),
        )
        for seg, g in geometry.items()
    }
    if len(set(s.values())) > 1:
        posture = data["default_posture"]
        data["postures"][posture] = list(
            balanced_posture(scaled_geometry, data["postures"][posture])
        )
    return ScaledSet(
        data=data,
        sdf_text=sdf_text,
        length_scale=s,
        mass_scale=mass_scale,
        force_scale=force_scale,
        reference=parameters.source or parameters.name,
    )


def _description(parameters: ModelParameters, subject: Subject, reference_height: float) -> str:
    parts = [
        f"{parameters.name} scaled by drake-jump scale to body mass {subject.body_mass:g} kg, "
        f"height {subject.height:g} m (reference height {reference_height:g} m)"
    ]
    if subject.segment_lengths is not None:
        parts.append(
            "segment lengths foot, shank, thigh, HAT "
            + ", ".join(f"{v:g}" for v in subject.segment_lengths)
            + " m"
        )
    if subject.isometric_moments:
        parts.append(
            "F_max from isometric moments "
            + ", ".join(f"{k} {v:g} N m" for k, v in subject.isometric_moments.items())
        )
    else:
        parts.append("F_max by the size rule")
    return "; ".join(parts) + " (rules: drake_jump.model.scaling)."


def _origin(geometry: Mapping[str, SegmentGeometry], s: Mapping[str, float], seg: str) -> float:
    """The scaled x of a link frame: the reference's plus the change of the lengths below
    (so that factors of exactly 1 give back the reference's number bit for bit)."""
    k = SEGMENT_NAMES.index(seg)
    shift = 0.0
    for i in range(k):
        below, above = SEGMENT_NAMES[i], SEGMENT_NAMES[i + 1]
        length = geometry[above].origin - geometry[below].origin
        shift += length * (s[below] - 1.0)
    return geometry[seg].origin + shift


def _number(value: float) -> str:
    return repr(float(value))


def _scaled_sdf(
    parameters: ModelParameters,
    geometry: Mapping[str, SegmentGeometry],
    s: Mapping[str, float],
    mass_scale: float,
) -> str:
    root = _sdf_root(parameters)
    links = _links(root)
    for seg in SEGMENT_NAMES:
        link, g, k = links[seg], geometry[seg], s[seg]
        pose = link.find("pose")
        values = _pose(pose)
        values[0] = _origin(geometry, s, seg)
        if pose is not None:
            pose.text = _pose_text(values, pose.text)
        inertial = link.find("inertial")
        inertial.find("mass").text = _number(g.mass * mass_scale)
        for axis in ("ixx", "iyy", "izz"):
            inertial.find(f"inertia/{axis}").text = _number(g.inertia * mass_scale * k**2)
        ipose = inertial.find("pose")
        if ipose is not None:
            ivalues = _pose(ipose)
            ivalues[0] *= k
            ipose.text = _pose_text(ivalues, ipose.text)
        for visual in link.findall("visual"):
            vpose = visual.find("pose")
            if vpose is not None:
                vvalues = _pose(vpose)
                vvalues[0] *= k
                vpose.text = _pose_text(vvalues, vpose.text)
            cylinder_length = visual.find("geometry/cylinder/length")
            if cylinder_length is not None:
                cylinder_length.text = _number(float(cylinder_length.text) * k)
    model = root.find("model")
    if model is not None:
        model.set("name", "jumper_subject")
    header = (
        '<?xml version="1.0"?>\n<!-- drake_jump: the jumper\'s skeleton scaled to a subject by '
        "drake-jump scale (rules: drake_jump.model.scaling). -->\n"
    )
    return header + ElementTree.tostring(root, encoding="unicode") + "\n"


def _pose_text(values: Sequence[float], old: str | None) -> str:
    """Pose text with the changed values; numbers that did not change keep their text."""
    old_parts = (old or "").split()
    out = []
    for i, value in enumerate(values):
        if i < len(old_parts) and float(old_parts[i]) == value:
            out.append(old_parts[i])
        else:
            out.append(_number(value))
    return " ".join(out)


def balanced_posture(
    geometry: Mapping[str, SegmentGeometry], posture: Sequence[float]
) -> tuple[float, float, float, float]:
    """The posture (phi1..phi4, rad) turned rigidly about the toe until the whole-body CM
    is above it, from the segments' masses, CM distances and lengths (the planar chain:
    each segment's CM on its axis, which is what the skeleton SDF holds)."""
    phi = np.asarray(posture, dtype=float)
    names = SEGMENT_NAMES
    lengths = [geometry[names[i + 1]].origin - geometry[names[i]].origin for i in range(3)]
    joint = np.zeros(2)
    moment, mass = np.zeros(2), 0.0
    for i, seg in enumerate(names):
        direction = np.array([math.cos(phi[i]), math.sin(phi[i])])
        cm = joint + geometry[seg].com * direction
        moment += geometry[seg].mass * cm
        mass += geometry[seg].mass
        if i < 3:
            joint = joint + lengths[i] * direction
    rel = moment / mass
    turn = math.pi / 2 - math.atan2(rel[1], rel[0])
    return tuple(float(v) for v in phi + math.remainder(turn, 2 * math.pi))


# ----------------------------------------------------------------------------- files


def scaled_files(scaled: ScaledSet, yaml_path: str | Path) -> tuple[Path, str, str]:
    """(SDF path, YAML text, SDF text) for a scaled set written to ``yaml_path``: the SDF
    beside it as ``STEM.sdf``, named in the YAML by its file name."""
    yaml_path = Path(yaml_path)
    sdf_path = yaml_path.with_suffix(".sdf")
    data = copy.deepcopy(scaled.data)
    data["skeleton"] = sdf_path.name
    header = (
        "# drake_jump parameter set scaled to a subject (drake-jump scale; rules in\n"
        "# drake_jump/model/scaling.py). Schema: drake_jump/model/params.py. SI units.\n"
        f"# Reference: {scaled.reference}. Segment length factors: "
        + ", ".join(f"{k} {v:.6g}" for k, v in scaled.length_scale.items())
        + f"; mass factor {scaled.mass_scale:.6g}.\n"
    )
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    return sdf_path, text, scaled.sdf_text


def write_scaled(scaled: ScaledSet, yaml_path: str | Path) -> ModelParameters:
    """Write the SDF and then the YAML of a scaled set (each atomically) and return the
    set loaded back from the file, so a bad result fails here, naming the file."""
    yaml_path = Path(yaml_path)
    sdf_path, text, sdf_text = scaled_files(scaled, yaml_path)
    atomic_write_text(sdf_path, sdf_text)
    atomic_write_text(yaml_path, text)
    data = yaml.safe_load(text)
    return parameters_from_dict(data, source=str(yaml_path))
