"""Free-form stimulation: per MTC a switch time, then free levels on nodes after it.

STIM(t) of MTC i is its equilibrium level STIM0 up to its switch time t_i. From then on
it follows a *target*: the level u_ik on the k-th node interval
[t_i + tau_k, t_i + tau_k+1), the last level held beyond the last node. The node times
tau_0 = 0 < tau_1 < ... (relative to the switch, common to all MTCs) default to a
uniform grid of ``horizon / nodes``. Without a rate limit STIM *is* the target
(instant steps at the switch and at the nodes); with a rate limit R, STIM moves towards
the target at |dSTIM/dt| = R and holds it once there (a slew-rate limiter, the ramps of
Bobbert et al. 2008), so a ramp that has not reached its level by the next node turns
there.

Why this representation:

- the one-switch (bang-bang) control lies inside the family exactly: with every level 1,
  STIM is STIM0 up to t_i and then 1 at once, or the switch-time family's ramp
  min(1, STIM0 + R (t - t_i)) under a rate limit; the kernel computes the same values
  (to the bit) and the control has the same breakpoints, so it is the same jump
  (tests/test_free.py). An instant step at a free time is a switch time;
- any decision vector obeys the rate limit (its bounds are boxes: levels in
  [STIM_min, 1], switch times in an interval), so CMA-ES and a gradient back end need no
  constraint but their bounds;
- STIM is piecewise linear, with its knots computed in closed form
  (:func:`stimulation_knots`): the knots are the breakpoints, so both engines end a step
  exactly at every step, kink and turn of STIM.

The kernel reads only the knots (time, level, slope per knot), packed into a parameter
vector of a fixed size (:data:`MAX_NODES` per MTC), so every node count shares one
compiled integrator.

>>> control = FreeStimulationControl.create([0.0] * 6, levels=[[1.0, 0.5, 1.0]] * 6,
...                                         node_times=[0.0, 0.1, 0.15])
>>> control.stimulation(0.12, stim0=[0.06] * 6)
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
    COUNT,
    LEVELS,
    NUMBER,
    NUMBERS,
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
from drake_jump.util.checks import (
    MUSCLES,
    by_muscle,
    in_muscle_order,
    is_number,
    number,
    rate,
    rate_to_json,
)
from drake_jump.util.errors import InputError

N = N_MUSCLES
MAX_NODES = 64
"""Most nodes per MTC (the kernel's parameter vector has room for this many)."""
MAX_KNOTS = 2 * MAX_NODES + 2
"""Most knots of one MTC's STIM: the start, and at most two per node interval (a step's
two sides, or a ramp's start and end)."""
DEFAULT_NODES = 10
"""Nodes per MTC of the free-form optimisation when none is given."""
DEFAULT_HORIZON_S = 0.28
"""s: the span of the default uniform node grid after each switch. The optimal
bang-bang squat jump of the revised set takes off 0.276 s after its first switch
(tests/data/redesign_baseline.json), so the grid covers the push-off of every MTC."""
DEFAULT_LEVEL_SCALE = 0.1
"""Typical change of a level (CMA-ES's initial standard deviation with sigma0 = 1)."""
DEFAULT_SWITCH_SCALE_S = 0.005
"""s: typical change of a switch time of a warm start (a bang-bang optimum is known to
a few ms)."""
DEFAULT_MINIMUM_STIMULATION = 0.0
"""Lowest level a node may take (STIM_min)."""
DEFAULT_REFERENCE_MUSCLE = "HAM"
DEFAULT_INITIAL_SWITCH_TIMES: tuple[float, ...] = (
    0.024680470789637893,
    0.03894047112281836,
    0.0,
    0.1084551891605993,
    0.03136231052441371,
    0.03044521361395687,
)
"""s, SOL..HAM: the bang-bang optimum of the revised set (``drake-jump optimize --seed
0``, 1.43652 m; tests/data/redesign_baseline.json): the default warm start."""
DEFAULT_LOWER_S, DEFAULT_UPPER_S = 0.0, 0.5
"""s: default bounds of each free switch time."""

# The kernel's parameter vector: the knot count per MTC (6), then per MTC a block of
# MAX_KNOTS times, MAX_KNOTS levels and MAX_KNOTS slopes (the slope after each knot).
P_COUNT = 0
P_KNOTS = N
BLOCK = 3 * MAX_KNOTS
N_PARAMETERS = N + N * BLOCK


@jit
def stimulation_kernel(t, p, phase, out):
    """STIM(t) per MTC from its knots: on the piece of knot j, its level plus its slope
    times the time since the knot, not beyond the next knot's level. ``phase[i]`` is the
    piece a segment starts in (:func:`segment_kernel`); a ``t`` past the next knot moves
    on (as a switch time does: a step that starts at a knot sees the new piece in every
    stage, one that ends there the old one)."""
    for i in range(N):
        m = int(p[P_COUNT + i])
        base = P_KNOTS + i * BLOCK
        j = int(phase[i])
        while j + 1 < m and t > p[base + j + 1]:
            j += 1
        level = p[base + MAX_KNOTS + j]
        slope = p[base + 2 * MAX_KNOTS + j]
        if slope != 0.0:
            level = level + slope * max(0.0, t - p[base + j])
            if j + 1 < m:
                target = p[base + MAX_KNOTS + j + 1]
                level = min(target, level) if slope > 0.0 else max(target, level)
        out[i] = level


@jit
def segment_kernel(t, p, phase):
    """The piece of each MTC's STIM for the segment that starts at ``t``: its last knot
    at or before ``t`` (of two knots at one time, a step, the later)."""
    for i in range(N):
        m = int(p[P_COUNT + i])
        base = P_KNOTS + i * BLOCK
        j = 0
        while j + 1 < m and p[base + j + 1] <= t:
            j += 1
        phase[i] = float(j)


def stimulation_knots(
    stim0: float,
    switch_time: float,
    node_times: Sequence[float],
    levels: Sequence[float],
    max_rate: float,
) -> tuple[list[float], list[float], list[float]]:
    """The knots of one MTC's STIM: times (s, sorted; a step is two knots at one time),
    levels at the knots and slopes after them (1/s). Only kinks, steps and turns are
    knots (a node whose level is the current one adds none)."""
    times, values, slopes = [0.0], [float(stim0)], [0.0]
    starts = [switch_time + float(tau) for tau in node_times]
    ends = starts[1:] + [math.inf]
    if math.isinf(max_rate):
        level = float(stim0)
        for a, g in zip(starts, levels, strict=True):
            g = float(g)
            if g != level:
                if a > times[-1]:
                    times.append(a), values.append(level), slopes.append(0.0)
                times.append(a), values.append(g), slopes.append(0.0)
                level = g
        return times, values, slopes
    anchor_t, anchor_v, slope = 0.0, float(stim0), 0.0  # the current linear piece
    for a, b, g in zip(starts, ends, levels, strict=True):
        g = float(g)
        y = anchor_v + slope * (a - anchor_t) if slope != 0.0 else anchor_v
        new = 0.0 if g == y else math.copysign(max_rate, g - y)
        if new != slope:
            if a == times[-1]:
                slopes[-1] = new
            else:
                times.append(a), values.append(y), slopes.append(new)
            anchor_t, anchor_v, slope = a, y, new
        if slope != 0.0:
            reach = anchor_t + abs(g - anchor_v) / max_rate
            if reach < b:
                times.append(reach), values.append(g), slopes.append(0.0)
                anchor_t, anchor_v, slope = reach, g, 0.0
    return times, values, slopes


def uniform_node_times(nodes: int, horizon_s: float = DEFAULT_HORIZON_S) -> tuple[float, ...]:
    """``nodes`` node times (s after the switch) at intervals of ``horizon_s / nodes``."""
    n = check_nodes(nodes)
    h = number(horizon_s, "node horizon")
    if h <= 0:
        raise InputError(f"node horizon: must be > 0 s, got {horizon_s!r}")
    return tuple(float(k * h / n) for k in range(n))


def check_nodes(nodes: Any) -> int:
    """A node count: a whole number in 1..MAX_NODES, else InputError."""
    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)):
        raise InputError(f"nodes: must be a whole number >= 1, got {nodes!r}")
    if nodes < 1:
        raise InputError(f"nodes: must be >= 1, got {nodes}")
    if nodes > MAX_NODES:
        raise InputError(f"nodes: at most {MAX_NODES} per MTC, got {nodes}")
    return int(nodes)


