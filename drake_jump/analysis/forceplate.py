"""Force-plate trials: reading a measured jump, its standard metrics, the model's jump as
a force-plate file, and the two side by side.

A *trial* is the vertical ground reaction force against time (:class:`ForcePlateTrial`),
read from a CSV, a text export of a C3D file or a C3D file itself (:func:`read_trial`;
:mod:`drake_jump.analysis.c3d`) or made from a
simulated jump (:func:`simulated_trial`). :func:`analyse_trial` computes the standard
squat-jump metrics by the impulse-momentum method (e.g. Owen et al. 2014, J Strength
Cond Res 28:1552-1558; Linthorne 2001, Am J Phys 69:1198-1204), implemented here with
tests on analytic cases (tests/test_forceplate.py):

1. **Body weight** BW: the mean force over a quiet-standing phase (``quiet_phase``;
   by default the first 0.5 s, then extended to the first second as far as it ends
   0.1 s before the onset found with the first estimate: the 1 s of Owen et al. where
   the trial has it); body mass m = BW / g unless given. A phase whose force varies by
   more than 2.5 % of its mean (standard deviation) is no quiet standing.
2. **Movement onset**: the first sample after the quiet phase where |F - BW| exceeds
   max(5 SD of the quiet phase, 1 % of BW), moved back by 30 ms (Owen et al.).
3. **Take-off**: the instant the force reaches zero (the impulse up to it is the
   take-off momentum). The flight threshold (default the larger of 20 N and 5 SD of the
   quiet phase) only finds the flight: the first run of 10 ms below it after the onset,
   up to the next run of 10 ms above it (the landing). The instant is the zero of a
   hinge, a straight line falling to zero force and zero after, fitted by least squares
   to the samples from the last two above 10 % of body weight before the flight to the
   middle of the flight. Hence it is exact, for any fall rate, for a force falling
   linearly to zero from those two samples on, and may lie several samples after the
   threshold crossing (a slow fall); with noise it weighs every sample of the final
   fall and of the flight alike, none chosen by its value near zero, so it is not
   biased early (a line through the last two samples above the threshold, clamped to
   two samples after them, was: up to 3 samples on a slow fall).
4. **Landing**: the same fit mirrored in time, from the middle of the flight to the
   first two samples above 10 % of body weight after the landing's threshold crossing.
5. **Velocity** of the CM from rest at the end of the quiet phase (so no impulse before
   the detected onset is missed): v(t) = integral of (F - BW) / m dt (trapezoid rule,
   exact for a force linear between samples) to the last sample before take-off, and
   on to take-off with the force falling linearly from that sample to zero.

Metrics (:class:`JumpMetrics`): take-off velocity v_TO; jump height by impulse-momentum
v_TO^2 / (2 g) and by flight time g T^2 / 8 (both the rise of the CM from take-off to
the apex; the second assumes landing at the take-off CM height); peak force (N and BW)
and peak power F v in the push-off; time from onset to take-off; net impulse
integral (F - BW) dt = m v_TO; the CM's rise during the push-off (integral of v dt).

The model's jump starts at rest in the squat, so its trial (:func:`simulated_trial`) is
quiet standing at M g, the simulated vertical GRF from t = 0 to take-off (toe plus
heel), flight (zero) for 2 v_TO / g and, optionally, a landing back to body weight.
Its impulse-momentum height compares with the simulation's ``apex_height_m -
takeoff_cm_height_m`` (not with its ``rise_m``, which is counted from the initial CM:
that is the push-off rise plus this height).
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from drake_jump.analysis.c3d import read_c3d_angles, read_c3d_trial
from drake_jump.analysis.trial import (
    JOINT_COLUMNS,
    MAX_FORCE_N,
    ForcePlateTrial,
    JointAngleTrial,
    trial_from_arrays,
)
from drake_jump.model.scaling import BODY_MASS_RANGE_KG
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.result import SimulationResult
from drake_jump.util.errors import InputError
from drake_jump.util.files import atomic_write_text
from drake_jump.util.tables import Column, Table

MAX_TRIAL_BYTES = 64 << 20
"""Largest trial file read, bytes."""
MIN_SAMPLE_RATE_HZ = 200.0
"""Lowest sampling rate analysed, Hz. The take-off is fitted to the last samples of the
final unloading, which lasts some 50 ms: on run A's trial the impulse height is 2.1 mm
(0.6 %) low at 200 Hz, 5.6 mm at 100 Hz, 21 mm at 50 Hz and 219 mm (two thirds) at
10 Hz, against 0.3 mm at 1000 Hz (the rate of Owen et al. 2014 and most plates)."""
MAX_SAMPLE_RATE_HZ = 100_000.0
"""Highest sampling rate of a simulated trial, Hz (force plates sample at 0.5-10 kHz)."""
MAX_TRIAL_SAMPLES = 10_000_000
"""Most samples of a simulated trial (80 MB a column; 1000 Hz for 2.8 hours)."""

QUIET_PHASE_S = 0.5
"""Default quiet-standing phase: the first 0.5 s of the trial."""
QUIET_LONGEST_S = 1.0
"""The default quiet phase extends to at most the trial's first second ..."""
QUIET_MARGIN_S = 0.1
"""... and ends at least 0.1 s before the onset (the 30 ms before the threshold crossing)."""
QUIET_MAX_VARIATION = 0.025
"""A quiet phase's standard deviation may be at most this fraction of its mean force."""
ONSET_SD = 5.0
"""Onset threshold in standard deviations of the quiet phase (Owen et al. 2014)."""
ONSET_MIN_FRACTION = 0.01
"""Onset threshold at least this fraction of body weight (noise-free trials)."""
ONSET_BACKUP_S = 0.030
"""The onset is moved back by 30 ms from the threshold crossing (Owen et al. 2014)."""
FLIGHT_THRESHOLD_N = 20.0
"""Force below which the body is in flight, N, at least (else 5 SD of the quiet phase)."""
FIT_LEVEL_BW = 0.1
"""The take-off (landing) fit starts (ends) with the last (first) two samples above this
fraction of body weight: the final unloading, on a plate's noise still a fall of many SD."""
MIN_PHASE_S = 0.010
"""Flight and landing each start with a run of samples at least this long (so that noise
crossing the threshold for a sample or two is neither)."""

