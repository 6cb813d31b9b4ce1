"""The stimulation families by name: one registry of their descriptions.

Each family module declares its :class:`~drake_jump.control.spec.FamilySpec` (``SPEC``);
this module registers the built-in ones, and everything above the control layer (the
command line, study files, sweeps, result files) finds a family here by its name or its
Control class. Adding a family is its module and one :func:`register` line.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from drake_jump.control import countermovement, free, switch_time
from drake_jump.control.base import Control
from drake_jump.control.countermovement import CountermovementControl
from drake_jump.control.spec import FamilySpec
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.util.errors import InputError

SPECS: dict[str, FamilySpec] = {}
"""Every family's description, by its ``family`` name, in the order registered."""

DEFAULT_FAMILY: type[Control] = SwitchTimeControl
"""The squat jump's family: that of a plain ``optimise``, of ``--control`` when it is not
given, and of a study condition's ``switch_times`` shorthand."""


def register(spec: FamilySpec) -> FamilySpec:
    """Make ``spec``'s family known by its name (ValueError if the name is taken by
    another family, or if the description does not match the family's ``create``)."""
    spec.check()
    taken = SPECS.get(spec.name)
    if taken is not None and taken is not spec:
        raise ValueError(f"a control family named {spec.name!r} is already registered")
    SPECS[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Forget the family ``name`` (a test's own family)."""
    SPECS.pop(name, None)


register(switch_time.SPEC)
register(countermovement.SPEC)
register(free.SPEC)


class _Families(Mapping[str, type[Control]]):
    """The Control class of every registered family, by name (a view of :data:`SPECS`)."""

    def __getitem__(self, name: str) -> type[Control]:
        return SPECS[name].control

    def __iter__(self) -> Iterator[str]:
        return iter(SPECS)

    def __len__(self) -> int:
        return len(SPECS)


FAMILIES: Mapping[str, type[Control]] = _Families()
"""Every stimulation family, by its ``family`` name."""


def family(name: str) -> type[Control]:
    """The family called ``name``, else InputError listing the families."""
    return spec(name).control


def spec(name_or_family: str | type[Control]) -> FamilySpec:
    """The description of a family, by name or Control class (InputError if unknown)."""
    name = name_or_family if isinstance(name_or_family, str) else None
    if name is None:
        name = getattr(name_or_family, "family", None)
    try:
        found = SPECS[name]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown control family {name_or_family!r}: use one of {', '.join(SPECS)}"
        ) from None
    if not isinstance(name_or_family, str) and found.control is not name_or_family:
        raise InputError(f"control family {name!r} is not registered for {name_or_family}")
    return found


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
