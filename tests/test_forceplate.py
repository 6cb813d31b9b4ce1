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
from drake_jump.analysis.report import save_result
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


# ----------------------------------------------------------------------------- synthetic trials


@pytest.fixture(scope="module")
def jump(model, run_a_switch_times) -> drake_jump.SimulationResult:
    """Run A's switch times from the squat equilibrium (the static start)."""
    return drake_jump.simulate(model, run_a_switch_times)


@pytest.mark.parametrize("rate", [500.0, 1000.0, 2000.0])
@pytest.mark.parametrize(
    ("noise", "legs", "seed"), [(0.0, False, 0), (4.0, False, 1), (4.0, True, 2), (8.0, True, 3)]
)
def test_metrics_of_synthetic_trials_from_the_simulated_grf(jump, rate, noise, legs, seed):
    sim = simulated_trial(jump, rate_hz=rate, noise_n=noise, both_legs=legs, seed=seed)
    m = analyse_trial(sim.trial).metrics
    # the simulation's rise from take-off to apex (its rise_m counts from the initial CM)
    rise = jump.summary["apex_height_m"] - jump.summary["takeoff_cm_height_m"]
    assert sim.rise_after_takeoff_m == pytest.approx(rise, abs=1e-12)
    assert abs(m.takeoff_index - sim.takeoff_index) <= 1
    assert abs(m.jump_height_impulse_m - rise) < 0.005
    assert abs(m.jump_height_flight_m - rise) < 0.005
    # body weight: the mean of 0.5 s of noise, within 4 standard errors
    noise_total = noise * (2**0.5 if legs else 1.0)
    error_bound = 4 * noise_total / (0.5 * rate) ** 0.5 / GRAVITY
    assert abs(m.body_mass_kg - jump.total_mass) <= error_bound + 1e-9
    assert abs(m.takeoff_time_s - jump.summary["takeoff_time_s"]) < 1.0 / rate
    pushoff = jump.summary["takeoff_cm_height_m"] - jump.summary["initial_cm_height_m"]
    assert abs(m.pushoff_cm_rise_m - pushoff) < 0.005


def test_a_trial_without_landing_has_no_flight_height(jump):
    sim = simulated_trial(jump, landing=False, after_s=0.1)
    m = analyse_trial(sim.trial).metrics
    assert m.landing_time_s is None and m.jump_height_flight_m is None
    assert m.jump_height_impulse_m == pytest.approx(sim.rise_after_takeoff_m, abs=0.002)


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
    assert abs(metrics["jump_height_impulse_m"] - rise) < 0.005
    assert "height, impulse (m)" in capsys.readouterr().out


# ----------------------------------------------------------------------------- bad input


def _csv(rows, header="time,fz") -> str:
    return header + "\n" + "".join(f"{a},{b}\n" for a, b in rows)


def _bad_trials() -> dict[str, str]:
    t, f = _analytic_trial()
    rows = list(zip(t, f, strict=True))
    backwards = rows[:100] + [(rows[100][0] - 0.5, rows[100][1])] + rows[101:]
    standing = [(a, WEIGHT + (200.0 if a > 0 else 0.0)) for a, _ in rows]  # never leaves
    wobbly = [(a, WEIGHT + 100.0 * np.sin(40 * a)) for a, _ in rows]
    return {
        "no force column": _csv(rows, header="time,fx"),
        "no time column": _csv(rows, header="frame,fz"),
        "time goes back": _csv(backwards),
        "never leaves the plate": _csv(standing),
        "no quiet standing": _csv(wobbly),
        "nobody on the plate": _csv([(a, 0.0) for a, _ in rows]),
        "no movement": _csv([(a, WEIGHT) for a, _ in rows]),
        "too few samples": _csv(rows[:5]),
        "text in the data": _csv(rows[:50]) + "oops,1\n",
        "ragged rows": _csv(rows[:50]) + "1.0,2.0,3.0\n",
        "empty": "",
    }


@pytest.mark.parametrize("case", sorted(_bad_trials()))
def test_bad_trials_are_one_line_errors(case, tmp_path, capsys):
    path = tmp_path / "trial.csv"
    path.write_text(_bad_trials()[case])
    with pytest.raises(InputError) as err:
        analyse_trial(read_trial(path))
    assert "\n" not in str(err.value)
    assert main(["forceplate", str(path)]) == 2
    message = capsys.readouterr().err.strip()
    assert message.startswith("drake-jump forceplate: error:") and "\n" not in message


@pytest.mark.parametrize(
    "extra",
    [["--body-mass", "0"], ["--body-mass", "-70"], ["--quiet-phase", "1"], ["--threshold", "0"]],
)
def test_bad_options_are_one_line_errors(extra, tmp_path, capsys):
    t, f = _analytic_trial()
    path = tmp_path / "trial.csv"
    path.write_text(_csv(zip(t, f, strict=True)))
    assert main(["forceplate", str(path), *extra]) == 2
    assert "\n" not in capsys.readouterr().err.strip()


def test_missing_and_folder_are_one_line_errors(tmp_path, capsys):
    for path in (tmp_path / "none.csv", tmp_path):
        assert main(["forceplate", str(path)]) == 2
        assert "\n" not in capsys.readouterr().err.strip()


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
    for row in rows.values():
        assert abs(row["jump_height_impulse_m"] - rise) < 0.005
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
    within a sample and its impulse height within 5 mm of what its header states."""
    path = DATA / "subject_trial.csv"
    header = path.read_text().split("time_s")[0]
    takeoff = float(re.search(r"simulated take-off ([\d.]+) s", header).group(1))
    rise = float(re.search(r"rise from take-off to apex ([\d.]+) m", header).group(1))
    trial = read_trial(path)
    assert trial.legs.shape == (trial.time.size, 2)
    m = analyse_trial(trial).metrics
    first_in_flight = int(np.searchsorted(trial.time, takeoff))
    assert abs(m.takeoff_index - first_in_flight) <= 1
    assert abs(m.jump_height_impulse_m - rise) < 0.005
    assert abs(m.jump_height_flight_m - rise) < 0.005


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
