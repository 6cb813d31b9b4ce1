"""Force-plate trials (drake_jump.analysis.forceplate, drake-jump forceplate): the metrics on
analytic trials, on synthetic trials made from the model's own GRF, and bad input."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import drake_jump
from drake_jump.analysis.forceplate import (
    analyse_trial,
    parse_joint_angles,
    parse_trial,
    read_trial,
    simulated_trial,
    trial_from_arrays,
    write_trial,
)
from drake_jump.analysis.results import save_result
from drake_jump.cli.main import main
from drake_jump.model.skeleton import GRAVITY
from drake_jump.util.errors import InputError

from .conftest import DATA

RATE = 1000.0
DT = 1.0 / RATE
WEIGHT = 800.0
NET = 1600.0  # N above body weight while the force is held
RAMP_UP, HOLD_END, RAMP_DOWN = 0.010, 0.300, 0.020
FLIGHT = 0.500
LANDING_SLOPE = 5.0e5  # N/s


def _analytic_force(t: np.ndarray) -> np.ndarray:
    """Quiet standing, a linear rise to BW + NET over RAMP_UP, held to HOLD_END, a linear
    fall to 0 over RAMP_DOWN, flight, and a linear landing: every kink on a sample."""
    takeoff = HOLD_END + RAMP_DOWN
    f = np.full_like(t, WEIGHT)
    up = (t > 0) & (t < RAMP_UP)
    f[up] = WEIGHT + NET * t[up] / RAMP_UP
    f[(t >= RAMP_UP) & (t <= HOLD_END)] = WEIGHT + NET
    down = (t > HOLD_END) & (t < takeoff)
    f[down] = (WEIGHT + NET) * (takeoff - t[down]) / RAMP_DOWN
    f[(t >= takeoff) & (t <= takeoff + FLIGHT)] = 0.0
    land = t > takeoff + FLIGHT
    f[land] = np.minimum(LANDING_SLOPE * (t[land] - takeoff - FLIGHT), 2.0 * WEIGHT)
    return f


def _analytic_trial() -> tuple[np.ndarray, np.ndarray]:
    t = np.round(np.arange(-1.0, 1.2 + DT / 2, DT), 9)
    return t, _analytic_force(t)


def test_metrics_of_an_analytic_trial():
    t, f = _analytic_trial()
    m = analyse_trial(trial_from_arrays(t, f)).metrics
    mass = WEIGHT / GRAVITY
    takeoff = HOLD_END + RAMP_DOWN
    # impulse of (F - BW): the rise, the held net force, the fall to zero
    impulse = NET * RAMP_UP / 2 + NET * (HOLD_END - RAMP_UP) + ((NET - WEIGHT) / 2) * RAMP_DOWN
    v = impulse / mass
    assert m.body_weight_n == pytest.approx(WEIGHT, rel=1e-12)
    assert m.body_mass_kg == pytest.approx(mass, rel=1e-12)
    assert m.takeoff_time_s == pytest.approx(takeoff, abs=1e-12)
    assert m.takeoff_index == round((takeoff + 1.0) * RATE)
    assert m.net_impulse_ns == pytest.approx(impulse, rel=1e-10)
    assert m.takeoff_velocity_m_s == pytest.approx(v, rel=1e-10)
    assert m.jump_height_impulse_m == pytest.approx(v**2 / (2 * GRAVITY), rel=1e-10)
    assert m.landing_time_s == pytest.approx(takeoff + FLIGHT, abs=1e-12)
    assert m.flight_time_s == pytest.approx(FLIGHT, abs=1e-12)
    assert m.jump_height_flight_m == pytest.approx(GRAVITY * FLIGHT**2 / 8, rel=1e-10)
    assert m.peak_force_n == pytest.approx(WEIGHT + NET)
    assert m.peak_force_bw == pytest.approx((WEIGHT + NET) / WEIGHT)
    # peak power where the held force ends (it falls faster than v grows after)
    v_hold_end = NET * (HOLD_END - RAMP_UP / 2) / mass
    assert m.peak_power_w == pytest.approx((WEIGHT + NET) * v_hold_end, rel=1e-10)
    # onset: the first sample 1 % of BW above it (the first of the rise), 30 ms earlier
    assert m.onset_time_s == pytest.approx(DT - 0.030, abs=1e-12)
    assert m.time_to_takeoff_s == pytest.approx(takeoff - (DT - 0.030), abs=1e-12)
    # the CM's rise during the push-off: the integral of v (quadratic in the ramps)
    a = NET / mass
    rise = (
        a * RAMP_UP**2 / 6  # the rise: v = a t^2 / (2 RAMP_UP)
        + (a * RAMP_UP / 2) * (HOLD_END - RAMP_UP)
        + a * (HOLD_END - RAMP_UP) ** 2 / 2
    )
    v_b = v_hold_end
    # the fall: acceleration (NET - (WEIGHT + NET) s / RAMP_DOWN) / m, s in [0, RAMP_DOWN]
    s = RAMP_DOWN
    rise += v_b * s + (NET * s**2 / 2 - (WEIGHT + NET) * s**3 / (6 * RAMP_DOWN)) / mass
    assert m.pushoff_cm_rise_m == pytest.approx(rise, abs=2e-6)


def test_a_given_body_mass_scales_velocity():
    t, f = _analytic_trial()
    own = analyse_trial(trial_from_arrays(t, f)).metrics
    heavier = analyse_trial(trial_from_arrays(t, f), body_mass=2 * WEIGHT / GRAVITY).metrics
    assert heavier.takeoff_velocity_m_s == pytest.approx(own.takeoff_velocity_m_s / 2)
    assert heavier.net_impulse_ns == pytest.approx(own.net_impulse_ns)


# a squat jump's force, piecewise linear: quiet standing at BW, a rise to 2 BW over 10 ms,
# held to FALL_START, then a linear fall to zero at a given rate (its zero, the take-off,
# anywhere between samples), 0.5 s of flight and a landing to 2 BW over 16 ms (at 500 Hz
# too, its first two samples above 10 % BW on the rise, as the fit needs); the fall
# adds no net impulse (a linear fall from 2 BW), so v_TO = BW (FALL_START - 5 ms) / m
# (2.54 m/s, a height of 0.329 m) whatever the fall rate
FALL_PEAK = 2.0 * WEIGHT
FALL_START = 0.260
FALL_RATES = {
    "120 kN/s (fast)": 120.0e3,
    "8.2 kN/s": 8.2e3,
    "5.5 kN/s": 5.5e3,
    "4.1 kN/s": 4.1e3,
    "1 kN/s": 1.0e3,
    "0.3 kN/s (very slow, a 5.3 s fall)": 0.3e3,
}
"""Fall rates of the final unloading, N/s (the old take-off, clamped to two samples after
the last above 20 N, was early below about 20 N per sample)."""


def _falling_trial(
    fall_rate: float, rate: float = RATE, noise: float = 0.0, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(time, force, take-off instant, jump height v_TO^2 / 2g) of the trial above."""
    dt = 1.0 / rate
    takeoff = FALL_START + FALL_PEAK / fall_rate
    t = np.arange(round(-1.0 * rate), round((takeoff + FLIGHT + 0.5) * rate) + 1) * dt
    landing = takeoff + FLIGHT
    knots = [t[0], 0.0, RAMP_UP, FALL_START, takeoff, landing, landing + 0.016]
    f = np.interp(t, knots, [WEIGHT, WEIGHT, FALL_PEAK, FALL_PEAK, 0.0, 0.0, FALL_PEAK])
    if noise:
        f = f + np.random.default_rng(seed).normal(0.0, noise, f.shape)
    net = FALL_PEAK - WEIGHT
    v = (net * RAMP_UP / 2 + net * (FALL_START - RAMP_UP)) / (WEIGHT / GRAVITY)
    return t, f, takeoff, v**2 / (2 * GRAVITY)


