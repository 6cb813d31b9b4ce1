"""Where the model files live, the check of a skeleton file, and the one helper that
configures Drake's parser.

The model files (SDF, ``package.xml``, parameter YAML) are in the top-level ``sdf/``
folder of the source tree and ship inside the wheel as ``drake_jump/sdf``. They are
resolved through the ROS-style package ``drake_jump`` (``package://drake_jump/...``),
never through a path relative to the working directory.

A skeleton file is checked before Drake sees it (:func:`check_skeleton`): it must exist,
be an SDF file (XML with an ``<sdf>`` root) and hold one model with exactly the expected
links (each with a mass and an inertia Iyy > 0) and revolute joints, each joint
joining the expected parent and child about -y.
Every failure is a one-line :class:`~drake_jump.util.errors.ParameterError` naming the
file.
"""

from __future__ import annotations

import functools
import math
import stat as stat_module
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
from pydrake.multibody.parsing import Parser

from drake_jump.util.errors import ParameterError

PACKAGE_NAME = "drake_jump"
PACKAGE_URI = f"package://{PACKAGE_NAME}/"


def model_directory() -> Path:
    """Folder holding ``package.xml``, the SDF files and the parameter YAML files."""
    installed = Path(str(resources.files(PACKAGE_NAME))) / "sdf"
    if (installed / "package.xml").is_file():
        return installed
    source_tree = Path(__file__).resolve().parents[2] / "sdf"
    if (source_tree / "package.xml").is_file():
        return source_tree
    raise FileNotFoundError(
        f"drake_jump model files not found in {installed} or {source_tree}: reinstall the package"
    )


def resolve_uri(uri: str, relative_to: Path | None = None) -> Path:
    """Resolve ``package://drake_jump/FILE`` or a plain path (relative to ``relative_to``)."""
    if uri.startswith(PACKAGE_URI):
        return model_directory() / uri[len(PACKAGE_URI) :]
    path = Path(uri)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    return path


MAX_FILE_BYTES = 64 << 20
"""Largest model file (SDF, parameter YAML) read, bytes: a larger one is no model file."""

HINGE_AXIS = (0.0, -1.0, 0.0)
"""The axis every joint of the skeleton turns about (the planar model's -y)."""


def check_skeleton(
    uri: str,
    relative_to: Path | None,
    links: Sequence[str],
    joints: Sequence[tuple[str, str, str]],
) -> Path:
    """The SDF file (absolute path) a skeleton URI names, checked; ParameterError naming
    it if it is bad.

    ``uri`` is ``package://drake_jump/FILE`` or a path (relative to ``relative_to``).
    The file must exist, be readable XML with an ``<sdf>`` root and one ``<model>`` whose
    links are exactly ``links``, each with a mass and an inertia Iyy > 0 (Drake itself
    accepts a negative mass), and whose joints are exactly ``joints``, each
    ``(name, parent link or "world", child link)``, revolute about -y. The check of a
    file is remembered until it changes (its modification time or size).
    """
    if not uri.strip():
        raise ParameterError(f"skeleton: expected a package:// URI or a file path, got {uri!r}")
    if "://" in uri and not uri.startswith(PACKAGE_URI):
        raise ParameterError(
            f"skeleton {_short(repr(uri))}: unknown package (use {PACKAGE_URI}FILE or a file path)"
        )
    path = resolve_uri(uri, relative_to)
    full = path.absolute()
    shown = _short(str(full) if str(full) == uri else f"{uri!r} ({full})")
    try:
        exists, folder = path.exists(), path.is_dir()
        stat = path.stat() if exists else None
    except OSError as err:  # e.g. a name too long for the file system
        raise ParameterError(
            f"skeleton {shown} cannot be looked up ({err.strerror or err})"
        ) from None
    if stat is None:
        raise ParameterError(f"skeleton {shown} does not exist")
    if folder:
        raise ParameterError(f"skeleton {shown} is a folder, expected an SDF file")
    if not stat_module.S_ISREG(stat.st_mode):  # /dev/zero would never end
        raise ParameterError(
            f"skeleton {shown} is not a regular file (a device, pipe or socket), "
            f"expected an SDF file"
        )
    if stat.st_size > MAX_FILE_BYTES:
        raise ParameterError(f"skeleton {shown}: larger than {MAX_FILE_BYTES >> 20} MB")
    problem = _sdf_problem(str(path), stat.st_mtime_ns, stat.st_size, tuple(links), tuple(joints))
    if problem:
        raise ParameterError(f"skeleton {shown}: {problem}")
    return full


def _short(text: str, limit: int = 160) -> str:
    """``text``, shortened in the middle to ``limit`` characters for a one-line message."""
    return text if len(text) <= limit else f"{text[: limit // 2]}...{text[-limit // 2 :]}"


