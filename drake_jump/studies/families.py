"""What a study needs of each stimulation family to optimise one of its controls.

A study file names a family (``control: {optimise: {family: countermovement, ...}}``);
:func:`drake_jump.control.registry.family` turns the name into the family's
:class:`~drake_jump.control.base.Control` class, and :data:`OPTIMISATION` gives, keyed
by that class, what the runner needs besides the family's own interface:

- the family's decision-variable class, whose ``create`` keyword arguments are the
  options of the study file's ``optimise`` mapping (``ramp_rate`` of the switch-time
  family; ``drop_rate``, ``rise_rate``, ``minimum_stimulation``, bounds ... of the
  countermovement family);
- which option a ``ramp-rate:R`` manipulation sets (the switch-time family's
  ``ramp_rate``; none for a family without it);
- how to start an optimisation from another condition's optimal control (the options
  that make the initial values those of that control), and from which families;
- the control's times by name and the same control with other times (the sensitivity
  table moves one time at a time).

Adding a family to the studies means adding one entry here.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.control.base import Control, DecisionVariables
from drake_jump.control.countermovement import CountermovementControl, CountermovementVariables
from drake_jump.control.free import FreeStimulationControl, FreeStimulationVariables
from drake_jump.control.switch_time import SwitchTimeControl, SwitchTimeVariables
from drake_jump.util.checks import MUSCLES
from drake_jump.util.errors import InputError


@dataclass(frozen=True)
class FamilyOptimisation:
    """How a study optimises controls of one family (module docstring)."""

    variables: type[DecisionVariables]
    """The family's decision variables; ``variables.create(**options)`` builds them."""
    rate_option: str | None
    """The option of ``variables.create`` that a ``ramp-rate:R`` manipulation sets
    (None: such a manipulation does not apply to the family)."""
    starts_from: tuple[type[Control], ...] | None
    """Families whose controls :attr:`warm_start` can start from (None: any family)."""
    warm_start: Callable[[Mapping[str, Any], Control], dict[str, Any]]
    """``(options, control) -> options`` whose initial values are those of ``control``."""
    times: Callable[[Control], tuple[tuple[str, ...], np.ndarray]]
    """The control's times (s) and their names."""
    with_times: Callable[[Control, np.ndarray], Control]
    """The control with other times (in the order of :attr:`times`)."""

    @property
    def option_names(self) -> tuple[str, ...]:
        """The keyword arguments of ``variables.create``."""
        return tuple(inspect.signature(self.variables.create).parameters)

    def create(self, options: Mapping[str, Any], where: str) -> DecisionVariables:
        """The variables of ``options``; InputError naming ``where`` for an unknown
        option or a bad value."""
        allowed = self.option_names
        for key in options:
            if key not in allowed:
                raise InputError(
                    f"{where}: unknown option {key!r} of the {self.variables.family.family} "
                    f"family (allowed: {', '.join(allowed)})"
                )
        try:
            return self.variables.create(**options)
        except InputError as err:
            raise InputError(f"{where}: {err}") from None
        except (TypeError, ValueError) as err:
            raise InputError(f"{where}: {err}") from None

    def accepts_start(self, family: type[Control]) -> bool:
        """Whether an optimisation of this family can start from a control of ``family``."""
        return self.starts_from is None or issubclass(family, self.starts_from)


# ----------------------------------------------------------------------------- switch time


def _switch_time_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
    """Initial switch times: ``control``'s switch-on times relative to the first, within
    the bounds of the variables of ``options`` (any family has switch-on times)."""
    probe = SwitchTimeVariables.create(**options)
    lower = dict(zip(probe.names, probe.lower, strict=True))
    upper = dict(zip(probe.names, probe.upper, strict=True))
    low, high = float(min(lower.values())), float(max(upper.values()))
    on = np.asarray(control.switch_on_times, dtype=float)
    relative = on - on.min()
    start = [
        float(np.clip(t, lower.get(m, low), upper.get(m, high)))
        for m, t in zip(MUSCLES, relative, strict=True)
    ]
    return {**options, "initial_switch_times": start}


def _switch_time_times(control: SwitchTimeControl) -> tuple[tuple[str, ...], np.ndarray]:
    return MUSCLES, np.asarray(control.switch_times, dtype=float)