TIME_NAMES = ("time", "t", "time_s", "times", "seconds", "sec", "s")
"""Header names of the time column (case and units in brackets ignored)."""
FORCE_PATTERN = re.compile(r"^(fz|force|vertical ?force|grf|vgrf)")
"""A header naming a vertical force column (after lower-casing): Fz, Fz1, fz_left, ..."""


# ----------------------------------------------------------------------------- trials


def _split(line: str) -> list[str]:
    for delimiter in (",", ";", "\t"):
        if delimiter in line:
            return [c.strip() for c in line.split(delimiter)]
    return line.split()


def _numbers(cells: list[str]) -> list[float] | None:
    try:
        return [float(c) for c in cells]
    except ValueError:
        return None


def _column_name(cell: str) -> str:
    name = re.sub(r"[\(\[].*?[\)\]]", "", cell).strip().strip('"').strip().lower()
    return name


def _table(text: str, source: str) -> tuple[list[str] | None, np.ndarray]:
    """(header cells or None, rows of numbers) of a delimited text; ``#`` lines skipped."""
    header: list[str] | None = None
    rows: list[list[float]] = []
    width = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = _split(line)
        values = _numbers(cells)
        if values is None:
            if rows:
                raise InputError(f"{source}: line {number} is not a row of numbers: {line[:60]!r}")
            header = cells
            continue
        if not rows:
            width = len(values)
        elif len(values) != width:
            raise InputError(f"{source}: line {number} has {len(values)} values, expected {width}")
        rows.append(values)
    if not rows:
        raise InputError(f"{source}: no rows of numbers")
    if header is not None and len(header) != width:
        raise InputError(f"{source}: the header has {len(header)} columns, the data {width}")
    return header, np.array(rows)


def parse_trial(text: str, source: str = "trial") -> ForcePlateTrial:
    """A trial from the text of a CSV (or tab-, semicolon- or space-separated) file:
    lines starting with ``#`` are comments; the last non-numeric line before the data
    is the header. Its time column is named ``time`` (or ``t``, ``time_s``, with any
    unit in brackets); its force columns start with ``Fz``, ``force`` or ``GRF``
    (case ignored): several (one per plate or leg) are summed. Without a header, two
    columns are time and force, three time and two plates. A force whose mean is
    negative is the plate's reaction (Vicon's sign) and is negated. Newtons and
    seconds. One-line InputError naming ``source``."""
    header, data = _table(text, source)
    width = data.shape[1]
    if header is not None:
        names = [_column_name(c) for c in header]
        time_cols = [i for i, n in enumerate(names) if n in TIME_NAMES]
        force_cols = [i for i, n in enumerate(names) if FORCE_PATTERN.match(n)]
        if not force_cols:
            raise InputError(
                f"{source}: no vertical force column (a column named Fz, force or GRF; "
                f"the header has {', '.join(header)})"
            )
        if not time_cols:
            raise InputError(
                f"{source}: no time column (a column named time or t; the header has "
                f"{', '.join(header)})"
            )
        t_col = time_cols[0]
    else:
        if width not in (2, 3):
            raise InputError(
                f"{source}: without a header a trial has 2 columns (time, force) or 3 "
                f"(time, two plates), got {width}; name the columns (time, Fz)"
            )
        t_col, force_cols = 0, list(range(1, width))
    legs = data[:, force_cols]
    if np.mean(legs.sum(axis=1)) < 0:
        legs = -legs
    force = legs.sum(axis=1)
    return trial_from_arrays(data[:, t_col], force, legs if len(force_cols) > 1 else None, source)