@functools.lru_cache(maxsize=64)
def _sdf_problem(
    path: str,
    mtime_ns: int,
    size: int,
    links: tuple[str, ...],
    joints: tuple[tuple[str, str, str], ...],
) -> str:
    """What is wrong with the SDF file at ``path`` (empty if nothing); cached by its stat."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        return f"cannot read it ({err.strerror or err})"
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as err:
        return f"not valid XML ({err})"
    if root.tag != "sdf":
        return f"not an SDF file (its root element is <{root.tag}>, expected <sdf>)"
    models = root.findall("model")
    if len(models) != 1:
        found = "no <model>" if not models else f"{len(models)} <model> elements"
        return f"{found} in the file, expected one model of the skeleton"
    model = models[0]
    if model.find("include") is not None or model.find("model") is not None:
        return "its model includes other models; the skeleton must be one flat model"
    names = [link.get("name") for link in model.findall("link")]
    expected = ", ".join(links)
    for name in links:
        if name not in names:
            return f"its model has no link {name!r} (it has {', '.join(map(str, names)) or 'none'})"
    for name in names:
        if name not in links:
            return f"its model has a link {name!r} besides {expected}"
    for link in model.findall("link"):
        name = link.get("name")
        for where, what in (("mass", "the mass (kg)"), ("inertia/iyy", "the inertia Iyy (kg m^2)")):
            text = link.findtext(f"inertial/{where}")
            if _positive_number(text) is None:
                got = "none" if text is None else repr(text.strip())
                return f"link {name!r}: {what} must be a finite number > 0, got {got}"
        problem = _inertia_problem(link.find("inertial/inertia"))
        if problem:
            return f"link {name!r}: {problem}"
    found = {j.get("name"): j for j in model.findall("joint")}
    for name, parent, child in joints:
        joint = found.get(name)
        if joint is None:
            return (
                f"its model has no joint {name!r} (it has {', '.join(map(str, found)) or 'none'})"
            )
        kind = joint.get("type")
        if kind != "revolute":
            return f"joint {name!r} must be revolute, got {kind!r}"
        got = ((joint.findtext("parent") or "").strip(), (joint.findtext("child") or "").strip())
        if got != (parent, child):
            return f"joint {name!r} must join {parent} to {child}, got {got[0]} to {got[1]}"
        problem = _axis_problem(joint.findtext("axis/xyz"))
        if problem:
            return f"joint {name!r}: axis must be 0 -1 0 (every hinge turns about -y), {problem}"
    for name in found:
        if name not in {j[0] for j in joints}:
            return f"its model has a joint {name!r} besides {', '.join(j[0] for j in joints)}"
    return ""


INERTIA_DEFAULTS = {"ixx": 1.0, "iyy": 1.0, "izz": 1.0, "ixy": 0.0, "ixz": 0.0, "iyz": 0.0}
"""SDF's default of each inertia element (sdformat.org, ``<inertia>``)."""


def _inertia_problem(element: ElementTree.Element | None) -> str:
    """What makes a link's ``<inertia>`` physically impossible (empty if nothing): each
    principal moment of a rigid body must be > 0 and at most the sum of the other two
    (the triangle inequality; Drake only warns about it, in nine lines, and simulates)."""
    values = {}
    for key, default in INERTIA_DEFAULTS.items():
        text = None if element is None else element.findtext(key)
        try:
            values[key] = default if text is None else float(text.strip())
        except ValueError:
            return f"the inertia {key} must be a number (kg m^2), got {text.strip()!r}"
        if not math.isfinite(values[key]):
            return f"the inertia {key} must be a finite number (kg m^2), got {text.strip()!r}"
    xx, yy, zz = values["ixx"], values["iyy"], values["izz"]
    xy, xz, yz = values["ixy"], values["ixz"], values["iyz"]
    # the principal moments: the eigenvalues of the symmetric 3x3 matrix
    moments = [float(m) for m in np.linalg.eigvalsh([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])]
    shown = f"(ixx {xx:g}, iyy {yy:g}, izz {zz:g}, ixy {xy:g}, ixz {xz:g}, iyz {yz:g})"
    scale = max(abs(v) for v in values.values())
    tolerance = 1e-9 * scale
    if min(moments) <= tolerance:
        return f"the inertia {shown} has a principal moment <= 0; every one must be > 0"
    if 2 * max(moments) > sum(moments) + tolerance:
        return (
            f"the inertia {shown} breaks the triangle inequality: no principal moment of a "
            "rigid body exceeds the sum of the other two"
        )
    return ""


def _positive_number(text: str | None) -> float | None:
    try:
        value = float(text.strip()) if text is not None else math.nan
    except ValueError:
        return None
    return value if math.isfinite(value) and value > 0 else None


def _axis_problem(text: str | None) -> str:
    if text is None:
        return "got none"
    try:
        axis = [float(v) for v in text.split()]
    except ValueError:
        return f"got {text.strip()!r}"
    norm = math.sqrt(sum(v * v for v in axis)) if len(axis) == 3 else 0.0
    if norm == 0.0 or any(abs(v / norm - h) > 1e-9 for v, h in zip(axis, HINGE_AXIS, strict=True)):
        return f"got {text.strip()!r}"
    return ""


def make_parser(plant) -> Parser:
    """A Parser for ``plant`` that knows the ``drake_jump`` package."""
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(model_directory()))
    return parser
