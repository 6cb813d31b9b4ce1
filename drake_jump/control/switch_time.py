"""Squat jumps: one switch per MTC, from its equilibrium level STIM0 to maximal.

STIM(t) = STIM0 up to the MTC's switch time, then 1 at once (``ramp_rate`` = inf) or
``min(1, STIM0 + ramp_rate (t - t_switch))`` (docs/model.md section 3; Bobbert 2009).
Its decision variables (:class:`SwitchTimeVariables`) fix one MTC, the *reference*, and
free the other five: from a static start only the differences of the switch times
matter (docs/model.md section 4).

>>> control = SwitchTimeControl.create([0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
>>> control.stimulation(0.1, stim0=[0.06] * 6)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from drake_jump.control.base import (
    N_MUSCLES,
    Control,
    DecisionVariables,
    StimulationKernel,
    Variable,
)
from drake_jump.control.spec import (
    OPTIMIZE,
    RATE,
    SIMULATE,
    TIMES,
    FamilySpec,
    Option,
    common_options,
    reference_muscle_option,
    switch_bound_options,
)
from drake_jump.model.physics import jit
from drake_jump.util.checks import MUSCLES, by_muscle, number, rate, rate_to_json
from drake_jump.util.errors import InputError

RUN_A_SWITCH_TIMES: tuple[float, ...] = (0.111, 0.109, 0.098, 0.101, 0.096, 0.088)
"""s, SOL..HAM: the switch times of the published run A (Bobbert 2009)."""
DEFAULT_REFERENCE_MUSCLE = "HAM"
"""The MTC whose switch time is fixed: the first to switch in the published run A."""
DEFAULT_LOWER_S = 0.0
"""s: default lower bound of every free switch time (a switch before t = 0 is meaningless)."""
DEFAULT_UPPER_S = 0.5
"""s: default upper bound: 0.41 s after the reference switch, longer than a whole push-off
(about 0.26 s from the first switch), so no sensible switch is excluded."""
DEFAULT_SCALE_S = 0.02
"""s: default scale of each switch time: CMA-ES's initial standard deviation (with
``sigma0 = 1``), and the unit of NLopt's scaled variables."""

# The kernel's parameter vector: STIM0 (6), switch times (6), ramp rate (1).
P_STIM0, P_SWITCH, P_RATE = 0, N_MUSCLES, 2 * N_MUSCLES
N_PARAMETERS = 2 * N_MUSCLES + 1


@jit
def stimulation_kernel(t, p, phase, out):
    """STIM(t) per MTC: STIM0 up to the switch time, then 1 at once or at the ramp rate.
    An MTC with ``phase[i]`` set is past its switch whatever ``t`` (a step that starts at
    the switch sees the new level in every stage)."""
    ramp_rate = p[P_RATE]
    for i in range(N_MUSCLES):
        stim0 = p[P_STIM0 + i]
        t_switch = p[P_SWITCH + i]
        if not (phase[i] > 0.5 or t > t_switch):
            out[i] = stim0
        elif math.isinf(ramp_rate):
            out[i] = 1.0
        else:
            out[i] = min(1.0, stim0 + ramp_rate * max(0.0, t - t_switch))


@jit
def segment_kernel(t, p, phase):
    """The MTCs whose switch time has come by ``t`` (phase 1) for the segment from ``t``."""
    for i in range(N_MUSCLES):
        phase[i] = 1.0 if p[P_SWITCH + i] <= t else 0.0


