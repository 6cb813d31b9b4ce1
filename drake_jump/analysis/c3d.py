"""C3D files: force platforms and sagittal markers of a measured jump, and a simulated
jump written as one.

Read through `ezc3d <https://github.com/pyomeca/ezc3d>`_ (pyomeca; C++ with Python
wheels for 3.12 on Linux, macOS and Windows; reads and writes every C3D processor
format, integer and float, and keeps up with the C3D.org specification), rather than a
reader of our own or ``c3d`` (pure Python, read-mostly). ezc3d returns the analog
channels in physical units: ``(stored - ANALOG:OFFSET) * ANALOG:SCALE *
ANALOG:GEN_SCALE``.

**Force platforms** (group FORCE_PLATFORM): ``USED`` plates, each of ``TYPE`` 1-4 with
its analog channels ``CHANNEL`` (1-based) and its ``CORNERS`` (read, reported). The
vertical force of a plate is its Fz channel (types 1, 2: the third channel; type 3:
the sum of its four Fz channels, 5-8; type 4: the third row of ``CAL_MATRIX`` times
its six channels). A plate lies in the floor, so its Fz is the vertical force. As for
a CSV, a total whose mean is negative is the plate's reaction (the sign of most
systems) and every plate is negated; several plates are summed, and kept per plate
(``ForcePlateTrial.legs``, in the file's order: e.g. left and right) for the
asymmetry. Time is ``(ANALOG sample) / ANALOG:RATE`` from the first frame.

**Markers**, the minimal sagittal set (labels case-insensitive, with an optional side
prefix ``L``/``R``/``LEFT``/``RIGHT`` and ``_``, and a subject prefix ``Name:``):

========  =============================================  ===========================
landmark  labels                                         on the body
========  =============================================  ===========================
toe       TOE, MTP, MT5, MT2, MT1                        metatarsal heads (model toe)
ankle     ANK, ANKLE, LMAL, MAL, MALL                    lateral malleolus
heel      HEE, HEEL, CAL                                 calcaneus (if no ankle)
knee      KNE, KNEE, LFE, LEP                            lateral femoral epicondyle
hip       HIP, GTR, TRO, TROCH                           greater trochanter
shoulder  SHO, SHOULDER, ACR                             acromion (top of the HAT)
========  =============================================  ===========================

One side is used (the right if complete, else the left, else unsided labels; or the
one asked for). The lab's vertical is the axis along which shoulder minus toe is
largest; forward is the horizontal direction from ankle (heel) to toe. In the plane
of vertical and forward the segment angles phi (foot toe->ankle, shank, thigh, HAT
hip->shoulder) give the model's anatomical angles (180 deg = extended,
:func:`~drake_jump.model.skeleton.anatomical_angles`): ankle pi + (phi2 - phi1), knee
pi - (phi3 - phi2), hip pi + (phi4 - phi3). With the heel instead of the ankle marker
the foot and shank lines run through the heel, so the ankle angle is offset by the
(constant) angle between the two foot lines: compare its changes, not its value.
POINT:UNITS mm (default) or m. A marker of the set missing in any frame (ezc3d's
NaN, or a negative residual) is an error, as is a missing marker.
"""

from __future__ import annotations

import os
import re
import struct
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.analysis.trial import ForcePlateTrial, JointAngleTrial, trial_from_arrays
from drake_jump.util.errors import InputError
from drake_jump.util.files import atomic_write_bytes

MAX_C3D_BYTES = 512 << 20
"""Largest C3D file read, bytes (a 10-minute capture of 100 markers and 64 channels at
1 kHz is some 200 MB)."""
C3D_SUFFIXES = (".c3d",)
"""File endings read as C3D."""
C3D_MAGIC = 0x50
"""The second byte of every C3D file (its header's key)."""

