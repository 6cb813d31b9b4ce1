"""Countermovement jumps: from upright standing, a switch-off and a switch-on per MTC.

A countermovement jump (CMJ) starts at rest in an upright standing posture (the heel
contact of :class:`~drake_jump.model.params.HeelContactParameters` carries part of the
weight), in static equilibrium with STIM at its standing levels STIM0. Each MTC is then
switched *off* (its STIM drops to a minimum level), the body sinks, and later switched
*on* (its STIM rises to maximal); both changes are instant or ramps at a rate dSTIM/dt
(Bobbert & Casius 2005, MSSE 37:440-446).

The decision variables (:class:`CountermovementVariables`) are the switch-off times of
the MTCs stimulated in standing (SOL's fixed, GAS's and GLU's free; the others switch
off with SOL) and the six switch-on times; a switch-on before its switch-off means no
drop, so every vector within the bounds is a valid control.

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
from drake_jump.control.spec import (
    INTERVAL,
    MUSCLE,
    MUSCLE_LIST,
    NUMBER,
    OPTIMIZE,
    RATE,
    SIMULATE,
    TIMES,
    FamilySpec,
    Option,
    common_options,
)
from drake_jump.model.physics import jit
from drake_jump.util.checks import MUSCLES, by_muscle, is_number, number, rate, rate_to_json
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

OFF, ON = "off", "on"
"""The two kinds of variable: ``SOL.off`` (a switch-off time) and ``SOL.on`` (a switch-on
time), both s on the variables' clock, on which the reference MTC switches off at
:data:`DEFAULT_REFERENCE_OFF_S`."""
DEFAULT_REFERENCE_MUSCLE = "SOL"
"""The MTC whose switch-off time is fixed: SOL, whose switch-off starts the fall. The
optimum lies at the end of a ridge on which GLU switches off ever earlier than SOL while
every switch-on moves later with it: with SOL as the reference that ridge is one
variable (``GLU.off``), with GLU (the MTC most stimulated in standing) a diagonal of
seven, which CMA-ES climbed by tenths of a millimetre per thousand jumps (the default
optimisation, ``drake-jump optimize --control countermovement``, stopped on its budget
of 5000 jumps at 1.44087 m; from this reference and start it converges after 2160 jumps
at 1.44098 m, README *Countermovement jumps*)."""
DEFAULT_REFERENCE_OFF_S = 0.3
"""s: the fixed switch-off time of the reference MTC, so that another MTC may switch off
up to 0.3 s before it with every variable >= 0 (at dSTIM/dt 2.5/s SOL switched off 0.19 s
before GLU in the optimum of twelve free times). Only differences matter: each candidate is
simulated with its first switch-off at t = 0."""
DEFAULT_FREE_OFF = ("GAS", "GLU")
"""MTCs besides the reference whose switch-off time is a variable: those stimulated in
standing. The others switch off with the reference: in the standing equilibrium of the
revised set VAS and RF have STIM0 = 0 and HAM 1e-8, so their switch-off changes nothing
and its time would be a variable the apex does not depend on (CMA-ES wanders along such
directions)."""
DEFAULT_INITIAL_OFF_S = (0.057621493, 0.355580219, 0.057621493, 0.057621493, 0.0, 0.057621493)
"""s, SOL..HAM: initial switch-off times (any clock: they are shifted so that the
reference's is at :data:`DEFAULT_REFERENCE_OFF_S`), with :data:`DEFAULT_INITIAL_ON_S` the
optimum of ``drake-jump study countermovement`` at dSTIM/dt inf (the best of three seeds,
apex 1.44097 m on the compiled engine; GLU switches off 58 ms before SOL). A plain start
(every MTC switched off at once, switched on 0.23-0.26 s later) reached only 1.398 m in
1200 jumps with scales like these, which suit refining an optimum more than finding one."""
DEFAULT_INITIAL_ON_S = (
    0.625894170,
    0.611447282,
    0.631007743,
    0.148159099,
    0.398787563,
    0.404424624,
)
"""s, SOL..HAM: initial switch-on times, on the clock of :data:`DEFAULT_INITIAL_OFF_S`."""
DEFAULT_OFF_BOUNDS_S = (0.0, 0.6)
"""s: bounds of every free switch-off time: within 0.3 s of the reference's."""
DEFAULT_ON_BOUNDS_S = (0.0, 1.2)
"""s: bounds of every switch-on time, up to 0.9 s after the reference's switch-off (a
switch-on before its MTC's switch-off means no drop: the MTC stays at STIM0 until its
switch-on)."""
DEFAULT_OFF_SCALE_S = 0.005
"""s: default scale of a switch-off time without its own in :data:`DEFAULT_SCALES_S`
(CMA-ES's initial standard deviation with sigma0 1)."""
DEFAULT_ON_SCALE_S = 0.01
"""s: default scale of a switch-on time without its own in :data:`DEFAULT_SCALES_S`."""
DEFAULT_SCALES_S: dict[str, float] = {
    "GAS.off": 0.01,
    "GLU.off": 0.01,
    "SOL.on": 0.007,
    "GAS.on": 0.01,
    "VAS.on": 0.001,
    "RF.on": 0.0005,
    "GLU.on": 0.0005,
    "HAM.on": 0.0015,
}
"""s: the scale of each default variable, matched to the apex's sensitivity to it: about
the change that costs 1 mm of objective (moving a time 2 ms earlier and later at an
optimum at dSTIM/dt inf, fitted as a parabola). The depth limit makes the objective steep
in the switch-ons of RF, VAS and GLU (0.5-1 ms), while SOL's and GAS's times hardly matter
(7-10 ms) and GLU's switch-off moves along the ridge of :data:`DEFAULT_REFERENCE_MUSCLE`
(10 ms). With one scale for every time (0.03 s) CMA-ES spent its first thousand jumps
learning such ratios; three seeds from the same start then differed by up to 1 mm after
1200 jumps (dSTIM/dt 10/s), with matched scales by hundredths of a millimetre."""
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
    """The decision variables of a countermovement jump: free switch-off times and the
    six switch-on times, on a clock on which the reference MTC switches off at
    :attr:`reference_off_s`.

    A decision vector ``x`` is the free switch-off times (``SOL.off``, ``GAS.off`` by
    default, SOL..HAM order) then the six switch-on times (``SOL.on`` .. ``HAM.on``), s,
    in the order of :attr:`names`. Every other MTC switches off with the reference. An
    MTC whose switch-on comes before its switch-off is simply never switched off
    (its off time becomes its on time), so every vector within the bounds is a valid
    control and the control is continuous in ``x``. The rates and minimum levels of every
    candidate are fixed.

    Why not on-delays or twelve times: with a switch-off time per MTC, those that are
    not stimulated in standing (VAS, RF, HAM) have a switch-off that does nothing, and
    with on-delays (switch-on minus switch-off) their on time hides in a sum of two
    variables; the twelve times also have a common shift that changes nothing. Both
    are directions CMA-ES wanders along; here the reference's fixed time removes the
    shift and the tied switch-offs remove the rest.
    """

    time_variables: tuple[Variable, ...]
    reference_muscle: str = DEFAULT_REFERENCE_MUSCLE
    reference_off_s: float = DEFAULT_REFERENCE_OFF_S
    """s, >= 0: the fixed switch-off time of the reference MTC."""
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
        if self.reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {self.reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        where = f"switch-off time of the reference {self.reference_muscle}"
        if number(self.reference_off_s, where) < 0:
            raise InputError(f"{where}: must be >= 0 s, got {self.reference_off_s}")
        names = [v.name for v in self.time_variables]
        off = [n for n in names if n.endswith("." + OFF)]
        expected_off = [f"{m}.{OFF}" for m in MUSCLES if f"{m}.{OFF}" in off]
        expected = expected_off + [f"{m}.{ON}" for m in MUSCLES]
        if names != expected or f"{self.reference_muscle}.{OFF}" in off:
            raise InputError(
                "countermovement variables: expected free switch-off times (SOL..HAM order, "
                f"not the reference {self.reference_muscle}) then {', '.join(expected[-N:])}"
            )

    @classmethod
    def create(
        cls,
        initial_off_s: float | Sequence[float] | Mapping[str, float] = DEFAULT_INITIAL_OFF_S,
        initial_on_s: float | Sequence[float] | Mapping[str, float] = DEFAULT_INITIAL_ON_S,
        reference_muscle: str = DEFAULT_REFERENCE_MUSCLE,
        free_off: Sequence[str] = DEFAULT_FREE_OFF,
        off_bounds_s: tuple[float, float] = DEFAULT_OFF_BOUNDS_S,
        on_bounds_s: tuple[float, float] = DEFAULT_ON_BOUNDS_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float | Mapping[str, float] | None = None,
        off_scale_s: float = DEFAULT_OFF_SCALE_S,
        on_scale_s: float = DEFAULT_ON_SCALE_S,
        first_switch_at_zero: bool = True,
        drop_rate: float = math.inf,
        rise_rate: float | None = None,
        minimum_stimulation: float | Sequence[float] = DEFAULT_MINIMUM_STIMULATION,
    ) -> CountermovementVariables:
        """Variables from initial switch-off and switch-on times (a number, six numbers
        SOL..HAM or a mapping by MTC; s, on any clock: they are shifted so that the
        reference MTC's switch-off is at :data:`DEFAULT_REFERENCE_OFF_S`). ``free_off``
        names the MTCs besides ``reference_muscle`` whose switch-off time is a variable
        (the others switch off with the reference). ``off_bounds_s``/``on_bounds_s``
        bound every free switch-off / switch-on time; ``bounds`` overrides single
        variables by name (``{"GAS.on": (0.3, 0.7)}``); ``scale_s`` gives the scales
        by name (a number: that of every variable; None: :data:`DEFAULT_SCALES_S`),
        ``off_scale_s``/``on_scale_s`` those of the variables it does not name. ``rise_rate``
        defaults to ``drop_rate``."""
        if reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        if isinstance(free_off, (str, bytes)):
            free_off = [free_off]
        for name in free_off:
            if name not in MUSCLES:
                raise InputError(f"free switch-off times: unknown muscle {name!r}")
        off = by_muscle(initial_off_s, "initial switch-off time", scalar=True)
        on = by_muscle(initial_on_s, "initial switch-on time", scalar=True)
        shift = DEFAULT_REFERENCE_OFF_S - off[MUSCLES.index(reference_muscle)]
        off, on = off + shift, on + shift
        default = {
            OFF: _bounds(off_bounds_s, "off bounds"),
            ON: _bounds(on_bounds_s, "on bounds"),
        }
        free = [m for m in MUSCLES if m in free_off and m != reference_muscle]
        names = [f"{m}.{OFF}" for m in free] + [f"{m}.{ON}" for m in MUSCLES]
        initial = [off[MUSCLES.index(m)] for m in free] + list(on)
        bounds = dict(bounds or {})
        for name in bounds:
            if name not in names:
                raise InputError(
                    f"bounds: unknown variable {name!r} (variables: {', '.join(names)})"
                )
        if is_number(scale_s):
            scale_s = dict.fromkeys(names, scale_s)
        scales = dict(scale_s or {})
        for name in scales:
            if name not in names:
                raise InputError(f"scales: unknown variable {name!r}")
        if scale_s is None:
            scales = {k: v for k, v in DEFAULT_SCALES_S.items() if k in names}
        kind_scale = {
            OFF: number(off_scale_s, "off scale"),
            ON: number(on_scale_s, "on scale"),
        }
        out = []
        for name, x0 in zip(names, initial, strict=True):
            kind = name.split(".")[1]
            lo, hi = _bounds(bounds[name], f"bounds of {name}") if name in bounds else default[kind]
            out.append(Variable(name, float(x0), scales.get(name, kind_scale[kind]), lo, hi))
        drop = rate(drop_rate)
        rise = drop if rise_rate is None else rate(rise_rate)
        low = by_muscle(minimum_stimulation, "minimum stimulation", scalar=True, low=0, high=1)
        return cls(
            tuple(out),
            reference_muscle,
            DEFAULT_REFERENCE_OFF_S,
            bool(first_switch_at_zero),
            drop,
            rise,
            tuple(map(float, low)),
        )

    @classmethod
    def around(cls, control: CountermovementControl, **options: Any) -> CountermovementVariables:
        """Variables whose initial values, rates and minimum levels are those of ``control``."""
        options.setdefault("drop_rate", control.drop_rate)
        options.setdefault("rise_rate", control.rise_rate_per_s)
        options.setdefault("minimum_stimulation", control.minimum_stimulation)
        return cls.create(np.asarray(control.off_times), np.asarray(control.on_times), **options)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.time_variables

    @property
    def free_off(self) -> tuple[str, ...]:
        """The MTCs whose switch-off time is a variable."""
        return tuple(v.name.split(".")[0] for v in self.time_variables if v.name.endswith(OFF))

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """The twelve times (off SOL..HAM, then on SOL..HAM; s, on the variables' clock)
        of a decision vector: the tied MTCs switch off with the reference, and an MTC
        switched on before its switch-off is switched off at its switch-on."""
        x = self.check_vector(x)
        free = self.free_off
        off = np.full(N, float(self.reference_off_s))
        for k, m in enumerate(free):
            off[MUSCLES.index(m)] = x[k]
        on = x[len(free) :]
        return np.concatenate([np.minimum(off, on), on])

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
        """The decision vector of a control or of twelve times (off then on, s): the times
        shifted so that the reference's switch-off is at :attr:`reference_off_s`, the free
        switch-off times, then the switch-on times. (A tied MTC's own switch-off time is
        not kept: the control of the vector switches it off with the reference.)"""
        if isinstance(control, CountermovementControl):
            t = control.vector()
        else:
            t = np.asarray(control, dtype=float)
        t = t + (self.reference_off_s - t[MUSCLES.index(self.reference_muscle)])
        off = [t[MUSCLES.index(m)] for m in self.free_off]
        return np.concatenate([off, t[N:]])

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": CountermovementControl.family,
            "reference_muscle": self.reference_muscle,
            "reference_off_s": self.reference_off_s,
            "first_switch_at_zero": self.first_switch_at_zero,
            "drop_rate_per_s": rate_to_json(self.drop_rate),
            "rise_rate_per_s": rate_to_json(self.rise_rate),
            "minimum_stimulation": dict(zip(MUSCLES, self.minimum_stimulation, strict=True)),
            "variables": {v.name: v.to_dict() for v in self.time_variables},
        }


# ----------------------------------------------------------------------------- description

_TIME_NAMES: tuple[str, ...] = tuple(f"{m}.{k}" for k in (OFF, ON) for m in MUSCLES)

PLAIN_ON_TIMES = (0.26, 0.26, 0.25, 0.26, 0.23, 0.23)
"""s: a plain countermovement jump (every MTC switched off at t = 0, hip extensors on
first) that sinks about 0.15 m and takes off; our choice, from trial runs (the default
control of ``simulate``)."""


def _warm_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
    """Initial switch-off and switch-on times: those of ``control`` (a countermovement
    control), within the bounds of the variables of ``options``."""
    probe = CountermovementVariables.create(**options)
    x = np.clip(probe.decision_vector(control), probe.lower, probe.upper)
    times = probe.switch_times(x)
    return {**options, "initial_off_s": list(times[:N]), "initial_on_s": list(times[N:])}


def _times(control: CountermovementControl) -> tuple[tuple[str, ...], np.ndarray]:
    return _TIME_NAMES, control.vector()


def _with_times(control: CountermovementControl, times: np.ndarray) -> CountermovementControl:
    return CountermovementControl.from_vector(
        times,
        drop_rate=control.drop_rate,
        rise_rate=control.rise_rate_per_s,
        minimum_stimulation=control.minimum_stimulation,
    )


def _describe(control: Mapping[str, Any]) -> list[str]:
    def row(label: str, key: str) -> str:
        return f"{label:20s}" + "".join(f"{control[key][m]:8.4f}" for m in MUSCLES)

    def text(value: Any) -> str:
        return str(rate_to_json(float(value)))

    return [
        row("switch-off (s)", "off_times_s"),
        row("switch-on (s)", "on_times_s"),
        f"dSTIM/dt            drop {text(control['drop_rate_per_s'])}, rise "
        f"{text(control['rise_rate_per_s'])} 1/s",
    ]


_COMMON = common_options(None, "per variable, matched to the apex's sensitivity")

SPEC = FamilySpec(
    control=CountermovementControl,
    variables=CountermovementVariables,
    options=(
        Option(
            "off_times", TIMES, [0.0] * N, "switch-off time of each MTC", "s", commands=(SIMULATE,)
        ),
        Option(
            "on_times",
            TIMES,
            list(PLAIN_ON_TIMES),
            "switch-on time of each MTC, not before its switch-off",
            "s",
            commands=(SIMULATE,),
            default_text=",".join(f"{t:g}" for t in PLAIN_ON_TIMES)
            + ": a plain countermovement jump",
        ),
        Option(
            "initial_off_s",
            TIMES,
            list(DEFAULT_INITIAL_OFF_S),
            "starting switch-off "
            "times (any clock: shifted so that the reference's is "
            f"{DEFAULT_REFERENCE_OFF_S:g} s)",
            "s",
            commands=(OPTIMIZE,),
            default_text="an optimum at dSTIM/dt inf",
            aliases=("initial_off_times",),
        ),
        Option(
            "initial_on_s",
            TIMES,
            list(DEFAULT_INITIAL_ON_S),
            "starting switch-on times, on the clock of the switch-off times",
            "s",
            commands=(OPTIMIZE,),
            default_text="an optimum at dSTIM/dt inf",
            aliases=("initial_on_times",),
        ),
        Option(
            "reference_muscle",
            MUSCLE,
            DEFAULT_REFERENCE_MUSCLE,
            "the MTC whose switch-off time is fixed",
            choices=MUSCLES,
            commands=(OPTIMIZE,),
        ),
        Option(
            "free_off",
            MUSCLE_LIST,
            list(DEFAULT_FREE_OFF),
            "MTCs besides the reference "
            "whose switch-off time is a variable (the others switch off with it)",
            commands=(OPTIMIZE,),
            choices=None,
        ),
        Option(
            "off_bounds_s",
            INTERVAL,
            DEFAULT_OFF_BOUNDS_S,
            "bounds of every free "
            "switch-off time, on a clock on which the reference switches off at "
            f"{DEFAULT_REFERENCE_OFF_S:g} s",
            "s",
            commands=(OPTIMIZE,),
            default_text="{:g}:{:g}".format(*DEFAULT_OFF_BOUNDS_S),
        ),
        Option(
            "on_bounds_s",
            INTERVAL,
            DEFAULT_ON_BOUNDS_S,
            "bounds of every switch-on time, on the same clock",
            "s",
            commands=(OPTIMIZE,),
            default_text="{:g}:{:g}".format(*DEFAULT_ON_BOUNDS_S),
        ),
        *_COMMON[:2],
        Option(
            "off_scale_s",
            NUMBER,
            DEFAULT_OFF_SCALE_S,
            "scale of a switch-off time without its own in scale_s",
            "s",
            commands=(OPTIMIZE,),
        ),
        Option(
            "on_scale_s",
            NUMBER,
            DEFAULT_ON_SCALE_S,
            "scale of a switch-on time without its own in scale_s",
            "s",
            commands=(OPTIMIZE,),
        ),
        _COMMON[2],
        Option(
            "drop_rate",
            RATE,
            math.inf,
            "dSTIM/dt after a switch-off, and after the switch-on unless the rise rate is given",
            "1/s",
            aliases=("rate",),
            default_text="inf: instant",
        ),
        Option(
            "rise_rate",
            RATE,
            None,
            "dSTIM/dt after the switch-on",
            "1/s",
            default_text="the drop rate",
        ),
        Option(
            "minimum_stimulation",
            NUMBER,
            DEFAULT_MINIMUM_STIMULATION,
            "STIM level after a switch-off",
            bounds=(0.0, 1.0),
        ),
    ),  # fmt: skip
    ramp_option="rise_rate",
    warm_start=_warm_start,
    times=_times,
    with_times=_with_times,
    describe=_describe,
    bounds_name="NAME",
    bounds_example="GAS.on=0.3:0.7",
    starts_from=(CountermovementControl.family,),
)
"""The countermovement family's description (:mod:`drake_jump.control.spec`)."""
