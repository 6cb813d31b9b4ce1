"""Countermovement-jump metrics of a force-plate trial, phase by phase, and the kind of
jump (squat or countermovement).

Built on :func:`~drake_jump.analysis.forceplate.analyse_trial` (body weight from quiet
standing, the onset of Owen et al. 2014: 5 SD of quiet standing, moved back 30 ms;
the take-off by the hinge fit; the velocity from rest at the end of quiet standing by
impulse-momentum, Linthorne 2001). The force is taken as linear between samples (the
trapezoid rule of the velocity) and falling linearly from the last sample before
take-off to zero at take-off; every instant, integral and extremum below is exact for
that force (the zero of the velocity solves the quadratic of its interval, the peak
power the cubic), so on a piecewise-linear trial with its kinks on samples every metric
is exact (tests/test_cmj_metrics.py, 1e-9).

Phases by the centre-of-mass velocity v (McMahon et al. 2018, Strength Cond J 40:96-106,
"Understanding the key phases of the countermovement jump force-time curve"):

- **unweighting**: from the onset to the peak negative velocity (where the force comes
  back up through body weight);
- **braking**: from the peak negative velocity to zero velocity (the lowest CM position);
- **propulsion**: from zero velocity to take-off.

A trial is a **countermovement jump** if its peak negative velocity is below
:data:`CMJ_MIN_VELOCITY` (-0.1 m/s), else a **squat jump** (propulsion from the onset;
no unweighting or braking). ``kind`` forces one.

Metrics (:class:`CountermovementMetrics`; impulses net of body weight, integral of
(F - BW) dt):

- countermovement depth: the CM's fall from standing to its lowest point, m;
- braking impulse (= m |v_min|) and propulsive impulse (= m v_TO), N s;
- mean (integral of F dt over the phase / its duration) and peak braking and
  propulsive force, N;
- force at zero velocity, N;
- braking RFD: (F at zero velocity - F at peak negative velocity) / braking duration,
  N/s (McMahon et al. 2018);
- unweighting, braking and propulsion durations and time to take-off (onset to take-off), s;
- jump height by impulse-momentum v_TO^2 / 2g and by flight time g T^2 / 8, m;
- peak power, max of F v over the propulsion, W;
- modified RSI: jump height (impulse-momentum) / time to take-off, m/s (Ebben and
  Petushek 2010 with the flight-time height; the impulse height needs no landing);
- with two plates (left, right in the file's order): the asymmetry index
  100 (L - R) / (L + R) of the braking and of the propulsive impulse, each plate's
  impulse net of its own share of body weight (its mean in quiet standing), %.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from drake_jump.analysis.forceplate import (
    ForcePlateTrial,
    TrialAnalysis,
    analyse_trial,
    simulated_trial,
)
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.result import SimulationResult
from drake_jump.util.errors import InputError
from drake_jump.util.tables import Column, Table

CMJ_MIN_VELOCITY = -0.1
"""m/s: a trial whose peak negative CM velocity is below this is a countermovement jump
(a squat jump from a still squat stays near 0; a countermovement reaches -0.5 to
-1.5 m/s)."""
KINDS = ("sj", "cmj")


@dataclass(frozen=True)
class CountermovementMetrics:
    """Phase metrics of a jump (the module docstring gives the definitions); the
    unweighting and braking fields are None for a squat jump, the asymmetries without
    two plates, the flight-time height without a landing."""

    kind: str
    """"sj" or "cmj"."""
    body_weight_n: float
    body_mass_kg: float
    onset_time_s: float
    takeoff_time_s: float
    time_to_takeoff_s: float
    peak_negative_velocity_m_s: float | None
    """The CM's peak downward velocity (negative), m/s."""
    zero_velocity_time_s: float | None
    """The start of the propulsion (the onset for a squat jump), s."""
    countermovement_depth_m: float | None
    unweighting_duration_s: float | None
    braking_duration_s: float | None
    propulsion_duration_s: float
    braking_impulse_ns: float | None
    propulsive_impulse_ns: float
    mean_braking_force_n: float | None
    peak_braking_force_n: float | None
    mean_propulsive_force_n: float
    peak_propulsive_force_n: float
    force_at_zero_velocity_n: float | None
    braking_rfd_n_s: float | None
    takeoff_velocity_m_s: float
    jump_height_impulse_m: float
    jump_height_flight_m: float | None
    peak_power_w: float
    modified_rsi_m_s: float
    braking_asymmetry_pct: float | None
    propulsive_asymmetry_pct: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


