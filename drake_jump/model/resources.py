"""Where the model files live, and the one helper that configures Drake's parser.

The model files (SDF, ``package.xml``, parameter YAML) are in the top-level ``sdf/``
folder of the source tree and ship inside the wheel as ``drake_jump/sdf``. They are
resolved through the ROS-style package ``drake_jump`` (``package://drake_jump/...``),
never through a path relative to the working directory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pydrake.multibody.parsing import Parser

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


def make_parser(plant) -> Parser:
    """A Parser for ``plant`` that knows the ``drake_jump`` package."""
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(model_directory()))
    return parser