@pytest.mark.parametrize("rate", [500.0, 1000.0, 2000.0])
@pytest.mark.parametrize("fall", sorted(FALL_RATES))
def test_takeoff_of_a_linear_fall_is_exact_at_any_fall_rate(fall, rate):
    t, f, takeoff, height = _falling_trial(FALL_RATES[fall], rate)
    m = analyse_trial(trial_from_arrays(t, f)).metrics
    # exact by construction up to rounding: the hinge fit and the trapezoid rule are exact
    # for a force linear between samples and falling linearly to zero; what is left is
    # the rounding of sums over up to 13,000 samples (2e-14 relative measured), so 1e-9
    assert m.takeoff_time_s == pytest.approx(takeoff, rel=1e-9)
    assert m.takeoff_index == np.searchsorted(t, takeoff)
    assert m.jump_height_impulse_m == pytest.approx(height, rel=1e-9)
    assert m.flight_time_s == pytest.approx(FLIGHT, rel=1e-9)
    assert m.jump_height_flight_m == pytest.approx(GRAVITY * FLIGHT**2 / 8, rel=1e-9)


@pytest.mark.parametrize("fall", ["8.2 kN/s", "5.5 kN/s", "4.1 kN/s", "1 kN/s"])
def test_noise_does_not_bias_the_takeoff_of_a_slow_fall(fall):
    """8 N of noise, 20 seeds: the mean height error within 4 standard errors of the mean
    of zero (the take-off clamped near the threshold crossing was 16-31 standard errors
    high: +10.1 mm at 8.2 kN/s, +81.2 mm at 1 kN/s; now within 1.9)."""
    errors = []
    for seed in range(20):
        t, f, _, height = _falling_trial(FALL_RATES[fall], noise=8.0, seed=seed)
        errors.append(analyse_trial(trial_from_arrays(t, f)).metrics.jump_height_impulse_m - height)
    standard_error = np.std(errors, ddof=1) / len(errors) ** 0.5  # 0.3-1.3 mm measured
    assert abs(np.mean(errors)) < 4 * standard_error