LANDMARKS = ("toe", "ankle", "heel", "knee", "hip", "shoulder")
MARKER_ALIASES: dict[str, tuple[str, ...]] = {
    "toe": ("TOE", "MTP", "MT5", "MT2", "MT1"),
    "ankle": ("ANK", "ANKLE", "LMAL", "MAL", "MALL"),
    "heel": ("HEE", "HEEL", "CAL"),
    "knee": ("KNE", "KNEE", "LFE", "LEP"),
    "hip": ("HIP", "GTR", "TRO", "TROCH"),
    "shoulder": ("SHO", "SHOULDER", "ACR"),
}
"""Labels of each landmark of the minimal marker set (without side prefix)."""
SIDES = {"right": ("R", "RIGHT"), "left": ("L", "LEFT"), "": ("",)}
"""Side prefixes of a label (the unsided set has none)."""

PLATE_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}
"""Analog channels of each force-platform type."""


@dataclass(frozen=True)
class Plate:
    """One force platform of a C3D file."""

    number: int
    """1-based, in the file's order."""
    type: int
    channels: tuple[int, ...]
    """Its analog channels, 1-based."""
    corners: np.ndarray | None
    """(4, 3) lab coordinates of its corners, m, if given."""


@dataclass(frozen=True)
class C3DTrial:
    """What a C3D file holds for the jump analysis."""

    force: ForcePlateTrial
    """Vertical force at the analog rate (per plate in ``legs`` if several)."""
    plates: tuple[Plate, ...]
    analog_rate_hz: float
    point_rate_hz: float
    angles: JointAngleTrial | None
    """Joint angles from the markers, None if the file has not the minimal set."""
    markers: Mapping[str, str]
    """Landmark -> the label used (empty without angles)."""
    marker_problem: str = ""
    """Why there are no angles (empty if there are)."""


def is_c3d(path: str | Path) -> bool:
    """Whether ``path`` names a C3D file (by its ending)."""
    return Path(path).suffix.lower() in C3D_SUFFIXES


# ----------------------------------------------------------------------------- reading


def _open(path: str | Path) -> Any:
    """The ezc3d object of a C3D file; one-line InputError if it is missing, not a C3D
    file, corrupt or truncated."""
    import ezc3d  # here, not at the top: a CSV trial or a report pays nothing for it

    path = Path(path)
    try:
        if not path.exists():
            raise InputError(f"{path}: C3D file does not exist")
        if path.is_dir():
            raise InputError(f"{path}: is a folder, expected a C3D file")
        size = path.stat().st_size
        with path.open("rb") as stream:
            head = stream.read(1024)
    except OSError as err:
        raise InputError(f"{path}: cannot read the C3D file ({err.strerror or err})") from None
    if size > MAX_C3D_BYTES:
        raise InputError(f"{path}: larger than {MAX_C3D_BYTES >> 20} MB, not a C3D trial")
    if len(head) < 512 or head[1] != C3D_MAGIC or head[0] < 2:
        raise InputError(f"{path}: not a C3D file (no C3D header in its first 512 bytes)")
    _check_complete(head, path, size)
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as err:  # ezc3d raises RuntimeError, IndexError, ... on bad files
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(f"{path}: corrupt or truncated C3D file ({reason})") from None
    return c3d


def _check_complete(head: bytes, path: Path, size: int) -> None:
    """A file shorter than its header's frames and channels need is truncated (ezc3d
    reads what there is and shortens its header to match). The header's words: 2 the
    points, 3 the analog samples per frame, 4-5 the first and last frame (unsigned),
    7-8 the scale (negative: float data), 9 the first block of the data; the
    processor type (84 Intel, 85 DEC: little-endian; 86 MIPS: big-endian) is the
    fourth byte of the parameter section."""
    block = head[0]
    processor = head[512 + 3] if len(head) > 512 + 3 else 84
    order = ">" if processor == 86 else "<"
    points, analogs, first, last = struct.unpack(order + "HHHH", head[2:10])
    (scale,) = struct.unpack(order + "f", head[12:16]) if processor != 85 else (-1.0,)
    if processor == 85:  # DEC floats: the sign bit is where Intel's is
        scale = -1.0 if head[15] & 0x80 else 1.0
    (start,) = struct.unpack(order + "H", head[16:18])
    frames = last - first + 1
    if frames <= 0 or start <= block:
        return
    word = 4 if scale < 0 else 2
    needed = (start - 1) * 512 + frames * (points * 4 + analogs) * word
    if size < needed:
        raise InputError(
            f"{path}: truncated C3D file ({size} bytes, its header's {frames} frames need {needed})"
        )