def read_text(path: str | Path, what: str = "force-plate file") -> str:
    """The text of a trial file; one-line InputError if it is missing or unreadable."""
    path = Path(path)
    try:
        if not path.exists():
            raise InputError(f"{path}: {what} does not exist")
        if path.is_dir():
            raise InputError(f"{path}: is a folder, expected a {what} (CSV)")
        with path.open("rb") as stream:
            data = stream.read(MAX_TRIAL_BYTES + 1)
    except OSError as err:
        raise InputError(f"{path}: cannot read the {what} ({err.strerror or err})") from None
    if len(data) > MAX_TRIAL_BYTES:
        raise InputError(f"{path}: larger than {MAX_TRIAL_BYTES >> 20} MB, not a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (CSV), expected a {what}") from None


def read_trial(path: str | Path) -> ForcePlateTrial:
    """Read a trial file: a C3D file's force platforms (``.c3d``,
    :func:`drake_jump.analysis.c3d.read_c3d`) or a CSV (:func:`parse_trial`); one-line
    InputError if it is missing, unreadable or malformed."""
    if Path(path).suffix.lower() == ".c3d":
        return read_c3d_trial(path)
    return parse_trial(read_text(path), str(path))


# ----------------------------------------------------------------------------- joint angles


def is_joint_angle_text(text: str) -> bool:
    """Whether a trial file's header names ankle, knee and hip columns."""
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        names = [_column_name(c) for c in _split(line)]
        return all(any(n.startswith(j) for n in names) for j in JOINT_COLUMNS)
    return False


def parse_joint_angles(text: str, source: str = "joint angles") -> JointAngleTrial:
    """Joint angles from a CSV with a header: a time column (s) and columns named ankle,
    knee and hip (deg, anatomical: 180 = extended). One-line InputError naming ``source``."""
    header, data = _table(text, source)
    if header is None:
        raise InputError(f"{source}: joint angles need a header (time, ankle, knee, hip)")
    names = [_column_name(c) for c in header]
    time_cols = [i for i, n in enumerate(names) if n in TIME_NAMES]
    if not time_cols:
        raise InputError(f"{source}: no time column (the header has {', '.join(header)})")
    cols = []
    for joint in JOINT_COLUMNS:
        found = [i for i, n in enumerate(names) if n.startswith(joint)]
        if not found:
            raise InputError(f"{source}: no {joint} column (the header has {', '.join(header)})")
        cols.append(found[0])
    checked = trial_from_arrays(data[:, time_cols[0]], data[:, cols[0]], source=source)
    return JointAngleTrial(checked.time, data[:, cols], source)


def read_joint_angles(path: str | Path) -> JointAngleTrial:
    """Read a joint-angle file (:func:`parse_joint_angles`), or the angles from a C3D
    file's markers (``.c3d``, :func:`drake_jump.analysis.c3d.read_c3d_angles`)."""
    if Path(path).suffix.lower() == ".c3d":
        return read_c3d_angles(path)
    return parse_joint_angles(read_text(path, "joint-angle file"), str(path))


def joint_angle_figure(
    simulated: Mapping[str, SimulationResult],
    measured: Mapping[str, tuple[JointAngleTrial, float]],
    before_s: float = 0.6,
) -> Figure:
    """Anatomical ankle, knee and hip angles (deg) against time relative to take-off:
    simulated (solid) and measured (dashed; ``{name: (angles, take-off time s on the
    file's clock)}``)."""
    fig = Figure(figsize=(11, 3.6), layout="constrained")
    axes = fig.subplots(1, 3, sharex=True)
    k = 0
    for name, r in simulated.items():
        t = r.time - r.time[-1]
        for j, ax in enumerate(axes):
            ax.plot(
                t,
                np.degrees(r.joint_angles[:, j]),
                color=f"C{k % 10}",
                lw=1.8,
                label=f"{name} (simulated)",
            )
        k += 1
    for name, (trial, takeoff) in measured.items():
        t = trial.time - takeoff
        keep = (t >= -before_s) & (t <= 0.1)
        for j, ax in enumerate(axes):
            ax.plot(
                t[keep],
                trial.angles_deg[keep, j],
                color=f"C{k % 10}",
                lw=1.0,
                ls="--",
                label=f"{name} (measured)",
            )
        k += 1
    for joint, ax in zip(JOINT_COLUMNS, axes, strict=True):
        ax.set_title(joint)
        ax.set_xlabel("time relative to take-off (s)")
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.set_xlim(-before_s, 0.1)
    axes[0].set_ylabel("anatomical angle (deg, 180 = extended)")
    axes[0].legend(fontsize=8, loc="upper left")
    return fig