def check_node_times(node_times: Any) -> tuple[float, ...]:
    """Node times (s after the switch): the first 0, strictly increasing, else InputError."""
    if isinstance(node_times, (str, bytes)) or not hasattr(node_times, "__len__"):
        raise InputError(f"node times: expected a list of times (s), got {node_times!r}")
    check_nodes(len(node_times))
    out = [number(v, f"node time {k + 1}") for k, v in enumerate(node_times)]
    if out[0] != 0.0:
        raise InputError(f"node times: the first is the switch (0 s), got {out[0]:g}")
    for k in range(1, len(out)):
        if not out[k] > out[k - 1]:
            raise InputError(
                f"node times: must increase strictly, got {out[k]:g} s after {out[k - 1]:g} s "
                f"(node {k + 1})"
            )
    return tuple(out)


def check_levels(levels: Any, nodes: int, low: float = 0.0) -> tuple[tuple[float, ...], ...]:
    """Levels per MTC (six lists of ``nodes``, a mapping by MTC, one list for all MTCs or
    one number), each in [``low``, 1], else InputError."""
    if is_number(levels):
        levels = [[levels] * nodes] * N
    if isinstance(levels, Mapping):
        levels = in_muscle_order(levels, "levels")
    if isinstance(levels, (str, bytes)) or not hasattr(levels, "__len__"):
        raise InputError(f"levels: expected 6 lists of {nodes} levels, got {levels!r}")
    if all(is_number(v) for v in levels):
        if len(levels) != nodes:
            raise InputError(f"levels: expected {nodes} (one per node), got {len(levels)}")
        levels = [levels] * N
    if len(levels) != N:
        raise InputError(f"levels: expected 6 lists (SOL..HAM), got {len(levels)}")
    out = []
    for name, row in zip(MUSCLES, levels, strict=True):
        if isinstance(row, (str, bytes)) or not hasattr(row, "__len__") or len(row) != nodes:
            raise InputError(f"levels of {name}: expected {nodes} levels (one per node)")
        values = []
        for k, v in enumerate(row):
            x = number(v, f"level {k + 1} of {name}")
            if not low <= x <= 1.0:
                raise InputError(f"level {k + 1} of {name}: must lie in [{low:g}, 1], got {v}")
            values.append(x)
        out.append(tuple(values))
    return tuple(out)