PHASE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("countermovement_depth_m", "countermovement depth (m)", "{:.4f}"),
    ("peak_negative_velocity_m_s", "peak negative velocity (m/s)", "{:.3f}"),
    ("unweighting_duration_s", "unweighting (s)", "{:.3f}"),
    ("braking_duration_s", "braking (s)", "{:.3f}"),
    ("propulsion_duration_s", "propulsion (s)", "{:.3f}"),
    ("time_to_takeoff_s", "time to take-off (s)", "{:.3f}"),
    ("braking_impulse_ns", "braking impulse (N s)", "{:.1f}"),
    ("propulsive_impulse_ns", "propulsive impulse (N s)", "{:.1f}"),
    ("mean_braking_force_n", "mean braking force (N)", "{:.0f}"),
    ("peak_braking_force_n", "peak braking force (N)", "{:.0f}"),
    ("mean_propulsive_force_n", "mean propulsive force (N)", "{:.0f}"),
    ("peak_propulsive_force_n", "peak propulsive force (N)", "{:.0f}"),
    ("force_at_zero_velocity_n", "force at zero velocity (N)", "{:.0f}"),
    ("braking_rfd_n_s", "braking RFD (N/s)", "{:.0f}"),
    ("jump_height_impulse_m", "height, impulse (m)", "{:.4f}"),
    ("jump_height_flight_m", "height, flight time (m)", "{:.4f}"),
    ("peak_power_w", "peak power (W)", "{:.0f}"),
    ("modified_rsi_m_s", "modified RSI (m/s)", "{:.3f}"),
    ("braking_asymmetry_pct", "braking asymmetry L-R (%)", "{:+.1f}"),
    ("propulsive_asymmetry_pct", "propulsive asymmetry L-R (%)", "{:+.1f}"),
)
"""Rows of the phase metrics: (CountermovementMetrics field, label, format)."""


class _Curve:
    """A force linear between its knots (t, F), with exact integrals from the first knot:
    ``impulse(t)`` = integral of F, ``second(t)`` = integral of that."""

    def __init__(self, t: np.ndarray, f: np.ndarray) -> None:
        self.t, self.f = t, f
        dt = np.diff(t)
        self.slope = np.diff(f) / dt
        one = f[:-1] * dt + self.slope * dt**2 / 2
        self.i1 = np.concatenate([[0.0], np.cumsum(one)])
        two = self.i1[:-1] * dt + f[:-1] * dt**2 / 2 + self.slope * dt**3 / 6
        self.i2 = np.concatenate([[0.0], np.cumsum(two)])

    def _where(self, t: float) -> tuple[int, float]:
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2))
        return k, t - self.t[k]

    def force(self, t: float) -> float:
        k, tau = self._where(t)
        return float(self.f[k] + self.slope[k] * tau)

    def impulse(self, t: float) -> float:
        k, tau = self._where(t)
        return float(self.i1[k] + self.f[k] * tau + self.slope[k] * tau**2 / 2)

    def second(self, t: float) -> float:
        k, tau = self._where(t)
        return float(
            self.i2[k] + self.i1[k] * tau + self.f[k] * tau**2 / 2 + self.slope[k] * tau**3 / 6
        )

    def peak(self, t0: float, t1: float) -> float:
        """The largest force in [t0, t1] (at a knot or an end)."""
        inside = self.f[(self.t > t0) & (self.t < t1)]
        return float(max(self.force(t0), self.force(t1), *inside))