def trial_text(trial: ForcePlateTrial, comment: str = "") -> str:
    """CSV text of a trial: ``time_s,fz_n`` or, with two plates, ``time_s,fz_left_n,fz_right_n``
    (time to the microsecond, force to the millinewton), after ``#`` comment lines."""
    buf = io.StringIO()
    for line in comment.splitlines():
        buf.write(f"# {line}\n")
    if trial.legs is not None and trial.legs.shape[1] == 2:
        buf.write("time_s,fz_left_n,fz_right_n\n")
        for t, (a, b) in zip(trial.time, trial.legs, strict=True):
            buf.write(f"{t:.6f},{a:.3f},{b:.3f}\n")
    else:
        buf.write("time_s,fz_n\n")
        for t, f in zip(trial.time, trial.force, strict=True):
            buf.write(f"{t:.6f},{f:.3f}\n")
    return buf.getvalue()


def write_trial(trial: ForcePlateTrial, path: str | Path, comment: str = "") -> Path:
    """Write :func:`trial_text` to ``path`` atomically; the path."""
    atomic_write_text(path, trial_text(trial, comment))
    return Path(path)


# ----------------------------------------------------------------------------- simulated


@dataclass(frozen=True)
class SimulatedTrial:
    """A simulated jump as a force-plate trial, with the truth to check metrics against."""

    trial: ForcePlateTrial
    takeoff_time_s: float
    """The simulation's take-off, on the trial's time axis (0 = start of the push-off)."""
    takeoff_index: int
    """The first sample at or after take-off (the first in flight)."""
    rise_after_takeoff_m: float
    """The simulation's CM rise from take-off to apex, v_TO^2 / (2 g), m."""
    body_mass_kg: float


def vertical_grf(result: SimulationResult) -> np.ndarray:
    """The simulated vertical force of the floor on the body (toe plus heel), N, (n,)."""
    force = result.ground_reaction_force[:, 1].copy()
    if result.heel_force is not None:
        force += result.heel_force[:, 1]
    return force


def simulated_trial(
    result: SimulationResult,
    rate_hz: float = 1000.0,
    quiet_s: float = 1.0,
    landing: bool = True,
    after_s: float = 0.5,
    both_legs: bool = False,
    noise_n: float = 0.0,
    seed: int = 0,
    landing_duration_s: float = 0.25,
) -> SimulatedTrial:
    """The simulated jump sampled like a force plate at ``rate_hz``: ``quiet_s`` of quiet
    standing at body weight M g before t = 0, the push-off (the simulated vertical GRF,
    linear between the integrator's samples), flight (0 N) for 2 v_TO / g and, with
    ``landing``, a landing (a smooth rise from 0 whose impulse stops the body, over
    ``landing_duration_s``) and ``after_s`` of standing; else the trial ends
    ``after_s`` into the flight. ``both_legs``: two plates, each half the force (the
    model lumps the legs). ``noise_n``: Gaussian noise of that standard deviation on
    every sample (per plate), seeded."""
    if not MIN_SAMPLE_RATE_HZ <= rate_hz <= MAX_SAMPLE_RATE_HZ:
        raise InputError(
            f"sampling rate: must lie in {MIN_SAMPLE_RATE_HZ:g}-{MAX_SAMPLE_RATE_HZ:g} Hz, "
            f"got {rate_hz!r}"
        )
    if not (math.isfinite(landing_duration_s) and landing_duration_s > 0):
        raise InputError(f"landing duration: must be > 0, got {landing_duration_s!r}")
    for value, what in ((quiet_s, "quiet standing"), (after_s, "time after"), (noise_n, "noise")):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{what}: must be >= 0, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: must be an integer >= 0, got {seed!r}")
    if noise_n > MAX_FORCE_N:
        raise InputError(f"noise: must be at most {MAX_FORCE_N:g} N, got {noise_n!r}")
    mass = float(result.total_mass)
    weight = mass * GRAVITY
    t_to = float(result.time[-1])
    v_to = max(float(result.cm_velocity[-1, 1]), 0.0)
    flight = 2.0 * v_to / GRAVITY
    end = t_to + flight + (landing_duration_s + after_s if landing else after_s)
    samples = (quiet_s + end) * rate_hz
    if samples > MAX_TRIAL_SAMPLES:
        raise InputError(
            f"the trial would have {samples:.3g} samples ({quiet_s:g} s of quiet standing and "
            f"{end:.3g} s of jump at {rate_hz:g} Hz), more than {MAX_TRIAL_SAMPLES:g}"
        )
    dt = 1.0 / rate_hz
    first = -round(quiet_s * rate_hz)
    last = math.ceil(end * rate_hz)
    time = np.arange(first, last + 1) * dt
    force = np.zeros_like(time)
    force[time < 0] = weight
    push = (time >= 0) & (time < t_to)
    force[push] = np.interp(time[push], result.time, vertical_grf(result))
    if landing:
        tau = time - (t_to + flight)
        during = (tau >= 0) & (tau < landing_duration_s)
        d = landing_duration_s
        # impulse of (F - BW) over the landing equals m v_TO (the body comes to rest)
        amplitude = (mass * v_to + weight * d / 2) * math.pi / (2 * d)
        phase = math.pi * tau[during] / d
        force[during] = weight * (1 - np.cos(phase)) / 2 + amplitude * np.sin(phase)
        force[tau >= landing_duration_s] = weight
    legs = None
    if both_legs:
        legs = np.column_stack([force / 2, force / 2])
    rng = np.random.default_rng(seed)
    if noise_n > 0:
        if legs is not None:
            legs = legs + rng.normal(0.0, noise_n, legs.shape)
            force = legs.sum(axis=1)
        else:
            force = force + rng.normal(0.0, noise_n, force.shape)
    trial = trial_from_arrays(time, force, legs, f"simulated {result.model}")
    return SimulatedTrial(
        trial=trial,
        takeoff_time_s=t_to,
        takeoff_index=int(np.searchsorted(time, t_to, side="left")),
        rise_after_takeoff_m=v_to**2 / (2 * GRAVITY),
        body_mass_kg=mass,
    )