@dataclass(frozen=True)
class SwitchTimeControl(Control):
    """Six switch times (s, SOL..HAM) and the rate of the rise (1/s; inf: instant)."""

    family: ClassVar[str] = "switch_time"
    kernel: ClassVar[StimulationKernel] = StimulationKernel(
        stimulation_kernel, segment_kernel, N_PARAMETERS
    )

    switch_times: tuple[float, ...]
    ramp_rate: float = math.inf

    @classmethod
    def create(
        cls, switch_times: Sequence[float] | Mapping[str, float], ramp_rate: float = math.inf
    ) -> SwitchTimeControl:
        """A checked control (one-line InputError for a bad value)."""
        ts = by_muscle(switch_times, "switch time", low=0.0)
        return cls(tuple(float(v) for v in ts), rate(ramp_rate))

    def parameters(self, stim0: Sequence[float]) -> np.ndarray:
        p = np.empty(N_PARAMETERS)
        p[P_STIM0 : P_STIM0 + N_MUSCLES] = stim0
        p[P_SWITCH : P_SWITCH + N_MUSCLES] = self.switch_times
        p[P_RATE] = self.ramp_rate
        return p

    def breakpoints(self, stim0: Sequence[float]) -> np.ndarray:
        """The switch times and, for a ramp, the times each MTC reaches maximal STIM."""
        ts = np.asarray(self.switch_times, dtype=float)
        breaks = list(ts)
        if math.isfinite(self.ramp_rate):
            breaks += list(ts + (1.0 - np.asarray(stim0, dtype=float)) / self.ramp_rate)
        return np.unique(np.array(breaks, dtype=float))

    @property
    def switch_on_times(self) -> np.ndarray:
        return np.asarray(self.switch_times, dtype=float)

    @property
    def rise_rate(self) -> float:
        return self.ramp_rate

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "switch_times_s": dict(zip(MUSCLES, self.switch_times, strict=True)),
            "ramp_rate_per_s": rate_to_json(self.ramp_rate),
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "control") -> SwitchTimeControl:
        keys = {"family", "switch_times_s", "ramp_rate_per_s"}
        if not isinstance(data, Mapping) or set(data) - {"family"} != keys - {"family"}:
            raise InputError(f"{where}: expected a mapping with the keys {', '.join(sorted(keys))}")
        try:
            return cls.create(data["switch_times_s"], data["ramp_rate_per_s"])
        except InputError as err:
            raise InputError(f"{where}: {err}") from None