def countermovement_metrics(
    analysis: TrialAnalysis | ForcePlateTrial, kind: str | None = None
) -> CountermovementMetrics:
    """The phase metrics of a trial (or of its analysis by
    :func:`~drake_jump.analysis.forceplate.analyse_trial`). ``kind``: "sj" or "cmj",
    default detected (:data:`CMJ_MIN_VELOCITY`). One-line InputError if "cmj" is asked
    of a trial without a countermovement."""
    if kind is not None and kind not in KINDS:
        raise InputError(f"jump kind: choose sj or cmj, got {kind!r}")
    a = analysis if isinstance(analysis, TrialAnalysis) else analyse_trial(analysis)
    trial, m = a.trial, a.metrics
    where = trial.source or "trial"
    weight, mass = m.body_weight_n, m.body_mass_kg
    s = a.start_index
    q = s + a.velocity.size - 1  # the last sample before take-off
    t_to = m.takeoff_time_s
    knots_t = np.concatenate([trial.time[s : q + 1], [t_to]])
    if knots_t[-1] <= knots_t[-2]:  # take-off on the last sample
        knots_t = knots_t[:-1]
    curve = _Curve(knots_t, np.concatenate([trial.force[s : q + 1], [0.0]])[: knots_t.size])
    t0 = knots_t[0]

    def velocity(t: float) -> float:
        return (curve.impulse(t) - weight * (t - t0)) / mass

    def displacement(t: float) -> float:
        return (curve.second(t) - weight * (t - t0) ** 2 / 2) / mass

    onset = m.onset_time_s
    # the peak negative velocity: at a knot or where F crosses BW upwards
    g = curve.f - weight
    k = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))
    crossings = knots_t[k] - g[k] / curve.slope[k]
    candidates = np.concatenate([knots_t, crossings])
    candidates = candidates[(candidates >= onset) & (candidates <= t_to)]
    v = np.array([velocity(c) for c in candidates])
    t_min = float(candidates[int(np.argmin(v))])
    v_min = float(np.min(v))
    detected = "cmj" if v_min < CMJ_MIN_VELOCITY else "sj"
    kind = kind or detected
    if kind == "cmj" and v_min > -1e-6:  # no downward motion (rounding aside)
        raise InputError(
            f"{where}: no countermovement (the CM velocity never falls below 0 before "
            "take-off); analyse it as a squat jump (--jump sj)"
        )
    if kind == "cmj":
        t_zero = _zero_after(curve, t_min, t_to, weight, mass, velocity)
        if t_zero is None:
            raise InputError(
                f"{where}: the CM velocity does not come back up through 0 before take-off"
            )
    else:
        t_zero = onset
    t_prop = t_zero
    prop_impulse = curve.impulse(t_to) - curve.impulse(t_prop) - weight * (t_to - t_prop)
    prop_duration = t_to - t_prop
    mean_prop = (curve.impulse(t_to) - curve.impulse(t_prop)) / prop_duration
    peak_power = _peak_power(curve, t_prop, t_to, weight, mass, velocity)
    height = max(m.takeoff_velocity_m_s, 0.0) ** 2 / (2 * GRAVITY)
    cmj = kind == "cmj"
    braking = None
    if cmj:
        duration = t_zero - t_min
        total = curve.impulse(t_zero) - curve.impulse(t_min)
        braking = {
            "duration": duration,
            "impulse": total - weight * duration,
            "mean": total / duration if duration > 0 else curve.force(t_zero),
            "peak": curve.peak(t_min, t_zero),
            "rfd": (curve.force(t_zero) - curve.force(t_min)) / duration if duration > 0 else 0.0,
        }
    asym_brake = asym_prop = None
    if trial.legs is not None and trial.legs.shape[1] == 2:
        asym_brake, asym_prop = _asymmetry(a, knots_t, t_min, t_zero, t_to, cmj)
    values = dict(
        kind=kind,
        body_weight_n=weight,
        body_mass_kg=mass,
        onset_time_s=onset,
        takeoff_time_s=t_to,
        time_to_takeoff_s=t_to - onset,
        peak_negative_velocity_m_s=v_min if cmj else None,
        zero_velocity_time_s=t_zero,
        countermovement_depth_m=-displacement(t_zero) if cmj else None,
        unweighting_duration_s=t_min - onset if cmj else None,
        braking_duration_s=braking["duration"] if braking else None,
        propulsion_duration_s=prop_duration,
        braking_impulse_ns=braking["impulse"] if braking else None,
        propulsive_impulse_ns=prop_impulse,
        mean_braking_force_n=braking["mean"] if braking else None,
        peak_braking_force_n=braking["peak"] if braking else None,
        mean_propulsive_force_n=mean_prop,
        peak_propulsive_force_n=curve.peak(t_prop, t_to),
        force_at_zero_velocity_n=curve.force(t_zero) if cmj else None,
        braking_rfd_n_s=braking["rfd"] if braking else None,
        takeoff_velocity_m_s=m.takeoff_velocity_m_s,
        jump_height_impulse_m=height,
        jump_height_flight_m=m.jump_height_flight_m,
        peak_power_w=peak_power,
        modified_rsi_m_s=height / (t_to - onset),
        braking_asymmetry_pct=asym_brake,
        propulsive_asymmetry_pct=asym_prop,
    )
    return CountermovementMetrics(
        **{k: v if v is None or isinstance(v, str) else float(v) for k, v in values.items()}
    )