def _parameter(c3d: Any, group: str, name: str) -> Any:
    """The value of parameter GROUP:NAME, or None."""
    groups = c3d["parameters"]
    if group not in groups or name not in groups[group]:
        return None
    value = groups[group][name]["value"]
    if isinstance(value, list) and not value:
        return None
    if isinstance(value, np.ndarray) and value.size == 0:
        return None
    return value


def _plates(c3d: Any, path: Path) -> tuple[Plate, ...]:
    used = _parameter(c3d, "FORCE_PLATFORM", "USED")
    n = 0 if used is None else int(np.ravel(used)[0])
    if n <= 0:
        raise InputError(f"{path}: no force platforms (FORCE_PLATFORM:USED is 0 or missing)")
    types = _parameter(c3d, "FORCE_PLATFORM", "TYPE")
    channel = _parameter(c3d, "FORCE_PLATFORM", "CHANNEL")
    if types is None or np.size(types) < n:
        raise InputError(f"{path}: FORCE_PLATFORM:TYPE does not give the type of {n} plates")
    if channel is None:
        raise InputError(f"{path}: no force-plate channels (FORCE_PLATFORM:CHANNEL missing)")
    channel = np.asarray(channel, dtype=float)
    if channel.ndim == 1:
        channel = channel.reshape(-1, 1)
    corners = _parameter(c3d, "FORCE_PLATFORM", "CORNERS")
    corners = None if corners is None else np.asarray(corners, dtype=float)
    units = _parameter(c3d, "POINT", "UNITS")
    unit = 0.001 if units is None or str(np.ravel(units)[0]).strip().lower() != "m" else 1.0
    out = []
    for k in range(n):
        kind = int(np.ravel(types)[k])
        if kind not in PLATE_CHANNELS:
            raise InputError(f"{path}: force plate {k + 1} is of type {kind}; types 1-4 are read")
        cols = channel[:, k] if k < channel.shape[1] else np.zeros(0)
        cols = tuple(int(c) for c in cols[: PLATE_CHANNELS[kind]])
        plate_corners = None
        if corners is not None and corners.ndim == 3 and corners.shape[2] > k:
            plate_corners = corners[:, :, k].T * unit
        out.append(Plate(k + 1, kind, cols, plate_corners))
    return tuple(out)


def _vertical(plate: Plate, analogs: np.ndarray, c3d: Any, path: Path) -> np.ndarray:
    """The plate's vertical force channel(s) combined, in the analogs' units (N)."""
    count = analogs.shape[0]
    rows = {1: [2], 2: [2], 3: [4, 5, 6, 7], 4: [0, 1, 2, 3, 4, 5]}[plate.type]
    needed = [plate.channels[r] if r < len(plate.channels) else 0 for r in rows]
    bad = [c for c in needed if not 1 <= c <= count]
    if bad:
        raise InputError(
            f"{path}: force plate {plate.number} (type {plate.type}) has no vertical force "
            f"channel (FORCE_PLATFORM:CHANNEL gives {bad[0]}; the file has {count} analog "
            "channels)"
        )
    data = analogs[[c - 1 for c in needed]]
    if plate.type == 3:
        return data.sum(axis=0)
    if plate.type == 4:
        cal = _parameter(c3d, "FORCE_PLATFORM", "CAL_MATRIX")
        if cal is None or np.asarray(cal).ndim != 3 or np.shape(cal)[2] < plate.number:
            raise InputError(
                f"{path}: force plate {plate.number} is of type 4 but FORCE_PLATFORM:"
                "CAL_MATRIX does not give its 6x6 calibration matrix"
            )
        matrix = np.asarray(cal, dtype=float)[:, :, plate.number - 1]
        return matrix[2] @ data
    return data[0]