@dataclass(frozen=True)
class FreeStimulationControl(Control):
    """Six switch times, the node times after them, the levels per MTC and node, and
    the rate limit (module docstring). Build it with :meth:`create` (checked)."""

    family: ClassVar[str] = "free"
    kernel: ClassVar[StimulationKernel] = StimulationKernel(
        stimulation_kernel, segment_kernel, N_PARAMETERS
    )

    switch_times: tuple[float, ...]
    """s, >= 0, per MTC (SOL..HAM): when its STIM leaves STIM0."""
    node_times: tuple[float, ...]
    """s after each switch: where each level starts (the first 0, strictly increasing)."""
    levels: tuple[tuple[float, ...], ...]
    """Per MTC, one target level in [0, 1] per node."""
    max_rate: float = math.inf
    """1/s: the limit of |dSTIM/dt| (inf: instant steps)."""

    @classmethod
    def create(
        cls,
        switch_times: Sequence[float] | Mapping[str, float],
        levels: Any = 1.0,
        node_times: Sequence[float] | None = None,
        max_rate: float = math.inf,
        nodes: int | None = None,
        horizon_s: float = DEFAULT_HORIZON_S,
    ) -> FreeStimulationControl:
        """A checked control. ``node_times`` default to ``nodes`` (default: the levels'
        count, else :data:`DEFAULT_NODES`) uniform nodes over ``horizon_s``; ``levels``:
        six lists, a mapping by MTC, one list for all or one number. One-line InputError
        for nodes < 1, a level outside [0, 1], a rate <= 0, node times that do not
        increase, a bad switch time."""
        ts = by_muscle(switch_times, "switch time", low=0.0)
        if node_times is None:
            if nodes is None:
                nodes = _count_of(levels)
            taus = uniform_node_times(nodes, horizon_s)
        else:
            taus = check_node_times(node_times)
            if nodes is not None and check_nodes(nodes) != len(taus):
                raise InputError(f"nodes: {nodes} given with {len(taus)} node times")
        return cls(
            tuple(float(v) for v in ts),
            taus,
            check_levels(levels, len(taus)),
            rate(max_rate, "maximal rate dSTIM/dt"),
        )

    @classmethod
    def one_switch(
        cls,
        switch_times: Sequence[float] | Mapping[str, float],
        rise_rate: float = math.inf,
        nodes: int | None = None,
        horizon_s: float = DEFAULT_HORIZON_S,
        node_times: Sequence[float] | None = None,
    ) -> FreeStimulationControl:
        """The one-switch (bang-bang) control of these switch times and rise rate: every
        level 1. It is the same jump as the switch-time family's control."""
        return cls.create(switch_times, 1.0, node_times, rise_rate, nodes, horizon_s)

    @classmethod
    def from_control(cls, control: Control, **options: Any) -> FreeStimulationControl:
        """``control`` in this family: a free control itself, or a one-switch control
        (the switch-time family: its switch-on times and rise rate, every level 1;
        ``options`` of :meth:`one_switch` choose the nodes)."""
        if isinstance(control, FreeStimulationControl):
            return control
        if control.family != "switch_time":
            raise InputError(
                f"a {control.family} control is not in the free family (only one-switch "
                "controls are)"
            )
        return cls.one_switch(control.switch_on_times, control.rise_rate, **options)

    @property
    def nodes(self) -> int:
        return len(self.node_times)

    @property
    def switch_on_times(self) -> np.ndarray:
        return np.asarray(self.switch_times, dtype=float)

    @property
    def rise_rate(self) -> float:
        return self.max_rate

    def knots(self, stim0: Sequence[float]) -> list[tuple[list[float], list[float], list[float]]]:
        """Per MTC, the knots of its STIM (:func:`stimulation_knots`)."""
        s0 = np.asarray(stim0, dtype=float)
        return [
            stimulation_knots(s0[i], self.switch_times[i], self.node_times, self.levels[i],
                              self.max_rate)
            for i in range(N)
        ]  # fmt: skip

    def parameters(self, stim0: Sequence[float]) -> np.ndarray:
        p = np.zeros(N_PARAMETERS)
        for i, (times, values, slopes) in enumerate(self.knots(stim0)):
            m = len(times)
            base = P_KNOTS + i * BLOCK
            p[P_COUNT + i] = m
            p[base : base + m] = times
            p[base + MAX_KNOTS : base + MAX_KNOTS + m] = values
            p[base + 2 * MAX_KNOTS : base + 2 * MAX_KNOTS + m] = slopes
        return p

    def breakpoints(self, stim0: Sequence[float]) -> np.ndarray:
        """Every knot time: the switches, the steps at nodes, the starts and ends of ramps."""
        times = [t for knots in self.knots(stim0) for t in knots[0]]
        return np.unique(np.array(times, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "switch_times_s": dict(zip(MUSCLES, self.switch_times, strict=True)),
            "node_times_s": list(self.node_times),
            "levels": {m: list(row) for m, row in zip(MUSCLES, self.levels, strict=True)},
            "max_rate_per_s": rate_to_json(self.max_rate),
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "control") -> FreeStimulationControl:
        keys = {"switch_times_s", "node_times_s", "levels", "max_rate_per_s"}
        if not isinstance(data, Mapping) or set(data) - {"family"} != keys:
            raise InputError(f"{where}: expected a mapping with the keys {', '.join(sorted(keys))}")
        try:
            return cls.create(
                data["switch_times_s"],
                data["levels"],
                data["node_times_s"],
                data["max_rate_per_s"],
            )
        except InputError as err:
            raise InputError(f"{where}: {err}") from None


def _count_of(levels: Any) -> int:
    """The node count a levels value implies (DEFAULT_NODES for one number)."""
    if is_number(levels):
        return DEFAULT_NODES
    if isinstance(levels, Mapping):
        levels = list(levels.values())
    if isinstance(levels, (str, bytes)) or not hasattr(levels, "__len__") or not len(levels):
        raise InputError(f"levels: expected 6 lists of levels, got {levels!r}")
    if all(is_number(v) for v in levels):
        return check_nodes(len(levels))
    first = levels[0]
    if isinstance(first, (str, bytes)) or not hasattr(first, "__len__"):
        raise InputError(f"levels: expected 6 lists of levels, got {levels!r}")
    return check_nodes(len(first))


# ----------------------------------------------------------------------------- variables


def level_name(muscle: str, k: int) -> str:
    """The name of the decision variable of node ``k`` (from 0) of ``muscle``: ``GAS.u3``."""
    return f"{muscle}.u{k}"


@dataclass(frozen=True)
class FreeStimulationVariables(DecisionVariables):
    """The decision variables of the free-form problem: the switch times of five MTCs
    (the reference MTC's is fixed; from a static start only their differences matter),
    then the levels of every MTC at every node (SOL's first, in node order).

    A decision vector ``x`` is the five free switch times (s) followed by the 6 x nodes
    levels, in the order of :attr:`names`."""

    reference_muscle: str
    reference_time_s: float
    switch_variables: tuple[Variable, ...]
    level_variables: tuple[Variable, ...]
    node_times: tuple[float, ...]
    max_rate: float = math.inf
    first_switch_at_zero: bool = True
    """Simulate every candidate with its first switch at t = 0 (all six shifted alike),
    as the switch-time family does."""

    family: ClassVar[type[Control]] = FreeStimulationControl

    def __post_init__(self) -> None:
        if self.reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {self.reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        expected = tuple(m for m in MUSCLES if m != self.reference_muscle)
        if tuple(v.name for v in self.switch_variables) != expected:
            raise InputError(f"free switch times: expected {expected} in this order")
        taus = check_node_times(self.node_times)
        names = tuple(level_name(m, k) for m in MUSCLES for k in range(len(taus)))
        if tuple(v.name for v in self.level_variables) != names:
            raise InputError("level variables: expected one per MTC and node, SOL's first")
        for v in self.level_variables:
            if v.upper > 1.0:
                raise InputError(f"upper bound of {v.name}: must be <= 1, got {v.upper:g}")
        object.__setattr__(self, "max_rate", rate(self.max_rate, "maximal rate dSTIM/dt"))

    @classmethod
    def create(
        cls,
        initial_switch_times: Sequence[float] | Mapping[str, float] = DEFAULT_INITIAL_SWITCH_TIMES,
        initial_levels: Any = 1.0,
        nodes: int | None = None,
        horizon_s: float = DEFAULT_HORIZON_S,
        node_times: Sequence[float] | None = None,
        max_rate: float = math.inf,
        minimum_stimulation: float = DEFAULT_MINIMUM_STIMULATION,
        reference_muscle: str = DEFAULT_REFERENCE_MUSCLE,
        lower_s: float = DEFAULT_LOWER_S,
        upper_s: float = DEFAULT_UPPER_S,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        scale_s: float = DEFAULT_SWITCH_SCALE_S,
        level_scale: float = DEFAULT_LEVEL_SCALE,
        first_switch_at_zero: bool = True,
    ) -> FreeStimulationVariables:
        """Variables around a start (default: the bang-bang optimum of the revised set,
        every level 1). ``nodes`` uniform nodes over ``horizon_s`` after each switch,
        or explicit ``node_times`` (s after the switch; the first 0). Levels lie in
        [``minimum_stimulation``, 1]; ``bounds`` overrides single variables by name
        (``{"GAS": (0.0, 0.1), "RF.u3": (0.5, 1.0)}``). ``scale_s`` is the scale of the
        switch times (s), ``level_scale`` that of the levels."""
        if reference_muscle not in MUSCLES:
            raise InputError(
                f"reference muscle {reference_muscle!r}: use one of {', '.join(MUSCLES)}"
            )
        if node_times is None:
            if nodes is None:
                nodes = DEFAULT_NODES if is_number(initial_levels) else _count_of(initial_levels)
            taus = uniform_node_times(nodes, horizon_s)
        else:
            taus = check_node_times(node_times)
            if nodes is not None and check_nodes(nodes) != len(taus):
                raise InputError(f"nodes: {nodes} given with {len(taus)} node times")
        low = number(minimum_stimulation, "minimum stimulation")
        if not 0.0 <= low < 1.0:
            raise InputError(f"minimum stimulation: must lie in [0, 1), got {minimum_stimulation}")
        ts = dict(zip(MUSCLES, by_muscle(initial_switch_times, "initial switch time"), strict=True))
        levels = check_levels(initial_levels, len(taus), low)
        scale = number(scale_s, "scale of the switch times")
        lscale = number(level_scale, "scale of the levels")
        bounds = dict(bounds or {})
        switch_names = [m for m in MUSCLES if m != reference_muscle]
        level_names = [level_name(m, k) for m in MUSCLES for k in range(len(taus))]
        for name in bounds:
            if name == reference_muscle:
                raise InputError(f"bounds: {reference_muscle} is the fixed reference muscle")
            if name not in switch_names and name not in level_names:
                raise InputError(f"bounds: unknown variable {name!r} (use e.g. 'GAS', 'RF.u3')")
        switch = tuple(
            Variable(m, ts[m], scale, *bounds.get(m, (lower_s, upper_s))) for m in switch_names
        )
        level_vars = []
        for i, m in enumerate(MUSCLES):
            for k in range(len(taus)):
                name = level_name(m, k)
                lo, hi = bounds.get(name, (low, 1.0))
                level_vars.append(Variable(name, levels[i][k], lscale, lo, hi))
        return cls(
            reference_muscle,
            float(ts[reference_muscle]),
            switch,
            tuple(level_vars),
            taus,
            max_rate,
            bool(first_switch_at_zero),
        )

    @classmethod
    def around(cls, control: Control, **options: Any) -> FreeStimulationVariables:
        """Variables whose start is ``control`` (a free control, or a one-switch control:
        every level 1, its rise rate the rate limit unless ``max_rate`` is given)."""
        if not isinstance(control, FreeStimulationControl):
            if control.family != "switch_time":
                raise InputError(
                    f"a free-form optimisation cannot start from a {control.family} control"
                )
            options.setdefault("max_rate", control.rise_rate)
            start_levels: Any = 1.0
        else:
            options.setdefault("max_rate", control.max_rate)
            if "nodes" not in options and "node_times" not in options:
                options["node_times"] = control.node_times
            start_levels = control.levels
        on = np.asarray(control.switch_on_times, float)
        options.setdefault("initial_levels", start_levels)
        return cls.create(initial_switch_times=on - on.min(), **options)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.switch_variables + self.level_variables

    @property
    def nodes(self) -> int:
        return len(self.node_times)

    def switch_times(self, x: Sequence[float]) -> np.ndarray:
        """All six switch times (SOL..HAM, s) of a decision vector."""
        x = self.check_vector(x)
        values = dict(zip((v.name for v in self.switch_variables), x[: N - 1], strict=True))
        values[self.reference_muscle] = self.reference_time_s
        return np.array([values[m] for m in MUSCLES])

    def simulated_switch_times(self, x: Sequence[float]) -> np.ndarray:
        ts = self.switch_times(x)
        return ts - ts.min() if self.first_switch_at_zero else ts

    def levels(self, x: Sequence[float]) -> np.ndarray:
        """The levels (6, nodes) of a decision vector, within [0, 1]."""
        x = self.check_vector(x)
        return np.clip(x[N - 1 :].reshape(N, self.nodes), 0.0, 1.0)

    def control(self, x: Sequence[float]) -> FreeStimulationControl:
        ts = self.simulated_switch_times(x)
        levels = self.levels(x)
        return FreeStimulationControl(
            tuple(float(v) for v in ts),
            self.node_times,
            tuple(tuple(float(v) for v in row) for row in levels),
            self.max_rate,
        )

    def decision_vector(self, control: Control) -> np.ndarray:
        """The decision vector of a free control with these nodes (or of a one-switch
        control: every level 1)."""
        free = FreeStimulationControl.from_control(control, node_times=self.node_times)
        if free.node_times != self.node_times:
            raise InputError("decision vector: the control has other node times")
        by_name = dict(zip(MUSCLES, free.switch_times, strict=True))
        ts = [by_name[v.name] for v in self.switch_variables]
        return np.concatenate([ts, np.asarray(free.levels, float).ravel()])

    def to_dict(self) -> dict[str, Any]:
        return {
            "family": FreeStimulationControl.family,
            "reference_muscle": self.reference_muscle,
            "reference_time_s": self.reference_time_s,
            "first_switch_at_zero": self.first_switch_at_zero,
            "max_rate_per_s": rate_to_json(self.max_rate),
            "node_times_s": list(self.node_times),
            "free": {v.name: v.to_dict() for v in self.variables},
        }


# ----------------------------------------------------------------------------- description


def _warm_start(options: Mapping[str, Any], control: Control) -> dict[str, Any]:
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


def _times(control: FreeStimulationControl) -> tuple[tuple[str, ...], np.ndarray]:
    return MUSCLES, np.asarray(control.switch_times, dtype=float)


def _with_times(control: FreeStimulationControl, times: np.ndarray) -> FreeStimulationControl:
    return FreeStimulationControl.create(
        times, control.levels, control.node_times, control.max_rate
    )


def _describe(control: Mapping[str, Any]) -> list[str]:
    limit = float(control["max_rate_per_s"])
    nodes = control["node_times_s"]
    lines = [
        f"nodes               {len(nodes)} per MTC, from the switch to {nodes[-1]:g} s after it",
        "|dSTIM/dt| limit    " + ("none" if math.isinf(limit) else f"{limit:g} 1/s"),
    ]
    for m in MUSCLES:
        lines.append(f"levels {m:<13s}" + " ".join(f"{x:.2f}" for x in control["levels"][m]))
    return lines


_COMMON = common_options(DEFAULT_SWITCH_SCALE_S)

SPEC = FamilySpec(
    control=FreeStimulationControl,
    variables=FreeStimulationVariables,
    options=(
        Option(
            "switch_times",
            TIMES,
            list(DEFAULT_INITIAL_SWITCH_TIMES),
            "switch time of each MTC",
            "s",
            commands=(SIMULATE,),
            default_text="the bang-bang optimum of the revised set",
        ),
        Option(
            "levels",
            LEVELS,
            1.0,
            "STIM level of each node: L1,...,LN for every MTC, or "
            "six lists separated by / (SOL..HAM)",
            bounds=(0.0, 1.0),
            commands=(SIMULATE,),
            default_text="1: one switch",
        ),
        Option(
            "initial_switch_times",
            TIMES,
            list(DEFAULT_INITIAL_SWITCH_TIMES),
            "starting switch times",
            "s",
            commands=(OPTIMIZE,),
            default_text="the bang-bang optimum of the revised set",
        ),
        Option(
            "initial_levels",
            LEVELS,
            1.0,
            "starting level of each node (as levels)",
            bounds=(0.0, 1.0),
            commands=(OPTIMIZE,),
            default_text="1: one switch",
        ),
        Option(
            "nodes",
            COUNT,
            None,
            "nodes per MTC",
            default_text=f"{DEFAULT_NODES}; a warm start of this family: its own",
        ),
        Option(
            "horizon_s",
            NUMBER,
            DEFAULT_HORIZON_S,
            "the nodes cover this long after each switch",
            "s",
        ),
        Option(
            "node_times",
            NUMBERS,
            None,
            "explicit node times after the switch (the first 0, strictly increasing)",
            "s",
            default_text="uniform over the horizon",
        ),
        Option(
            "max_rate",
            RATE,
            math.inf,
            "limit of |dSTIM/dt|",
            "1/s",
            default_text="inf: instant steps",
        ),
        Option(
            "minimum_stimulation",
            NUMBER,
            DEFAULT_MINIMUM_STIMULATION,
            "lowest level of a node",
            bounds=(0.0, 1.0),
            commands=(OPTIMIZE,),
        ),
        reference_muscle_option(DEFAULT_REFERENCE_MUSCLE),
        *switch_bound_options(DEFAULT_LOWER_S, DEFAULT_UPPER_S),
        *_COMMON[:2],
        Option(
            "level_scale",
            NUMBER,
            DEFAULT_LEVEL_SCALE,
            "typical change of a level (CMA-ES step)",
            commands=(OPTIMIZE,),
        ),
        _COMMON[2],
    ),  # fmt: skip
    ramp_option="max_rate",
    warm_start=_warm_start,
    times=_times,
    with_times=_with_times,
    describe=_describe,
    bounds_name="NAME",
    bounds_example="RF.u3=0.5:1",
    starts_from=("switch_time", FreeStimulationControl.family),
)
"""The free family's description (:mod:`drake_jump.control.spec`)."""
