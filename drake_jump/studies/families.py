"""What a study needs of each stimulation family to optimise one of its controls: the
family's own description (:class:`~drake_jump.control.spec.FamilySpec`, registered in
:mod:`drake_jump.control.registry`), looked up by the family's Control class.

A study file names a family (``control: {optimise: {family: countermovement, ...}}``);
the keys of its ``optimise`` mapping are the options of the family's description (the
keyword arguments of its decision variables' ``create``); a ``ramp-rate:R``
manipulation sets its ramp option; an ``initial`` condition starts it through its warm
start; the sensitivity table moves its times one at a time. No family is named here:
adding one is its module and its line in the registry.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from drake_jump.control.base import Control
from drake_jump.control.registry import SPECS, spec
from drake_jump.control.spec import FamilySpec

FamilyOptimisation = FamilySpec
"""What a study optimises a family with: its description."""


class _ByControl(Mapping[type[Control], FamilySpec]):
    """The description of every registered family, keyed by its Control class."""

    def __getitem__(self, family: type[Control]) -> FamilySpec:
        for entry in SPECS.values():
            if entry.control is family:
                return entry
        raise KeyError(family)

    def __iter__(self) -> Iterator[type[Control]]:
        return iter([entry.control for entry in SPECS.values()])

    def __len__(self) -> int:
        return len(SPECS)


OPTIMISATION: Mapping[type[Control], FamilySpec] = _ByControl()
"""What a study needs of each family, keyed by the family's Control class."""


def optimisation(family: type[Control]) -> FamilySpec:
    """The description of ``family`` (InputError if it is not registered)."""
    return spec(family)


def control_times(control: Control) -> tuple[tuple[str, ...], np.ndarray]:
    """The times (s) of ``control`` by name (six switch times, twelve off/on times)."""
    return optimisation(type(control)).times(control)


def with_times(control: Control, times: Sequence[float]) -> Control:
    """``control`` with other times (the order of :func:`control_times`)."""
    return optimisation(type(control)).with_times(control, np.asarray(times, dtype=float))