def _force_trial(c3d: Any, path: Path) -> tuple[ForcePlateTrial, tuple[Plate, ...], float]:
    plates = _plates(c3d, path)
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)
    if analogs.ndim != 3 or analogs.shape[1] == 0 or analogs.shape[2] == 0:
        raise InputError(f"{path}: force plates are declared but the file has no analog data")
    analogs = analogs[0]
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    if not rate > 0:
        raw = _parameter(c3d, "ANALOG", "RATE")
        rate = 0.0 if raw is None else float(np.ravel(raw)[0])
    if not rate > 0:
        raise InputError(f"{path}: no analog rate (ANALOG:RATE)")
    legs = np.column_stack([_vertical(p, analogs, c3d, path) for p in plates])
    if not np.all(np.isfinite(legs)):
        k = int(np.flatnonzero(~np.all(np.isfinite(legs), axis=1))[0])
        raise InputError(f"{path}: the force-plate channels are not numbers at sample {k + 1}")
    if np.mean(legs.sum(axis=1)) < 0:
        legs = -legs
    point_rate = float(c3d["header"]["points"]["frame_rate"]) or rate
    first = int(c3d["header"]["points"]["first_frame"])
    time = first / point_rate + np.arange(legs.shape[0]) / rate
    trial = trial_from_arrays(time, legs.sum(axis=1), legs if len(plates) > 1 else None, str(path))
    return trial, plates, rate


def read_c3d(path: str | Path, side: str | None = None) -> C3DTrial:
    """The force platforms and (if the file has the minimal marker set) the joint angles
    of a C3D file. ``side``: "right", "left" or "" (unsided labels); default the first
    complete of these. One-line InputError naming the file and the problem."""
    path = Path(path)
    c3d = _open(path)
    force, plates, rate = _force_trial(c3d, path)
    point_rate = float(c3d["header"]["points"]["frame_rate"])
    try:
        angles, used = _angles(c3d, path, side)
        problem = ""
    except InputError as err:
        if side is not None:
            raise
        angles, used, problem = None, {}, str(err)
    return C3DTrial(force, plates, rate, point_rate, angles, used, problem)


def read_c3d_trial(path: str | Path) -> ForcePlateTrial:
    """The vertical force of a C3D file's plates (:func:`read_c3d`)."""
    return read_c3d(path).force


def read_c3d_angles(path: str | Path, side: str | None = None) -> JointAngleTrial:
    """The joint angles from a C3D file's markers; InputError if markers are missing."""
    path = Path(path)
    angles, _ = _angles(_open(path), path, side)
    return angles


# ----------------------------------------------------------------------------- markers


def _label_key(label: str) -> str:
    return re.sub(r"[\s_\-]", "", label.split(":")[-1]).upper()


def find_markers(labels: list[str], side: str | None = None) -> tuple[str, dict[str, int]]:
    """(side, {landmark: index of its label}) of the first complete minimal set (toe,
    ankle or heel, knee, hip, shoulder); InputError naming what is missing."""
    keys = [_label_key(label) for label in labels]
    sides = list(SIDES) if side is None else [side]
    if side is not None and side not in SIDES:
        raise InputError(f"marker side: choose right, left or '' (unsided), got {side!r}")
    missing_first: list[str] = []
    for s in sides:
        found: dict[str, int] = {}
        for landmark, aliases in MARKER_ALIASES.items():
            names = {p + a for p in SIDES[s] for a in aliases}
            hits = [i for i, k in enumerate(keys) if k in names]
            if hits:
                found[landmark] = hits[0]
        if "ankle" not in found and "heel" in found:
            found["ankle"] = found.pop("heel")
        found.pop("heel", None)
        missing = [m for m in ("toe", "ankle", "knee", "hip", "shoulder") if m not in found]
        if not missing:
            return s, found
        if s == sides[0] or len(missing) < len(missing_first):
            missing_first = [f"{s} {m}".strip() for m in missing]
    shown = ", ".join(labels[:20]) or "none"
    raise InputError(
        f"markers missing: no {', '.join(missing_first)} marker (the minimal set is toe, "
        f"ankle or heel, knee, hip, shoulder; the file's labels: {shown})"
    )