def _zero_after(curve: _Curve, t_min: float, t_to: float, weight, mass, velocity) -> float | None:
    """The first instant after ``t_min`` where the velocity rises through 0 (the root of
    its quadratic in that interval)."""
    t = curve.t
    k0 = int(np.searchsorted(t, t_min, side="right") - 1)
    start = t_min
    for k in range(k0, t.size - 1):
        end = min(t[k + 1], t_to)
        if velocity(end) < 0:
            start = end
            continue
        # v(start + x) = v0 + a0 x + s x^2 / (2 m), a root in [0, end - start]
        v0 = velocity(start)
        a0 = (curve.force(start) - weight) / mass
        c2 = curve.slope[k] / (2 * mass)
        roots = np.roots([c2, a0, v0]) if abs(c2) > 0 else np.array([-v0 / a0])
        real = [
            float(r.real)
            for r in np.atleast_1d(roots)
            if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= end - start + 1e-12
        ]
        return start + min(real) if real else end
    return None


def _peak_power(curve: _Curve, t0: float, t1: float, weight, mass, velocity) -> float:
    """max F v over [t0, t1]: per interval P is a cubic, its extrema the roots of P'."""
    t = curve.t
    edges = np.concatenate([[t0], t[(t > t0) & (t < t1)], [t1]])
    best = -math.inf
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        k = int(np.clip(np.searchsorted(t, a, side="right") - 1, 0, t.size - 2))
        f0, s = curve.force(a), curve.slope[k]
        v0, a0 = velocity(a), (f0 - weight) / mass
        power = np.polynomial.Polynomial([f0, s]) * np.polynomial.Polynomial(
            [v0, a0, s / (2 * mass)]
        )
        xs = [0.0, b - a]
        for r in power.deriv().roots():
            if abs(r.imag) < 1e-12 and 0 < r.real < b - a:
                xs.append(float(r.real))
        best = max(best, *(float(power(x)) for x in xs))
    return best


def _asymmetry(
    a: TrialAnalysis, knots_t: np.ndarray, t_min: float, t_zero: float, t_to: float, cmj: bool
) -> tuple[float | None, float]:
    """Asymmetry indices 100 (L - R) / (L + R) of the braking and propulsive impulses,
    each plate's net of its mean in quiet standing."""
    trial = a.trial
    s = a.start_index
    n = knots_t.size
    quiet = trial.legs[: s + 1]
    out = []
    for t_a, t_b in ((t_min, t_zero), (t_zero, t_to)):
        nets = []
        for j in range(2):
            leg = np.concatenate([trial.legs[s:, j][: n - 1], [0.0]])[:n]
            share = float(np.mean(quiet[:, j]))
            c = _Curve(knots_t, leg)
            nets.append(c.impulse(t_b) - c.impulse(t_a) - share * (t_b - t_a))
        left, right = nets
        out.append(100.0 * (left - right) / (left + right) if left + right else 0.0)
    return (out[0] if cmj else None), out[1]


# ----------------------------------------------------------------------------- tables


def simulated_phases(result: SimulationResult, rate_hz: float = 1000.0) -> CountermovementMetrics:
    """The phase metrics of a simulated jump (squat or countermovement) from its own
    vertical GRF, by the force-plate method on its trial
    (:func:`~drake_jump.analysis.forceplate.simulated_trial`: 1 s of quiet standing at
    M g, the push-off, flight, a landing; no noise)."""
    return countermovement_metrics(simulated_trial(result, rate_hz=rate_hz).trial)


def phases_table(rows: Mapping[str, tuple[str, CountermovementMetrics]]) -> Table:
    """``phases``: one row per trial ``{name: (simulated or measured, metrics)}``, the
    kind of jump and the columns of :data:`PHASE_COLUMNS` (a squat jump has no
    unweighting or braking: "-")."""
    columns = (
        Column("trial"),
        Column("kind"),
        Column("jump"),
        *(Column(label, format=spec.format, key=key) for key, label, spec in PHASE_COLUMNS),
    )
    body = []
    for name, (kind, m) in rows.items():
        values = m.to_dict()
        body.append([name, kind, m.kind, *(values[key] for key, _, _ in PHASE_COLUMNS)])

    return Table(
        "phases",
        "Jump phases by the CM velocity, simulated and measured by one method "
        "(drake_jump.analysis.cmj_metrics; docs/measured_data.md): unweighting to the "
        "peak negative velocity, braking to zero velocity, propulsion to take-off.",
        columns,
        body,
        notes=(
            "Impulses are net of body weight; asymmetry 100 (L - R) / (L + R) with two "
            "plates; modified RSI = height by impulse / time to take-off.",
        ),
    )
