"""Countermovement jumps: from upright standing, a switch-off and a switch-on per MTC.

A countermovement jump (CMJ) starts at rest in an upright standing posture (the heel
contact of :class:`~drake_jump.model.params.HeelContactParameters` carries part of the
weight), in static equilibrium with STIM at its standing levels STIM0. Each MTC is then
switched *off* (its STIM drops to a minimum level), the body sinks, and later switched
*on* (its STIM rises to maximal); both changes are instant or ramps at a rate dSTIM/dt
(Bobbert & Casius 2005, MSSE 37:440-446).

The decision variables (:class:`CountermovementVariables`) are each MTC's switch-off
time and its *on-delay* (switch-on minus switch-off, >= 0), so that "a switch-on never
precedes its switch-off" is a bound every optimiser back end keeps.

>>> control = CountermovementControl.create(off_times=[0.0] * 6, on_times=[0.25] * 6)
>>> result = drake_jump.simulate(load_model("revised").with_heel_contact(), control)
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
from drake_jump.model.physics import jit
from drake_jump.util.checks import MUSCLES, by_muscle, number, rate, rate_to_json
from drake_jump.util.errors import InputError

N = N_MUSCLES
STANDING_POSTURE = "standing"
"""Name of the upright standing posture of the shipped parameter sets."""
DEFAULT_MINIMUM_STIMULATION = 0.0
"""STIM after a switch-off (Bobbert & Casius 2005 switch STIM "off")."""
COUNTERMOVEMENT_MAX_TIME = 2.0
"""s: a countermovement jump sinks before it pushes off (take-off ~0.4-0.9 s after the
first switch-off); one that has not left the floor by then never will."""
NO_TAKEOFF_PENALTY_M = 1.0
"""m: what an optimiser subtracts from the CM height at the time limit of a jump that
never left the floor, so that standing still (CM ~1.03 m) never beats a jump that does
(a squat jump needs no such thing: its start is low)."""

PHASE_HOLD, PHASE_DROP, PHASE_RISE = 0.0, 1.0, 2.0
"""Phases of an MTC: at STIM0, switched off, switched on."""

# The kernel's parameter vector: STIM0, minimum STIM, off times, on times (6 each), rates.
P_STIM0, P_MIN, P_OFF, P_ON = 0, N, 2 * N, 3 * N
P_DROP, P_RISE = 4 * N, 4 * N + 1
N_PARAMETERS = 4 * N + 2


@jit
def move_toward(level: float, target: float, step: float) -> float:
    """``level`` moved by ``step`` (>= 0) towards ``target``, not beyond it."""
    if level > target:
        return max(target, level - step)
    return min(target, level + step)


@jit
def stimulation_kernel(t, p, phase, out):
    """STIM(t) per MTC of a countermovement jump.

    From the standing level STIM0 each MTC is switched off at its off time: its STIM
    goes to the minimum level at once (drop rate inf) or at the drop rate (1/s), and
    switched on at its on time (>= its off time): from the level it has reached then,
    it rises to 1 at once or at the rise rate. ``phase[i]`` (PHASE_HOLD, PHASE_DROP,
    PHASE_RISE) forces an MTC at least into that phase whatever ``t``. An instant drop
    at on time == off time still drops first, so the level at the switch-on is
    continuous in the switch times (it is the minimum level)."""
    drop_rate = p[P_DROP]
    rise_rate = p[P_RISE]
    for i in range(N):
        stim0 = p[P_STIM0 + i]
        stim_min = p[P_MIN + i]
        off = p[P_OFF + i]
        on = p[P_ON + i]
        ph = phase[i]
        if t > on:
            ph = max(ph, PHASE_RISE)
        elif t > off:
            ph = max(ph, PHASE_DROP)
        if ph < PHASE_DROP - 0.5:
            out[i] = stim0
            continue
        if ph < PHASE_RISE - 0.5:
            elapsed = max(0.0, t - off)
        else:
            elapsed = max(0.0, on - off)
        if math.isinf(drop_rate):
            level = stim_min
        else:
            level = move_toward(stim0, stim_min, drop_rate * elapsed)
        if ph < PHASE_RISE - 0.5:
            out[i] = level
        elif math.isinf(rise_rate):
            out[i] = 1.0
        else:
            out[i] = min(1.0, level + rise_rate * max(0.0, t - on))


@jit
def segment_kernel(t, p, phase):
    """Each MTC's phase (hold, drop, rise) for the smooth segment that starts at ``t``."""
    for i in range(N):
        if p[P_ON + i] <= t:
            phase[i] = PHASE_RISE
        elif p[P_OFF + i] <= t:
            phase[i] = PHASE_DROP
        else:
            phase[i] = PHASE_HOLD