@dataclass(frozen=True)
class SwitchTimeVariables(DecisionVariables):
    """The decision variables of the switch-time problem.

    ``reference_muscle`` is fixed at ``reference_time_s``; ``free`` holds the other five
    MTCs in SOL..HAM order. A decision vector ``x`` is the five free switch times (s).
    """

    reference_muscle: str
    reference_time_s: float
    """s, >= 0: the fixed switch time of the reference MTC."""
    free: tuple[Variable, ...]
    first_switch_at_zero: bool = True
    """Simulate every candidate with its first switch at t = 0 (all six shifted by the
    same amount). The equilibrium start is static only to the residue of the posture's
    four-decimal angles: a pause of 0.1 s before the first switch lowers the apex by
    about 0.06 mm, so without the shift the optimum would depend on the reference time.
    False simulates the switch times as they are (for a start that is not static)."""
    ramp_rate: float = math.inf
    """1/s: dSTIM/dt of every candidate's rise (inf: bang-bang)."""

    family: ClassVar[type[Control]] = SwitchTimeControl

    def __post_init__(self) -> None:
        if self.reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {self.reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        where = f"switch time of the reference {self.reference_muscle}"
        if number(self.reference_time_s, where) < 0:
            raise InputError(f"{where}: must be >= 0 s, got {self.reference_time_s}")
        expected = tuple(m for m in MUSCLES if m != self.reference_muscle)
        if tuple(v.name for v in self.free) != expected:
            raise InputError(f"free variables: expected {expected} in this order")
        object.__setattr__(self, "ramp_rate", rate(self.ramp_rate))

    @classmethod
    def create(
        cls,
        initial_switch_times: Sequence[float] | Mapping[str, float] = RUN_A_SWITCH_TIMES,
        reference_muscle: str = DEFAULT_REFERENCE_MUSCLE,
        lower_s: float = DEFAULT_LOWER_S,
        upper_s: float = DEFAULT_UPPER_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float | Mapping[str, float] = DEFAULT_SCALE_S,
        first_switch_at_zero: bool = True,
        ramp_rate: float = math.inf,
    ) -> SwitchTimeVariables:
        """Variables from six initial switch times (SOL..HAM, s, or a mapping by muscle);
        the reference MTC is fixed at its initial time. ``lower_s``/``upper_s`` bound every
        free switch time, ``bounds`` overrides them per muscle (``{"GAS": (0.05, 0.3)}``)."""
        if reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        initial = dict(
            zip(MUSCLES, by_muscle(initial_switch_times, "initial switch time"), strict=True)
        )
        scales = dict(zip(MUSCLES, by_muscle(scale_s, "scale", scalar=True), strict=True))
        bounds = dict(bounds or {})
        for name in bounds:
            if name not in MUSCLES:
                raise InputError(f"bounds: unknown muscle {name!r}")
        if reference_muscle in bounds:
            raise InputError(f"bounds: {reference_muscle} is the fixed reference muscle")
        free = []
        for name in MUSCLES:
            if name == reference_muscle:
                continue
            lo, hi = bounds.get(name, (lower_s, upper_s))
            free.append(Variable(name, initial[name], scales[name], lo, hi))
        return cls(
            reference_muscle,
            float(initial[reference_muscle]),
            tuple(free),
            bool(first_switch_at_zero),
            ramp_rate,
        )

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.free

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """All six switch times (SOL..HAM, s) from a decision vector ``x`` (5, s)."""
        values = dict(zip(self.names, self.check_vector(x), strict=True))
        values[self.reference_muscle] = self.reference_time_s
        return np.array([values[m] for m in MUSCLES])

    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The six switch times (s) a candidate ``x`` is simulated with: :meth:`switch_times`,
        shifted so the first is at t = 0 when :attr:`first_switch_at_zero`."""
        ts = self.switch_times(x)
        return ts - ts.min() if self.first_switch_at_zero else ts

    def control(self, x: Sequence[float]) -> SwitchTimeControl:
        return SwitchTimeControl(
            tuple(float(v) for v in self.simulated_switch_times(x)), self.ramp_rate
        )

    def decision_vector(self, control: Control | Sequence[float]) -> np.ndarray:
        """The five free switch times (s) of a control (or of six switch times SOL..HAM)."""
        ts = control.switch_times if isinstance(control, SwitchTimeControl) else control
        by_name = dict(zip(MUSCLES, np.asarray(ts, float), strict=True))
        return np.array([by_name[m] for m in self.names])

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": SwitchTimeControl.family,
            "reference_muscle": self.reference_muscle,
            "reference_time_s": self.reference_time_s,
            "first_switch_at_zero": self.first_switch_at_zero,
            "ramp_rate_per_s": rate_to_json(self.ramp_rate),
            "free": {v.name: v.to_dict() for v in self.free},
        }


# ----------------------------------------------------------------------------- description


def _warm_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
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


def _times(control: SwitchTimeControl) -> tuple[tuple[str, ...], np.ndarray]:
    return MUSCLES, np.asarray(control.switch_times, dtype=float)


def _with_times(control: SwitchTimeControl, times: np.ndarray) -> SwitchTimeControl:
    return SwitchTimeControl.create(times, control.ramp_rate)


def _describe(control: Mapping[str, Any]) -> list[str]:
    ramp = float(control["ramp_rate_per_s"])
    return [] if math.isinf(ramp) else [f"ramp rate           {ramp:g} 1/s"]


SPEC = FamilySpec(
    control=SwitchTimeControl,
    variables=SwitchTimeVariables,
    options=(
        Option(
            "switch_times",
            TIMES,
            list(RUN_A_SWITCH_TIMES),
            "switch time of each MTC",
            "s",
            commands=(SIMULATE,),
            default_text="those of the published run A",
        ),
        Option(
            "initial_switch_times",
            TIMES,
            list(RUN_A_SWITCH_TIMES),
            "starting switch times; the reference MTC stays at its value here",
            "s",
            commands=(OPTIMIZE,),
            default_text="those of the published run A",
        ),
        reference_muscle_option(DEFAULT_REFERENCE_MUSCLE),
        *switch_bound_options(DEFAULT_LOWER_S, DEFAULT_UPPER_S),
        *common_options(DEFAULT_SCALE_S),
        Option(
            "ramp_rate",
            RATE,
            math.inf,
            "STIM rise rate after the switch",
            "1/s",
            default_text="inf: instant",
        ),
    ),  # fmt: skip
    ramp_option="ramp_rate",
    warm_start=_warm_start,
    times=_times,
    with_times=_with_times,
    describe=_describe,
    bounds_name="MUSCLE",
    bounds_example="GAS=0.05:0.3",
)
"""The switch-time family's description (:mod:`drake_jump.control.spec`)."""