# ----------------------------------------------------------------------------- synthetic trials


@pytest.fixture(scope="module")
def jump(model, run_a_switch_times) -> drake_jump.SimulationResult:
    """Run A's switch times from the squat equilibrium (the static start)."""
    return drake_jump.simulate(model, run_a_switch_times)


ACCURACY = {
    # (rate Hz, noise per plate N, plates): (take-off sample off by at most, impulse and
    # flight-time height errors at most, mm): the README's table, measured on seeds 0-19
    (500, 0, 1): (0, 0.6, 0.25),  # no noise: the model's fall near take-off steepens
    # (concave), so the hinge through its last samples reaches zero late (+0.17 ms):
    # 0.54 and 0.21 mm measured
    (500, 8, 2): (0, 4.0, 1.6),  # 3.92 and 1.52 mm measured: the noise integrated over
    # the 1.3 s from the quiet phase to take-off (SD 1.45 mm)
    (1000, 0, 1): (0, 0.35, 0.15),  # no noise (see 500 Hz): 0.31 and 0.13 mm measured
    (1000, 4, 1): (1, 1.3, 0.55),  # 1.26 and 0.50 mm measured; the take-off (+0.19 ms on
    # average, see 500 Hz) is in the next sample for some seeds
    (1000, 8, 2): (1, 2.0, 1.1),  # 1.96 and 1.05 mm measured (SD 0.91 mm)
    (2000, 0, 1): (0, 0.12, 0.05),  # no noise (see 500 Hz): 0.11 and 0.04 mm measured
    (2000, 8, 2): (1, 1.5, 2.2),  # 1.49 and 2.17 mm measured
}
"""Accuracy of the force-plate method on synthetic trials made from run A's GRF."""


