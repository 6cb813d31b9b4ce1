"""The stimulation families by name, for reading controls back from files."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from drake_jump.control.base import Control
from drake_jump.control.countermovement import CountermovementControl
from drake_jump.control.free import FreeStimulationControl
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.util.errors import InputError

FAMILIES: dict[str, type[Control]] = {
    cls.family: cls for cls in (SwitchTimeControl, CountermovementControl, FreeStimulationControl)
}
"""Every stimulation family, by its ``family`` name."""


def family(name: str) -> type[Control]:
    """The family called ``name``, else InputError listing the families."""
    try:
        return FAMILIES[name]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown control family {name!r}: use one of {', '.join(FAMILIES)}"
        ) from None


def control_from_dict(data: Any, where: str = "control") -> Control:
    """The control of a result file's ``control`` mapping (its ``family`` names the
    family; files written before families were named hold the countermovement keys)."""
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: expected a mapping, got {data!r}")
    name = data.get("family", CountermovementControl.family if "off_times_s" in data else None)
    if name is None:
        raise InputError(f"{where}: expected a mapping with the key 'family'")
    return family(name).from_dict(data, where)