def _angles(c3d: Any, path: Path, side: str | None) -> tuple[JointAngleTrial, dict[str, str]]:
    labels = list(np.ravel(_parameter(c3d, "POINT", "LABELS") or []))
    more = _parameter(c3d, "POINT", "LABELS2")
    if more is not None:
        labels += list(np.ravel(more))
    points = np.asarray(c3d["data"]["points"], dtype=float)
    if not labels or points.ndim != 3 or points.shape[1] == 0:
        raise InputError(f"{path}: markers missing: the file has no markers")
    labels = [str(x).strip() for x in labels[: points.shape[1]]]
    try:
        _, index = find_markers(labels, side)
    except InputError as err:
        raise InputError(f"{path}: {err}") from None
    units = _parameter(c3d, "POINT", "UNITS")
    unit = 0.001 if units is None or str(np.ravel(units)[0]).strip().lower() != "m" else 1.0
    residuals = c3d["data"].get("meta_points", {}).get("residuals")
    xyz: dict[str, np.ndarray] = {}
    for landmark, i in index.items():
        p = points[:3, i, :].T * unit
        bad = ~np.all(np.isfinite(p), axis=1)
        if residuals is not None:
            bad |= np.asarray(residuals)[0, i, :] < 0
        if np.any(bad):
            frames = np.flatnonzero(bad)
            raise InputError(
                f"{path}: marker {labels[i]} ({landmark}) is missing in {frames.size} frames "
                f"(first frame {frames[0] + 1}); fill its gaps"
            )
        xyz[landmark] = p
    rate = float(c3d["header"]["points"]["frame_rate"])
    first = int(c3d["header"]["points"]["first_frame"])
    time = (first + np.arange(points.shape[2])) / rate
    angles = marker_angles(xyz)
    checked = trial_from_arrays(time, angles[:, 0], source=str(path))
    used = {landmark: labels[i] for landmark, i in index.items()}
    return JointAngleTrial(checked.time, angles, str(path)), used


def marker_angles(xyz: Mapping[str, np.ndarray]) -> np.ndarray:
    """Anatomical ankle, knee, hip angles (deg, (n, 3)) from lab positions (n, 3) of the
    landmarks toe, ankle, knee, hip, shoulder (the module docstring gives the method)."""
    toe, ankle, knee, hip, shoulder = (
        np.asarray(xyz[k], float) for k in ("toe", "ankle", "knee", "hip", "shoulder")
    )
    up_axis = int(np.argmax(np.abs(np.mean(shoulder - toe, axis=0))))
    up = np.zeros(3)
    up[up_axis] = np.sign(np.mean(shoulder - toe, axis=0)[up_axis])
    foot = np.mean(toe - ankle, axis=0)
    forward = foot - (foot @ up) * up
    if np.linalg.norm(forward) < 1e-9:
        raise InputError("markers: the toe is straight above the ankle, no forward direction")
    forward /= np.linalg.norm(forward)

    def plane(p: np.ndarray) -> np.ndarray:
        return np.column_stack([p @ forward, p @ up])

    segments = [(ankle, toe), (knee, ankle), (hip, knee), (shoulder, hip)]
    phi = np.column_stack([np.arctan2(*plane(a - b).T[::-1]) for a, b in segments])
    rel = np.angle(np.exp(1j * np.diff(phi, axis=1)))  # wrapped to (-pi, pi]
    anatomical = np.column_stack([np.pi + rel[:, 0], np.pi - rel[:, 1], np.pi + rel[:, 2]])
    return np.degrees(anatomical)