@pytest.mark.parametrize("row", sorted(ACCURACY), ids=lambda r: "{} Hz, {} N, {} plates".format(*r))
def test_metrics_of_synthetic_trials_from_the_simulated_grf(jump, row):
    rate, noise, plates = row
    index_bound, impulse_bound, flight_bound = ACCURACY[row]
    # the simulation's rise from take-off to apex (its rise_m counts from the initial CM)
    rise = jump.summary["apex_height_m"] - jump.summary["takeoff_cm_height_m"]
    pushoff = jump.summary["takeoff_cm_height_m"] - jump.summary["initial_cm_height_m"]
    index, impulse, flight, push = [], [], [], []
    for seed in range(20 if noise else 1):
        sim = simulated_trial(jump, rate_hz=rate, noise_n=noise, both_legs=plates == 2, seed=seed)
        assert sim.rise_after_takeoff_m == pytest.approx(rise, abs=1e-12)
        m = analyse_trial(sim.trial).metrics
        index.append(abs(m.takeoff_index - sim.takeoff_index))
        impulse.append(abs(m.jump_height_impulse_m - rise) * 1e3)
        flight.append(abs(m.jump_height_flight_m - rise) * 1e3)
        push.append(abs(m.pushoff_cm_rise_m - pushoff) * 1e3)
        # body weight: the mean of 0.5 s of noise, within 4 standard errors
        error_bound = 4 * noise * plates**0.5 / (0.5 * rate) ** 0.5 / GRAVITY
        assert abs(m.body_mass_kg - jump.total_mass) <= error_bound + 1e-9
        assert abs(m.takeoff_time_s - jump.summary["takeoff_time_s"]) < 1.0 / rate
    assert max(index) <= index_bound
    assert max(impulse) <= impulse_bound
    assert max(flight) <= flight_bound
    assert max(push) < 3.0  # up to 2.6 mm measured (1 kHz, 8 N, two plates)


def test_a_trial_without_landing_has_no_flight_height(jump):
    sim = simulated_trial(jump, landing=False, after_s=0.1)
    m = analyse_trial(sim.trial).metrics
    assert m.landing_time_s is None and m.jump_height_flight_m is None
    # the take-off fit runs to the trial's end instead of the flight's middle: the bound
    # of the trial with a landing (ACCURACY, 1 kHz without noise; 0.31 mm measured)
    bound = ACCURACY[1000, 0, 1][1] * 1e-3
    assert m.jump_height_impulse_m == pytest.approx(sim.rise_after_takeoff_m, abs=bound)


def test_files_round_trip_and_text_exports(tmp_path, jump):
    sim = simulated_trial(jump, both_legs=True, noise_n=2.0)
    path = write_trial(sim.trial, tmp_path / "trial.csv", "a comment\nover two lines")
    back = read_trial(path)
    np.testing.assert_allclose(back.time, sim.trial.time, atol=5e-7)
    np.testing.assert_allclose(back.force, sim.trial.force, atol=1.5e-3)
    assert back.legs.shape == (sim.trial.time.size, 2)
    # a tab-separated export with units, the plate's reaction sign (Vicon) and Fx, Fy
    t, f = _analytic_trial()
    text = "# exported from a C3D file\nTime (s)\tFx (N)\tFy (N)\tFz (N)\n" + "".join(
        f"{a:.4f}\t1.5\t-2.0\t{-b:.4f}\n" for a, b in zip(t, f, strict=True)
    )
    trial = parse_trial(text, "c3d.txt")
    np.testing.assert_allclose(trial.force, f, atol=1e-4)
    # no header: time and force
    plain = parse_trial("".join(f"{a} {b}\n" for a, b in zip(t, f, strict=True)), "plain")
    np.testing.assert_allclose(plain.force, f)