def _switch_time_with(control: SwitchTimeControl, times: np.ndarray) -> SwitchTimeControl:
    return SwitchTimeControl.create(times, control.ramp_rate)


# ----------------------------------------------------------------------------- countermovement

_CM_NAMES: tuple[str, ...] = tuple(f"{m}.{k}" for k in ("off", "on") for m in MUSCLES)


def _countermovement_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
    """Initial switch-off and switch-on times: those of ``control`` (a countermovement
    control), within the bounds of the variables of ``options``."""
    probe = CountermovementVariables.create(**options)
    x = np.clip(probe.decision_vector(control), probe.lower, probe.upper)
    times = probe.switch_times(x)
    n = len(MUSCLES)
    return {**options, "initial_off_s": list(times[:n]), "initial_on_s": list(times[n:])}


def _countermovement_times(control: CountermovementControl) -> tuple[tuple[str, ...], np.ndarray]:
    return _CM_NAMES, control.vector()


def _countermovement_with(
    control: CountermovementControl, times: np.ndarray
) -> CountermovementControl:
    return CountermovementControl.from_vector(
        times,
        drop_rate=control.drop_rate,
        rise_rate=control.rise_rate_per_s,
        minimum_stimulation=control.minimum_stimulation,
    )


# ----------------------------------------------------------------------------- free


def _free_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
    """Start at ``control``: a one-switch optimum (every level 1, its ramp rate the rate
    limit unless ``max_rate`` is given) or a free control (its levels, its nodes unless
    ``nodes`` or ``node_times`` are given)."""
    out = dict(options)
    on = np.asarray(control.switch_on_times, dtype=float)
    out["initial_switch_times"] = list(on - on.min())
    out.setdefault("max_rate", control.rise_rate)
    if isinstance(control, FreeStimulationControl):
        if "nodes" not in out and "node_times" not in out:
            out["node_times"] = list(control.node_times)
        nodes = len(out["node_times"]) if out.get("node_times") is not None else out.get("nodes")
        if nodes == control.nodes:
            out["initial_levels"] = [list(row) for row in control.levels]
    return out


def _free_times(control: FreeStimulationControl) -> tuple[tuple[str, ...], np.ndarray]:
    return MUSCLES, np.asarray(control.switch_times, dtype=float)


def _free_with(control: FreeStimulationControl, times: np.ndarray) -> FreeStimulationControl:
    return FreeStimulationControl.create(
        times, control.levels, control.node_times, control.max_rate
    )


OPTIMISATION: dict[type[Control], FamilyOptimisation] = {
    SwitchTimeControl: FamilyOptimisation(
        variables=SwitchTimeVariables,
        rate_option="ramp_rate",
        starts_from=None,
        warm_start=_switch_time_start,
        times=_switch_time_times,
        with_times=_switch_time_with,
    ),
    CountermovementControl: FamilyOptimisation(
        variables=CountermovementVariables,
        rate_option=None,
        starts_from=(CountermovementControl,),
        warm_start=_countermovement_start,
        times=_countermovement_times,
        with_times=_countermovement_with,
    ),
    FreeStimulationControl: FamilyOptimisation(
        variables=FreeStimulationVariables,
        rate_option="max_rate",
        starts_from=(SwitchTimeControl, FreeStimulationControl),
        warm_start=_free_start,
        times=_free_times,
        with_times=_free_with,
    ),
}
"""What a study needs of each family, keyed by the family's Control class."""


def optimisation(family: type[Control]) -> FamilyOptimisation:
    """The entry of ``family`` in :data:`OPTIMISATION` (InputError if it has none)."""
    try:
        return OPTIMISATION[family]
    except KeyError:
        raise InputError(
            f"the {family.family} family cannot be optimised in a study (families: "
            f"{', '.join(f.family for f in OPTIMISATION)})"
        ) from None


def control_times(control: Control) -> tuple[tuple[str, ...], np.ndarray]:
    """The times (s) of ``control`` by name (six switch times, twelve off/on times)."""
    return optimisation(type(control)).times(control)


def with_times(control: Control, times: Sequence[float]) -> Control:
    """``control`` with other times (the order of :func:`control_times`)."""
    return optimisation(type(control)).with_times(control, np.asarray(times, dtype=float))