@dataclass(frozen=True)
class CountermovementControl(Control):
    """The stimulation of a countermovement jump: two times per MTC and the rates.

    Build it with :meth:`create`, which checks every value (one-line InputError).
    """

    family: ClassVar[str] = "countermovement"
    kernel: ClassVar[StimulationKernel] = StimulationKernel(
        stimulation_kernel, segment_kernel, N_PARAMETERS
    )
    default_posture: ClassVar[str | None] = STANDING_POSTURE
    heel_contact: ClassVar[bool] = True
    max_time_s: ClassVar[float] = COUNTERMOVEMENT_MAX_TIME
    no_takeoff_penalty_m: ClassVar[float] = NO_TAKEOFF_PENALTY_M

    off_times: tuple[float, ...]
    """s, >= 0, per MTC (SOL..HAM): the switch-off, from STIM0 down to the minimum level."""
    on_times: tuple[float, ...]
    """s, >= the MTC's off time: the switch-on, up to maximal stimulation."""
    drop_rate: float = math.inf
    """dSTIM/dt after the switch-off, 1/s (> 0; inf: instant)."""
    rise_rate_per_s: float = math.inf
    """dSTIM/dt after the switch-on, 1/s (> 0; inf: instant)."""
    minimum_stimulation: tuple[float, ...] = (DEFAULT_MINIMUM_STIMULATION,) * N
    """STIM level a switch-off goes to, per MTC, in [0, 1]."""

    @classmethod
    def create(
        cls,
        off_times: Sequence[float] | Mapping[str, float],
        on_times: Sequence[float] | Mapping[str, float],
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
    ) -> CountermovementControl:
        """A checked control; ``rise_rate`` defaults to ``drop_rate`` (one dSTIM/dt).

        Raises InputError for a malformed value and for a switch-on before the
        switch-off of the same MTC."""
        off = by_muscle(off_times, "switch-off time", low=0.0)
        on = by_muscle(on_times, "switch-on time", low=0.0)
        for i, name in enumerate(MUSCLES):
            if on[i] < off[i]:
                raise InputError(
                    f"inconsistent times of {name}: switch-on at {on[i]:g} s is before its "
                    f"switch-off at {off[i]:g} s"
                )
        drop = rate(drop_rate)
        rise = drop if rise_rate is None else rate(rise_rate)
        low = by_muscle(minimum_stimulation, "minimum stimulation", scalar=True, low=0, high=1)
        return cls(
            off_times=tuple(float(v) for v in off),
            on_times=tuple(float(v) for v in on),
            drop_rate=drop,
            rise_rate_per_s=rise,
            minimum_stimulation=tuple(float(v) for v in low),
        )

    @classmethod
    def from_vector(cls, times: Sequence[float], **options: Any) -> CountermovementControl:
        """From twelve times: the six switch-off times, then the six switch-on times (s)."""
        t = np.asarray(times, dtype=float).ravel()
        if t.size != 2 * N:
            raise InputError(f"countermovement times: expected 12 values, got {t.size}")
        return cls.create(t[:N], t[N:], **options)

    def vector(self) -> np.ndarray:
        """The twelve times: off (SOL..HAM) then on (SOL..HAM), s."""
        return np.concatenate([self.off_times, self.on_times])

    @property
    def switch_on_times(self) -> np.ndarray:
        return np.asarray(self.on_times, dtype=float)

    @property
    def rise_rate(self) -> float:
        return self.rise_rate_per_s

    def parameters(self, stim0: Sequence[float]) -> np.ndarray:
        p = np.empty(N_PARAMETERS)
        p[P_STIM0 : P_STIM0 + N] = stim0
        p[P_MIN : P_MIN + N] = self.minimum_stimulation
        p[P_OFF : P_OFF + N] = self.off_times
        p[P_ON : P_ON + N] = self.on_times
        p[P_DROP] = self.drop_rate
        p[P_RISE] = self.rise_rate_per_s
        return p

    def breakpoints(self, stim0: Sequence[float]) -> np.ndarray:
        """Sorted times at which STIM is not smooth, s: the switches and the ends of
        ramps (where a ramp reaches its level before the next switch)."""
        out = list(self.off_times) + list(self.on_times)
        s0, low = np.asarray(stim0, float), np.asarray(self.minimum_stimulation)
        for i in range(N):
            off, on = self.off_times[i], self.on_times[i]
            if math.isfinite(self.drop_rate):
                reached = off + abs(s0[i] - low[i]) / self.drop_rate
                if reached < on:
                    out.append(reached)
            if math.isfinite(self.rise_rate_per_s):
                if math.isinf(self.drop_rate):
                    level = low[i]
                else:
                    level = move_toward(s0[i], low[i], self.drop_rate * (on - off))
                out.append(on + (1.0 - level) / self.rise_rate_per_s)
        return np.unique(np.array(out, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "off_times_s": dict(zip(MUSCLES, self.off_times, strict=True)),
            "on_times_s": dict(zip(MUSCLES, self.on_times, strict=True)),
            "drop_rate_per_s": rate_to_json(self.drop_rate),
            "rise_rate_per_s": rate_to_json(self.rise_rate_per_s),
            "minimum_stimulation": dict(zip(MUSCLES, self.minimum_stimulation, strict=True)),
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "control") -> CountermovementControl:
        """The control of a mapping in the format of :meth:`to_dict` (a result file's
        ``control``); InputError naming ``where`` if it is not one."""
        keys = (
            "off_times_s",
            "on_times_s",
            "drop_rate_per_s",
            "rise_rate_per_s",
            "minimum_stimulation",
        )
        if not isinstance(data, Mapping) or set(data) - {"family"} != set(keys):
            raise InputError(f"{where}: expected a mapping with the keys {', '.join(keys)}")
        try:
            return cls.create(
                data["off_times_s"],
                data["on_times_s"],
                drop_rate=data["drop_rate_per_s"],
                rise_rate=data["rise_rate_per_s"],
                minimum_stimulation=data["minimum_stimulation"],
            )
        except InputError as err:
            raise InputError(f"{where}: {err}") from None


# ----------------------------------------------------------------------------- variables

OFF, ON_DELAY = "off", "on_delay"
"""The two kinds of variable per MTC: ``SOL.off`` (switch-off time, s) and
``SOL.on_delay`` (switch-on minus switch-off, s)."""
DEFAULT_INITIAL_OFF_S = 0.0
"""s: every MTC switched off at the start (Bobbert & Casius 2005: the model relaxes)."""
DEFAULT_INITIAL_ON_DELAY_S = (0.26, 0.26, 0.25, 0.26, 0.23, 0.23)
"""s, SOL..HAM: initial on-delays; a plain countermovement jump (hip extensors first) that
sinks about 0.15 m and takes off; our choice, from trial runs."""
DEFAULT_OFF_BOUNDS_S = (0.0, 0.3)
"""s: bounds of every switch-off time (only their differences matter)."""
DEFAULT_ON_DELAY_BOUNDS_S = (0.0, 0.6)
"""s: bounds of every on-delay: from no drop at all to a long relaxation."""
DEFAULT_SCALE_S = 0.03
"""s: default scale of every variable (CMA-ES's initial standard deviation with sigma0 1)."""
DEFAULT_DEPTH_LIMIT = "squat"
"""The CM may not go below its height in the set's squat posture (0.736 m in the revised
set; "grid point 22", the deepest start of the published squat jumps). Our choice:
without a limit the optimum folds the model far beyond the postures it was built for,
to a hip angle of 5 deg, and stores its fall in the parallel elastic elements (20 kN in
VAS and HAM), which docs/model.md 2.2 has only to prevent overextension."""


def _bounds(value: Any, what: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputError(f"{what}: expected (lower, upper) in s, got {value!r}")
    return number(value[0], f"{what} (lower)"), number(value[1], f"{what} (upper)")


@dataclass(frozen=True)
class CountermovementVariables(DecisionVariables):
    """The twelve decision variables: a switch-off time and an on-delay per MTC.

    A decision vector ``x`` is the six off times then the six on-delays (s), in the
    order of :attr:`names`. The rates and minimum levels of every candidate are fixed.
    """

    time_variables: tuple[Variable, ...]
    first_switch_at_zero: bool = True
    """Simulate each candidate with its first switch-off at t = 0 (all twelve times
    shifted alike; the standing start is static, so only the shift's cost in simulated
    standing time changes)."""
    drop_rate: float = math.inf
    """dSTIM/dt after the switch-off, 1/s (inf: instant)."""
    rise_rate: float = math.inf
    """dSTIM/dt after the switch-on, 1/s (inf: instant)."""
    minimum_stimulation: tuple[float, ...] = (DEFAULT_MINIMUM_STIMULATION,) * N
    """STIM a switch-off goes to, per MTC."""

    family: ClassVar[type[Control]] = CountermovementControl
    default_minimum_cm_height: ClassVar[str | None] = DEFAULT_DEPTH_LIMIT

    def __post_init__(self) -> None:
        expected = tuple(f"{m}.{k}" for k in (OFF, ON_DELAY) for m in MUSCLES)
        if tuple(v.name for v in self.time_variables) != expected:
            raise InputError(f"countermovement variables: expected {expected} in this order")

    @classmethod
    def create(
        cls,
        initial_off_s: float | Sequence[float] | Mapping[str, float] = DEFAULT_INITIAL_OFF_S,
        initial_on_delay_s: float | Sequence[float] | Mapping[str, float] = (
            DEFAULT_INITIAL_ON_DELAY_S
        ),
        off_bounds_s: tuple[float, float] = DEFAULT_OFF_BOUNDS_S,
        on_delay_bounds_s: tuple[float, float] = DEFAULT_ON_DELAY_BOUNDS_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float | Mapping[str, float] = DEFAULT_SCALE_S,
        first_switch_at_zero: bool = True,
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
    ) -> CountermovementVariables:
        """Variables from initial off times and on-delays (a number, six numbers SOL..HAM
        or a mapping by MTC; s). ``off_bounds_s``/``on_delay_bounds_s`` bound every off
        time / on-delay; ``bounds`` overrides single variables by name
        (``{"GAS.on_delay": (0.1, 0.4)}``); ``scale_s`` is one number or a mapping by
        variable name. ``rise_rate`` defaults to ``drop_rate``."""
        off = list(by_muscle(initial_off_s, "initial switch-off time", scalar=True))
        delay = list(by_muscle(initial_on_delay_s, "initial on-delay", scalar=True))
        default = {
            OFF: _bounds(off_bounds_s, "off bounds"),
            ON_DELAY: _bounds(on_delay_bounds_s, "on-delay bounds"),
        }
        names = [f"{m}.{k}" for k in (OFF, ON_DELAY) for m in MUSCLES]
        bounds = dict(bounds or {})
        for name in bounds:
            if name not in names:
                raise InputError(
                    f"bounds: unknown variable {name!r} (use e.g. 'SOL.off', 'HAM.on_delay')"
                )
        scales = dict(scale_s) if isinstance(scale_s, Mapping) else {}
        for name in scales:
            if name not in names:
                raise InputError(f"scales: unknown variable {name!r}")
        out = []
        for name, x0 in zip(names, off + delay, strict=True):
            kind = name.split(".")[1]
            lo, hi = _bounds(bounds[name], f"bounds of {name}") if name in bounds else default[kind]
            scale = scales.get(name, DEFAULT_SCALE_S) if isinstance(scale_s, Mapping) else scale_s
            out.append(Variable(name, float(x0), scale, lo, hi))
        drop = rate(drop_rate)
        rise = drop if rise_rate is None else rate(rise_rate)
        low = by_muscle(minimum_stimulation, "minimum stimulation", scalar=True, low=0, high=1)
        return cls(tuple(out), bool(first_switch_at_zero), drop, rise, tuple(map(float, low)))

    @classmethod
    def around(cls, control: CountermovementControl, **options: Any) -> CountermovementVariables:
        """Variables whose initial values, rates and minimum levels are those of ``control``."""
        off = np.asarray(control.off_times)
        options.setdefault("drop_rate", control.drop_rate)
        options.setdefault("rise_rate", control.rise_rate_per_s)
        options.setdefault("minimum_stimulation", control.minimum_stimulation)
        return cls.create(off, np.asarray(control.on_times) - off, **options)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.time_variables

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The twelve times (off SOL..HAM, then on SOL..HAM; s) of a decision vector."""
        x = self.check_vector(x)
        off = x[:N]
        return np.concatenate([off, off + np.maximum(x[N:], 0.0)])

    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The twelve times a candidate is simulated with: :meth:`switch_times`, shifted
        so that the first switch-off is at t = 0 when :attr:`first_switch_at_zero`."""
        times = self.switch_times(x)
        return times - times[:N].min() if self.first_switch_at_zero else times

    def control(self, x: Sequence[float]) -> CountermovementControl:
        times = self.simulated_switch_times(x)
        return CountermovementControl(
            off_times=tuple(float(v) for v in times[:N]),
            on_times=tuple(float(v) for v in times[N:]),
            drop_rate=self.drop_rate,
            rise_rate_per_s=self.rise_rate,
            minimum_stimulation=self.minimum_stimulation,
        )

    def decision_vector(self, control: Control | Sequence[float]) -> np.ndarray:
        """The decision vector (off times, on-delays; s) of a control or twelve times."""
        if isinstance(control, CountermovementControl):
            t = control.vector()
        else:
            t = np.asarray(control, dtype=float)
        return np.concatenate([t[:N], t[N:] - t[:N]])

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": CountermovementControl.family,
            "first_switch_at_zero": self.first_switch_at_zero,
            "drop_rate_per_s": rate_to_json(self.drop_rate),
            "rise_rate_per_s": rate_to_json(self.rise_rate),
            "minimum_stimulation": dict(zip(MUSCLES, self.minimum_stimulation, strict=True)),
            "variables": {v.name: v.to_dict() for v in self.time_variables},
        }