def test_forceplate_command(tmp_path, jump, capsys):
    result = save_result(jump, tmp_path / "jump.json")
    out = tmp_path / "trial.csv"
    assert main(["forceplate", str(result), "--export", str(out), "--both-legs"]) == 0
    assert out.read_text().startswith("# drake_jump simulated force-plate trial")
    assert main(["forceplate", str(out), "--json", str(tmp_path / "m.json")]) == 0
    metrics = json.loads((tmp_path / "m.json").read_text())
    rise = jump.summary["apex_height_m"] - jump.summary["takeoff_cm_height_m"]
    # written at 1 kHz on two plates without noise: as one (ACCURACY, 1 kHz, 0 N)
    assert abs(metrics["jump_height_impulse_m"] - rise) < ACCURACY[1000, 0, 1][1] * 1e-3
    assert "height, impulse (m)" in capsys.readouterr().out
    # with --json -, standard output is the JSON alone (no summary before it)
    assert main(["forceplate", str(out), "--json", "-"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert {k: v for k, v in printed.items() if k != "provenance"} == {
        k: v for k, v in metrics.items() if k != "provenance"
    }


# ----------------------------------------------------------------------------- bad input


def _csv(rows, header="time,fz") -> str:
    return header + "\n" + "".join(f"{a},{b}\n" for a, b in rows)


def _bad_trials() -> dict[str, tuple[str, str]]:
    """{case: (trial text, the part of its one-line error naming the problem)}."""
    t, f = _analytic_trial()
    rows = list(zip(t, f, strict=True))
    backwards = rows[:100] + [(rows[100][0] - 0.5, rows[100][1])] + rows[101:]
    standing = [(a, WEIGHT + (200.0 if a > 0 else 0.0)) for a, _ in rows]  # never leaves
    wobbly = [(a, WEIGHT + 100.0 * np.sin(40 * a)) for a, _ in rows]
    return {
        "no force column": (_csv(rows, header="time,fx"), "no vertical force column"),
        "no time column": (_csv(rows, header="frame,fz"), "no time column"),
        "time goes back": (_csv(backwards), "time does not increase at sample 100"),
        "never leaves the plate": (_csv(standing), "never leaves the plate"),
        "no quiet standing": (_csv(wobbly), "no quiet standing in"),
        "nobody on the plate": (_csv([(a, 0.0) for a, _ in rows]), "nobody stands on the plate"),
        "no movement": (_csv([(a, WEIGHT) for a, _ in rows]), "no movement after the quiet"),
        "too few samples": (_csv(rows[:5]), "a trial needs at least 10 samples, got 5"),
        "text in the data": (_csv(rows[:50]) + "oops,1\n", "line 52 is not a row of numbers"),
        "ragged rows": (_csv(rows[:50]) + "1.0,2.0,3.0\n", "line 52 has 3 values, expected 2"),
        "empty": ("", "no rows of numbers"),
    }


@pytest.mark.parametrize("case", sorted(_bad_trials()))
def test_bad_trials_are_one_line_errors(case, tmp_path, capsys):
    text, subject = _bad_trials()[case]
    path = tmp_path / "trial.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=re.escape(subject)) as err:
        analyse_trial(read_trial(path))
    assert "\n" not in str(err.value)
    assert main(["forceplate", str(path)]) == 2
    message = capsys.readouterr().err.strip()
    assert message.startswith("drake-jump forceplate: error:") and "\n" not in message
    assert subject in message


@pytest.mark.parametrize(
    ("extra", "subject"),
    [
        (
            ["--body-mass", "0"],
            "--body-mass: must lie in 12-300 kg (a child of 1.0 m to the heaviest athletes), got 0",
        ),
        (
            ["--body-mass", "-70"],
            "--body-mass: must lie in 12-300 kg (a child of 1.0 m to the heaviest athletes), "
            "got -70",
        ),
        (["--quiet-phase", "1"], "--quiet-phase: expected LO:HI in s, got '1'"),
        (["--threshold", "0"], "flight threshold: must be > 0 N, got 0.0"),
    ],
)
def test_bad_options_are_one_line_errors(extra, subject, tmp_path, capsys):
    t, f = _analytic_trial()
    path = tmp_path / "trial.csv"
    path.write_text(_csv(zip(t, f, strict=True)))
    assert main(["forceplate", str(path), *extra]) == 2
    message = capsys.readouterr().err.strip()
    assert "\n" not in message and subject in message


def test_missing_and_folder_are_one_line_errors(tmp_path, capsys):
    missing, folder = "force-plate file does not exist", "is a folder, expected"
    for path, subject in ((tmp_path / "none.csv", missing), (tmp_path, folder)):
        assert main(["forceplate", str(path)]) == 2
        message = capsys.readouterr().err.strip()
        assert "\n" not in message and f"{path}: {subject}" in message


# ----------------------------------------------------------------------------- the report


def test_report_shows_measured_beside_simulated(tmp_path, jump, capsys):
    result = save_result(jump, tmp_path / "jump.json")
    trial = tmp_path / "athlete.csv"
    write_trial(simulated_trial(jump, noise_n=4.0, seed=5).trial, trial)
    out = tmp_path / "report"
    argv = ["report", f"model={result}", f"measured={trial}", "--out", str(out)]
    options = ["--no-animation", "--no-replay", "--formats", "png", "--figures", "work"]
    assert main([*argv, *options]) == 0
    assert {"forceplate.csv", "forceplate.md", "forceplate.png"} <= {p.name for p in out.iterdir()}
    manifest = json.loads((out / "report.json").read_text())
    rows = manifest["forceplate"]
    assert {name: row["kind"] for name, row in rows.items()} == {
        "model": "simulated",
        "measured": "measured",
    }
    rise = jump.summary["apex_height_m"] - jump.summary["takeoff_cm_height_m"]
    # the model's trial at 1 kHz without noise, the measured one with 4 N (seed 5 of 0-19)
    bounds = {"model": ACCURACY[1000, 0, 1][1], "measured": ACCURACY[1000, 4, 1][1]}
    for name, row in rows.items():
        assert abs(row["jump_height_impulse_m"] - rise) < bounds[name] * 1e-3
    index = (out / "index.md").read_text()
    assert "## Measured beside simulated" in index and "![forceplate](forceplate.png)" in index
    assert "measured: " in capsys.readouterr().out
    # a bad trial is one line before anything is written
    bad = tmp_path / "bad.csv"
    bad.write_text("time,fx\n0,1\n")
    again = tmp_path / "again"
    assert main(["report", str(result), f"measured={bad}", "--out", str(again), *options]) == 2
    assert "no vertical force column" in capsys.readouterr().err
    assert not again.exists()


def test_the_shipped_synthetic_trial():
    """tests/data/subject_trial.csv (made by tests/data/subject_trial.py): its take-off
    sample and its heights against what its header states, at the bounds of the
    ACCURACY row (1 kHz, 4 N) whose noise is that of its two plates of 3 N (4.2 N)."""
    path = DATA / "subject_trial.csv"
    header = path.read_text().split("time_s")[0]
    takeoff = float(re.search(r"simulated take-off ([\d.]+) s", header).group(1))
    rise = float(re.search(r"rise from take-off to apex ([\d.]+) m", header).group(1))
    trial = read_trial(path)
    assert trial.legs.shape == (trial.time.size, 2)
    m = analyse_trial(trial).metrics
    first_in_flight = int(np.searchsorted(trial.time, takeoff))
    index_bound, impulse_bound, flight_bound = ACCURACY[1000, 4, 1]
    assert abs(m.takeoff_index - first_in_flight) <= index_bound  # 0 measured
    # the header's rise is to 0.005 mm; -0.32 and -0.06 mm measured
    assert abs(m.jump_height_impulse_m - rise) < impulse_bound * 1e-3
    assert abs(m.jump_height_flight_m - rise) < flight_bound * 1e-3


def test_report_overlays_measured_joint_angles(tmp_path, jump, capsys):
    result = save_result(jump, tmp_path / "jump.json")
    trial = tmp_path / "athlete.csv"
    sim = simulated_trial(jump, noise_n=2.0)
    write_trial(sim.trial, trial)
    # the joint angles on the force plate's clock (push-off from t = 0), 200 Hz
    t = np.arange(0.0, jump.time[-1], 0.005)
    angles = np.column_stack(
        [np.interp(t, jump.time, np.degrees(jump.joint_angles[:, j])) for j in range(3)]
    )
    path = tmp_path / "angles.csv"
    rows = "".join(f"{a},{b},{c},{d}\n" for a, (b, c, d) in zip(t, angles, strict=True))
    path.write_text("time,ankle,knee,hip\n" + rows)
    parsed = parse_joint_angles(path.read_text(), "angles")
    np.testing.assert_allclose(parsed.angles_deg, angles)
    out = tmp_path / "report"
    options = ["--no-animation", "--no-replay", "--formats", "png", "--figures", "work"]
    argv = ["report", str(result), f"athlete={trial}", f"angles={path}", "--out", str(out)]
    assert main([*argv, *options]) == 0
    assert (out / "joint_angles.png").is_file()
    assert "## Measured joint angles beside simulated" in (out / "index.md").read_text()
    assert "angles: " in capsys.readouterr().out
    # a joint-angle file without a hip column is one line
    path.write_text("time,ankle,knee\n" + "".join(f"{a},1,2\n" for a in t))
    with pytest.raises(InputError, match="no hip column"):
        parse_joint_angles(path.read_text(), "angles")