# ----------------------------------------------------------------------------- metrics


@dataclass(frozen=True)
class JumpMetrics:
    """The standard metrics of a jump on a force plate (see the module docstring)."""

    body_weight_n: float
    body_mass_kg: float
    quiet_sd_n: float
    """Standard deviation of the force in the quiet phase, N."""
    onset_time_s: float
    takeoff_time_s: float
    takeoff_index: int
    """The first sample at or after the take-off instant (the first in flight)."""
    landing_time_s: float | None
    flight_time_s: float | None
    takeoff_velocity_m_s: float
    jump_height_impulse_m: float
    """v_TO^2 / (2 g): the CM's rise from take-off to the apex."""
    jump_height_flight_m: float | None
    """g T^2 / 8 from the flight time T."""
    peak_force_n: float
    peak_force_bw: float
    time_to_takeoff_s: float
    peak_power_w: float
    net_impulse_ns: float
    pushoff_cm_rise_m: float
    """CM displacement from the onset to take-off, m."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class TrialAnalysis:
    """A trial with its metrics and the CM velocity and power of its push-off."""

    trial: ForcePlateTrial
    metrics: JumpMetrics
    velocity: np.ndarray
    """CM velocity, m/s, at the samples from ``start_index`` to the last before take-off."""
    power: np.ndarray
    """F v, W, at the same samples."""
    start_index: int
    """The sample the integration starts from (the last of the quiet phase)."""
    onset_index: int


def analyse_trial(
    trial: ForcePlateTrial,
    body_mass: float | None = None,
    quiet_phase: tuple[float, float] | None = None,
    flight_threshold: float | None = None,
) -> TrialAnalysis:
    """The metrics of a squat jump on a force plate (the module docstring gives the
    method). ``quiet_phase`` (t0, t1) in s: where the subject stands still (default the
    first :data:`QUIET_PHASE_S`, extended towards the onset, see above). One-line
    InputError for a trial that has no quiet phase, no movement, or never leaves the
    plate."""
    t, f, where = trial.time, trial.force, trial.source or "trial"
    rate = trial.sample_rate
    if not rate >= MIN_SAMPLE_RATE_HZ:
        raise InputError(
            f"{where}: sampled at {rate:.4g} Hz, below the {MIN_SAMPLE_RATE_HZ:g} Hz this "
            "analysis needs (the take-off falls between samples; at 100 Hz the jump height "
            "is some 2 % low, at 10 Hz a third of it)"
        )
    if flight_threshold is not None and not (
        math.isfinite(flight_threshold) and flight_threshold > 0
    ):
        raise InputError(f"flight threshold: must be > 0 N, got {flight_threshold!r}")
    t0, t1 = (t[0], t[0] + QUIET_PHASE_S) if quiet_phase is None else quiet_phase
    if not t1 > t0:
        raise InputError(f"quiet phase {t0:g}-{t1:g} s: its end must come after its start")
    quiet, weight, sd = _quiet_phase(t, f, t0, t1, where)
    crossing, threshold = _movement(t, f, quiet, weight, sd, where)
    if quiet_phase is None:  # the quiet phase extended towards the movement
        t_end = min(t[0] + QUIET_LONGEST_S, t[crossing] - ONSET_BACKUP_S - QUIET_MARGIN_S)
        if t_end > t1:
            quiet, weight, sd = _quiet_phase(t, f, t0, t_end, where)
            crossing, threshold = _movement(t, f, quiet, weight, sd, where)
    if body_mass is None:
        mass = weight / GRAVITY
    elif math.isfinite(body_mass) and body_mass > 0:
        mass = float(body_mass)
        low, high = BODY_MASS_RANGE_KG
        if not low <= mass <= high:
            raise InputError(
                f"body mass: must lie in {low:g}-{high:g} kg (a child of 1.0 m to the "
                f"heaviest athletes), got {mass:g}"
            )
    else:
        raise InputError(f"body mass: must be > 0 kg, got {body_mass!r}")
    last_quiet = int(np.flatnonzero(quiet)[-1])
    half_step = 0.5 * float(np.median(np.diff(t)))  # the sample nearest 30 ms before
    onset = int(np.searchsorted(t, t[crossing] - ONSET_BACKUP_S - half_step, side="left"))
    if flight_threshold is None:
        flight_threshold = max(FLIGHT_THRESHOLD_N, ONSET_SD * sd)
    run = max(2, round(MIN_PHASE_S / float(np.median(np.diff(t)))))
    below = _runs(f[crossing:] < flight_threshold, run)
    if below.size == 0:
        raise InputError(
            f"{where}: the trial never leaves the plate (the force never falls below "
            f"{flight_threshold:g} N after the onset at {t[onset]:.3f} s)"
        )
    k = crossing + int(below[0])  # the first sample of the run in flight
    above = _runs(f[k:] > flight_threshold, run)
    j = k + int(above[0]) if above.size else None  # the first of the run on the plate again
    middle = t.size if j is None else (k + j) // 2  # the middle of the flight
    # take-off: the zero of a line falling to zero force, zero after (a hinge) fitted to
    # the samples from the last two above the fit level to the middle of the flight
    level = FIT_LEVEL_BW * weight
    on_plate = np.flatnonzero(f[crossing:k] > level)
    a = crossing + (int(on_plate[-1]) if on_plate.size else 0) - 1
    t_to = _hinge_zero(t[a:middle], f[a:middle])
    q = int(np.searchsorted(t, t_to, side="left")) - 1  # the last sample before take-off
    # CM velocity from rest at the end of the quiet phase (the body is still there, so
    # no impulse before the detected onset is missed), to the last sample before
    # take-off, then to take-off with the force falling linearly to zero
    acc = (f - weight) / mass
    seg = slice(last_quiet, q + 1)
    dt = np.diff(t[seg])
    velocity = np.concatenate([[0.0], np.cumsum((acc[seg][1:] + acc[seg][:-1]) / 2 * dt)])
    a_to = -weight / mass
    v_to = float(velocity[-1] + (acc[q] + a_to) / 2 * (t_to - t[q]))
    rise = float(
        np.sum((velocity[1:] + velocity[:-1]) / 2 * dt) + (velocity[-1] + v_to) / 2 * (t_to - t[q])
    )
    power = f[seg] * velocity
    # landing: the same fit, mirrored in time, from the middle of the flight to the first
    # two samples above the fit level
    landing_time = None
    if j is not None:
        on_plate = np.flatnonzero(f[j:] > level)
        c = j + int(on_plate[0]) + 1 if on_plate.size else t.size
        if c < t.size:
            back = slice(c, middle - 1, -1)
            landing_time = -_hinge_zero(-t[back], f[back])
    flight = None if landing_time is None else landing_time - t_to
    metrics = JumpMetrics(
        body_weight_n=weight,
        body_mass_kg=mass,
        quiet_sd_n=sd,
        onset_time_s=float(t[onset]),
        takeoff_time_s=float(t_to),
        takeoff_index=int(np.searchsorted(t, t_to)),
        landing_time_s=landing_time,
        flight_time_s=flight,
        takeoff_velocity_m_s=v_to,
        jump_height_impulse_m=max(v_to, 0.0) ** 2 / (2 * GRAVITY),
        jump_height_flight_m=None if flight is None else GRAVITY * flight**2 / 8,
        peak_force_n=float(np.max(f[onset : q + 1])),
        peak_force_bw=float(np.max(f[onset : q + 1]) / weight),
        time_to_takeoff_s=float(t_to - t[onset]),
        peak_power_w=float(np.max(power)),
        net_impulse_ns=mass * v_to,
        pushoff_cm_rise_m=rise,
    )
    return TrialAnalysis(trial, metrics, velocity, power, last_quiet, onset)


def _quiet_phase(
    t: np.ndarray, f: np.ndarray, t0: float, t1: float, where: str
) -> tuple[np.ndarray, float, float]:
    """(samples, mean force N, SD N) of the quiet phase t0-t1, checked."""
    quiet = (t >= t0) & (t <= t1)
    if np.count_nonzero(quiet) < 5:
        raise InputError(f"{where}: fewer than 5 samples in the quiet phase {t0:g}-{t1:g} s")
    weight, sd = float(np.mean(f[quiet])), float(np.std(f[quiet]))
    if weight <= FLIGHT_THRESHOLD_N:
        raise InputError(
            f"{where}: the mean force of the quiet phase {t0:g}-{t1:g} s is {weight:.1f} N: "
            f"nobody stands on the plate"
        )
    if sd > QUIET_MAX_VARIATION * weight:
        raise InputError(
            f"{where}: no quiet standing in {t0:g}-{t1:g} s (force SD {sd:.1f} N, more than "
            f"{QUIET_MAX_VARIATION:.1%} of its mean {weight:.0f} N); give the quiet phase"
        )
    return quiet, weight, sd


def _movement(
    t: np.ndarray, f: np.ndarray, quiet: np.ndarray, weight: float, sd: float, where: str
) -> tuple[int, float]:
    """(first sample after the quiet phase off body weight by the threshold, threshold N)."""
    last_quiet = int(np.flatnonzero(quiet)[-1])
    threshold = max(ONSET_SD * sd, ONSET_MIN_FRACTION * weight)
    moving = np.flatnonzero(np.abs(f[last_quiet + 1 :] - weight) > threshold)
    if moving.size == 0:
        raise InputError(
            f"{where}: no movement after the quiet phase (the force stays at body weight)"
        )
    return last_quiet + 1 + int(moving[0]), threshold


def _runs(flags: np.ndarray, length: int) -> np.ndarray:
    """Indices where ``flags`` starts a run of at least ``length`` True values."""
    if flags.size < length:
        return np.flatnonzero(flags[:1] & False)
    window = np.convolve(flags.astype(int), np.ones(length, dtype=int), mode="valid")
    return np.flatnonzero(window == length)


def _hinge_zero(t: np.ndarray, f: np.ndarray) -> float:
    """The instant t_c of the least-squares hinge through the samples (t, f): a line
    falling to zero force at t_c, zero after; t_c between ``t[1]`` and ``t[-1]`` (at
    least two samples on the line). ``t`` increasing, the first samples on the plate
    and the last ones in flight.

    For each interval [t_j, t_j+1] the hinge with its zero there is the least-squares
    line through the samples 0..j (if its zero does fall there), for each sample m the
    line through the samples 0..m-1 with its zero at t_m; the hinge is the one of these
    with the least sum of squares (of the samples after the zero: their force)."""
    origin = float(t[0])
    t = t - origin  # sums of powers of t without cancellation
    n = np.arange(1, t.size + 1)
    st, stt = np.cumsum(t), np.cumsum(t * t)
    sf, stf, sff = np.cumsum(f), np.cumsum(t * f), np.cumsum(f * f)
    after = sff[-1] - sff  # sum of f^2 over the samples after each one
    # the zero between samples j and j + 1 (j = 1 .. size - 2)
    i = np.arange(1, t.size - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = (n[i] * stf[i] - st[i] * sf[i]) / (n[i] * stt[i] - st[i] ** 2)
        alpha = (sf[i] - beta * st[i]) / n[i]
        zero = -alpha / beta
    inside = (beta < 0) & (zero >= t[i]) & (zero <= t[i + 1])
    costs = [sff[i] - alpha * sf[i] - beta * stf[i] + after[i]]
    zeros = [np.where(inside, zero, np.nan)]
    # the zero on sample m (m = 1 .. size - 1): the line s (t_m - t) through 0 .. m - 1
    m = np.arange(1, t.size)
    fd = t[m] * sf[m - 1] - stf[m - 1]
    dd = t[m] ** 2 * n[m - 1] - 2 * t[m] * st[m - 1] + stt[m - 1]
    costs.append(sff[m - 1] - np.where(fd > 0, fd**2 / dd, 0.0) + after[m - 1])
    zeros.append(np.where(fd > 0, t[m], np.nan))
    cost, zero = np.concatenate(costs), np.concatenate(zeros)
    valid = np.flatnonzero(np.isfinite(zero))
    if valid.size == 0:  # no falling line: the last sample
        return float(t[-1] + origin)
    return float(zero[valid[np.argmin(cost[valid])]] + origin)


# ----------------------------------------------------------------------------- tables, figure

METRIC_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("body_mass_kg", "body mass (kg)", "{:.1f}"),
    ("jump_height_impulse_m", "height, impulse (m)", "{:.4f}"),
    ("jump_height_flight_m", "height, flight time (m)", "{:.4f}"),
    ("takeoff_velocity_m_s", "take-off velocity (m/s)", "{:.3f}"),
    ("peak_force_n", "peak force (N)", "{:.0f}"),
    ("peak_force_bw", "peak force (BW)", "{:.2f}"),
    ("time_to_takeoff_s", "onset to take-off (s)", "{:.3f}"),
    ("peak_power_w", "peak power (W)", "{:.0f}"),
    ("net_impulse_ns", "net impulse (N s)", "{:.1f}"),
    ("pushoff_cm_rise_m", "push-off CM rise (m)", "{:.3f}"),
    ("flight_time_s", "flight time (s)", "{:.3f}"),
)
"""Columns of the metrics tables: (JumpMetrics field, label, format)."""


METRICS_NOTE = (
    "The same method for both kinds (drake_jump.analysis.forceplate): body weight from "
    "quiet standing, velocity by integrating (F - BW) / m, heights as the CM's rise "
    "from take-off to the apex (impulse: v_TO^2 / 2g; flight time: g T^2 / 8). A "
    "simulated jump is its vertical GRF sampled at 1 kHz after 1 s of quiet standing "
    "at M g, with a landing, without noise."
)


def metrics_table(rows: Mapping[str, tuple[str, JumpMetrics]]) -> Table:
    """``forceplate``: one row per trial ``{name: (kind, metrics)}`` (kind: simulated or
    measured), the columns of :data:`METRIC_COLUMNS` (shown by their labels, the CSV
    headed by their keys), numbers at full precision in its CSV."""
    columns = (
        Column("trial"),
        Column("kind"),
        *(Column(label, format=spec.format, key=key) for key, label, spec in METRIC_COLUMNS),
    )
    body = []
    for name, (kind, m) in rows.items():
        values = m.to_dict()
        body.append([name, kind, *(values[key] for key, _, _ in METRIC_COLUMNS)])
    return Table(
        "forceplate",
        "Force-plate metrics of each trial (the unit ends each column's name: m, s, N, W, "
        "kg; `_bw` in body weights, `_ns` N s, `_m_s` m/s).",
        columns,
        body,
        notes=(METRICS_NOTE,),
    )


def forceplate_figure(
    simulated: Mapping[str, SimulationResult],
    measured: Mapping[str, TrialAnalysis],
    before_s: float = 0.6,
    after_s: float = 0.1,
) -> Figure:
    """Vertical GRF (N and body weights) of simulated jumps and measured trials against
    time relative to take-off, overlaid."""
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_n, ax_bw = fig.subplots(1, 2, sharex=True)
    k = 0
    for name, r in simulated.items():
        weight = r.total_mass * GRAVITY
        t = np.concatenate([[-before_s], r.time - r.time[-1], [after_s]])
        grf = np.concatenate([[weight], vertical_grf(r), [0.0]])
        t[0] = min(t[0], t[1])
        for ax, scale in ((ax_n, 1.0), (ax_bw, 1.0 / weight)):
            ax.plot(t, grf * scale, color=f"C{k % 10}", lw=1.8, label=f"{name} (simulated)")
        k += 1
    for name, a in measured.items():
        m = a.metrics
        t = a.trial.time - m.takeoff_time_s
        keep = (t >= -before_s) & (t <= after_s)
        for ax, scale in ((ax_n, 1.0), (ax_bw, 1.0 / m.body_weight_n)):
            ax.plot(
                t[keep],
                a.trial.force[keep] * scale,
                color=f"C{k % 10}",
                lw=1.0,
                ls="--",
                label=f"{name} (measured)",
            )
        k += 1
    ax_n.set_ylabel("vertical GRF (N)")
    ax_bw.set_ylabel("vertical GRF (body weights)")
    for ax in (ax_n, ax_bw):
        ax.set_xlabel("time relative to take-off (s)")
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.set_xlim(-before_s, after_s)
    ax_n.legend(fontsize=8, loc="upper left")
    fig.suptitle("Vertical ground reaction force, simulated and measured, aligned at take-off")
    return fig


def simulated_metrics(result: SimulationResult, rate_hz: float = 1000.0) -> JumpMetrics:
    """The metrics of a simulated jump by the force-plate method, on its trial
    (:func:`simulated_trial`: quiet standing, push-off, flight, landing; no noise)."""
    return analyse_trial(simulated_trial(result, rate_hz=rate_hz).trial).metrics