# ----------------------------------------------------------------------------- writing


def c3d_bytes(
    trial: ForcePlateTrial,
    markers: Mapping[str, np.ndarray] | None = None,
    point_rate_hz: float | None = None,
    analog_scale: float = 1.0,
) -> bytes:
    """A C3D file (float format) of a trial: one type-2 plate per column of
    ``trial.legs`` (else one plate), its vertical force as the plate's reaction
    (negative Fz, the common sign), Fx, Fy, Mx, My, Mz zero, ``ANALOG:SCALE``
    ``analog_scale``; ``markers`` {label: (frames, 3) m} at ``point_rate_hz`` (default
    a fifth of the analog rate), in mm. The analog samples are cut to whole frames."""
    import ezc3d

    rate = round(trial.sample_rate, 6)
    if point_rate_hz is None:
        point_rate_hz = rate / 5
    ratio = round(rate / point_rate_hz)
    if ratio < 1 or abs(ratio * point_rate_hz - rate) > 1e-6 * rate:
        raise InputError(
            f"C3D: the analog rate {rate:g} Hz must be a multiple of the point rate "
            f"{point_rate_hz:g} Hz"
        )
    legs = trial.force[:, None] if trial.legs is None else trial.legs
    frames = legs.shape[0] // ratio
    if markers is not None:
        frames = min(frames, *(np.asarray(p).shape[0] for p in markers.values()))
    legs = legs[: frames * ratio]
    n_plates = legs.shape[1]
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [float(point_rate_hz)]
    labels = tuple(markers) if markers else ()
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["ANALOG"]["RATE"]["value"] = [float(rate)]
    names = tuple(
        f"{a}{k + 1}" for k in range(n_plates) for a in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    )
    c["parameters"]["ANALOG"]["LABELS"]["value"] = names
    analogs = np.zeros((1, 6 * n_plates, frames * ratio))
    for k in range(n_plates):
        analogs[0, 6 * k + 2] = -legs[:, k]
    c["data"]["analogs"] = analogs
    pts = np.zeros((4, len(labels), frames))
    for i, label in enumerate(labels):
        pts[:3, i, :] = np.asarray(markers[label], float)[:frames].T * 1000.0
        pts[3, i, :] = 1.0
    c["data"]["points"] = pts
    c.add_parameter("POINT", "UNITS", "mm")
    c.add_parameter("ANALOG", "SCALE", [float(analog_scale)] * (6 * n_plates))
    c.add_parameter("ANALOG", "UNITS", ["N"] * 3 * n_plates + ["Nmm"] * 3 * n_plates)
    c.add_parameter("FORCE_PLATFORM", "USED", [n_plates])
    c.add_parameter("FORCE_PLATFORM", "TYPE", [2] * n_plates)
    channel = np.arange(1, 6 * n_plates + 1, dtype=float).reshape(n_plates, 6).T
    c.add_parameter("FORCE_PLATFORM", "CHANNEL", channel)
    corners = np.zeros((3, 4, n_plates))
    for k in range(n_plates):  # 0.6 x 0.4 m plates side by side, in mm
        x0 = 600.0 * k
        corners[:, :, k] = [[x0 + 600, x0, x0, x0 + 600], [400, 400, 0, 0], [0, 0, 0, 0]]
    c.add_parameter("FORCE_PLATFORM", "CORNERS", corners)
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.zeros((3, n_plates)))
    fd, name = tempfile.mkstemp(suffix=".c3d")
    os.close(fd)
    try:
        c.write(name)
        return Path(name).read_bytes()
    finally:
        os.unlink(name)


def write_c3d(
    trial: ForcePlateTrial,
    path: str | Path,
    markers: Mapping[str, np.ndarray] | None = None,
    point_rate_hz: float | None = None,
) -> Path:
    """Write :func:`c3d_bytes` to ``path`` atomically; the path."""
    atomic_write_bytes(path, c3d_bytes(trial, markers, point_rate_hz))
    return Path(path)
