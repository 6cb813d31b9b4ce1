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


CONTROL_KEY = "control"
"""The key of a result record that holds its control (:meth:`Control.to_dict`)."""
SWITCH_TIME_KEYS: tuple[str, ...] = ("switch_times_s", "ramp_rate_per_s")
"""The keys that describe a squat jump's stimulation in files without ``control``."""


def control_from_dict(data: Any, where: str = "control") -> Control:
    """The control of a result file's ``control`` mapping (its ``family`` names the
    family; files written before families were named hold the countermovement keys)."""
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: expected a mapping, got {data!r}")
    name = data.get("family", CountermovementControl.family if "off_times_s" in data else None)
    if name is None:
        raise InputError(f"{where}: expected a mapping with the key 'family'")
    return family(name).from_dict(data, where)


def record_control(record: Mapping[str, Any]) -> Control:
    """The control of a result record: its ``control`` mapping (any family), or, in a
    file written before controls were recorded, the squat jump's ``switch_times_s`` (a
    mapping SOL..HAM or six times) and ``ramp_rate_per_s``. InputError if malformed."""
    if CONTROL_KEY in record:
        return control_from_dict(record[CONTROL_KEY], CONTROL_KEY)
    data = {key: record[key] for key in SWITCH_TIME_KEYS}
    return SwitchTimeControl.from_dict(data, "switch_times_s, ramp_rate_per_s")
