"""C3D files (drake_jump.analysis.c3d): force platforms with known forces, markers with
known angles, a file exported from a simulated jump, and bad files; all written by the
tests (ezc3d writes C3D)."""

from __future__ import annotations

import json
import math
import re

import ezc3d
import numpy as np
import pytest

import drake_jump
from drake_jump import load_countermovement_model, simulate
from drake_jump.analysis.c3d import c3d_bytes, marker_angles, read_c3d, read_c3d_angles
from drake_jump.analysis.c3d_export import simulated_c3d_bytes
from drake_jump.analysis.forceplate import (
    analyse_trial,
    read_joint_angles,
    read_trial,
    trial_from_arrays,
)
from drake_jump.analysis.results import save_result
from drake_jump.cli.main import main
from drake_jump.control.countermovement import CountermovementVariables
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.util.errors import InputError

from .test_forceplate import ACCURACY

FLOAT32 = 1e-6
"""Relative tolerance of a value stored in a float C3D file (float32, 6e-8, times the
scale factors' rounding)."""


def _two_plate_trial():
    t = np.arange(0.0, 2.0, 0.001)
    left = 400.0 + 50.0 * np.sin(3 * t) * (t > 1)
    right = 380.0 + 20.0 * t
    return trial_from_arrays(t, left + right, np.column_stack([left, right]), "known")


@pytest.fixture(scope="module")
def jump(model, run_a_switch_times) -> drake_jump.SimulationResult:
    """Run A's switch times from the squat equilibrium (the static start)."""
    return drake_jump.simulate(model, run_a_switch_times)


# ----------------------------------------------------------------------------- force plates


@pytest.mark.parametrize("scale", [1.0, 0.25])
def test_known_forces_of_two_plates(tmp_path, scale):
    trial = _two_plate_trial()
    path = tmp_path / "two.c3d"
    path.write_bytes(c3d_bytes(trial, analog_scale=scale))
    read = read_c3d(path)
    assert [p.type for p in read.plates] == [2, 2]
    assert read.analog_rate_hz == pytest.approx(1000.0)
    assert read.angles is None and "no markers" in read.marker_problem
    # written as the plates' reaction (negative Fz): read back as the force on the body
    np.testing.assert_allclose(read.force.legs, trial.legs, rtol=FLOAT32)
    np.testing.assert_allclose(read.force.force, trial.force, rtol=FLOAT32)
    np.testing.assert_allclose(read.force.time, trial.time, atol=1e-12)
    # the corners in mm are read in m
    assert read.plates[1].corners[0] == pytest.approx([1.2, 0.4, 0.0])
    assert read_trial(path).force == pytest.approx(trial.force, rel=FLOAT32)


def _custom_plate_file(path, kind: int, channels: int, analogs: np.ndarray, cal=None):
    """A file of one plate of ``kind`` on analog channels 1..channels (written by ezc3d)."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ()
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"ch{i}" for i in range(len(analogs)))
    c["data"]["analogs"] = analogs[None]
    c["data"]["points"] = np.zeros((4, 0, analogs.shape[1] // 10))
    c.add_parameter("FORCE_PLATFORM", "USED", [1])
    c.add_parameter("FORCE_PLATFORM", "TYPE", [kind])
    c.add_parameter(
        "FORCE_PLATFORM", "CHANNEL", np.arange(1, channels + 1, dtype=float).reshape(-1, 1)
    )
    c.add_parameter("FORCE_PLATFORM", "CORNERS", np.zeros((3, 4, 1)))
    if cal is not None:
        c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal[:, :, None])
    c.write(str(path))


def test_plate_types_3_and_4(tmp_path):
    n = 1000
    rng = np.random.default_rng(1)
    four = 200.0 + rng.normal(0, 5, (4, n))
    eight = np.vstack([rng.normal(0, 5, (4, n)), -four])  # the plate's reaction
    _custom_plate_file(tmp_path / "t3.c3d", 3, 8, eight)
    np.testing.assert_allclose(read_trial(tmp_path / "t3.c3d").force, four.sum(0), rtol=FLOAT32)
    six = rng.normal(0, 1, (6, n))
    cal = np.diag([1.0, 1.0, 500.0, 1.0, 1.0, 1.0])
    cal[2, 0] = 3.0  # cross-talk of Fx into Fz
    _custom_plate_file(tmp_path / "t4.c3d", 4, 6, six, cal)
    fz = 500.0 * six[2] + 3.0 * six[0]
    got = read_trial(tmp_path / "t4.c3d").force
    sign = np.sign(np.mean(fz))  # negated if its mean is negative
    # float32 channels times 500: 1e-3 N absolute where Fz crosses zero
    np.testing.assert_allclose(got, sign * fz, rtol=FLOAT32, atol=1e-3)


# ----------------------------------------------------------------------------- markers


def test_marker_angles_of_a_known_posture():
    """A posture built from chosen anatomical angles, seen in a lab with Y up and the
    subject walking along -X: the angles come back (to rounding)."""
    ankle = np.radians([100.0, 95.0, 70.0])
    knee = np.radians([120.0, 140.0, 175.0])
    hip = np.radians([80.0, 150.0, 200.0])  # 200: the trunk leant back past straight
    phi1 = np.radians(150.0)  # foot, toe -> ankle
    phi2 = ankle - math.pi + phi1
    phi3 = math.pi - knee + phi2
    phi4 = hip - math.pi + phi3
    lengths = (0.16, 0.43, 0.44, 0.6)
    pts = [np.zeros((3, 2))]
    for length, phi in zip(lengths, (phi1, phi2, phi3, phi4), strict=True):
        pts.append(pts[-1] + length * np.column_stack([np.cos(phi), np.sin(phi)]))

    def lab(p):  # model x -> lab -X, model z -> lab Y, lateral Z = 0.1
        return np.column_stack([-p[:, 0] + 2.0, p[:, 1] + 0.05, np.full(len(p), 0.1)])

    xyz = dict(zip(("toe", "ankle", "knee", "hip", "shoulder"), map(lab, pts), strict=True))
    got = marker_angles(xyz)
    expected = np.degrees(np.column_stack([ankle, knee, hip]))
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_simulated_jump_as_c3d(tmp_path, jump, model):
    """The issue's check: the take-off velocity within 0.5 %, the rise after take-off
    within 2 mm, the joint angles within 0.5 deg."""
    path = tmp_path / "sim.c3d"
    path.write_bytes(simulated_c3d_bytes(jump, model, both_legs=True))
    read = read_c3d(path)
    assert read.markers == {
        "toe": "RTOE", "ankle": "RANK", "knee": "RKNE", "hip": "RHIP", "shoulder": "RSHO"
    }  # fmt: skip
    assert read.force.legs.shape[1] == 2
    m = analyse_trial(read.force).metrics
    v_to = float(jump.cm_velocity[-1, 1])
    rise = jump.summary["apex_height_m"] - jump.summary["takeoff_cm_height_m"]
    assert abs(m.takeoff_velocity_m_s / v_to - 1) < 0.005
    assert abs(m.jump_height_impulse_m - rise) < 0.002
    # the file's clock starts 1 s (the quiet standing) before the push-off
    t = read.angles.time - 1.0
    keep = (t >= 0) & (t <= jump.time[-1])
    truth = np.column_stack(
        [np.interp(t[keep], jump.time, np.degrees(jump.joint_angles[:, j])) for j in range(3)]
    )
    assert np.max(np.abs(read.angles.angles_deg[keep] - truth)) < 0.5
    assert read_joint_angles(path).angles_deg.shape == read.angles.angles_deg.shape


def test_forceplate_and_report_read_c3d(tmp_path, jump, model, capsys):
    path = tmp_path / "athlete.c3d"
    path.write_bytes(simulated_c3d_bytes(jump, model, noise_n=2.0))
    assert main(["forceplate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "height, impulse" in out and "C3D: plates 1 (type 2) at 1000 Hz; markers toe RTOE" in out
    result = save_result(jump, tmp_path / "jump.json")
    report = tmp_path / "report"
    options = ["--no-animation", "--no-replay", "--formats", "png", "--figures", "work"]
    argv = ["report", str(result), f"athlete={path}", "--out", str(report), *options]
    assert main(argv) == 0
    assert (report / "forceplate.png").is_file() and (report / "joint_angles.png").is_file()
    assert (report / "phases.csv").is_file()
    phases = json.loads((report / "report.json").read_text())["phases"]
    assert {n: (row["kind"], row["jump"]) for n, row in phases.items()} == {
        "jump": ("simulated", "sj"),
        "athlete": ("measured", "sj"),
    }
    # metric for metric: the measured trial is the simulated one with 2 N of noise; the
    # impulse heights within the ACCURACY bound of tests/test_forceplate.py for 4 N
    bound = ACCURACY[1000, 4, 1][1] * 1e-3
    sim, measured = phases["jump"], phases["athlete"]
    assert abs(sim["jump_height_impulse_m"] - measured["jump_height_impulse_m"]) < bound
    # the export to C3D reads back
    exported = tmp_path / "export.c3d"
    assert main(["forceplate", str(result), "--export", str(exported)]) == 0
    assert read_c3d(exported).angles is not None


# ----------------------------------------------------------------------------- bad input


def _bad_files(tmp_path, good: bytes) -> dict[str, tuple[object, str]]:
    no_plates = tmp_path / "noplates.c3d"
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("RTOE",)
    c["data"]["points"] = np.ones((4, 1, 50))
    c.write(str(no_plates))
    no_vertical = tmp_path / "novertical.c3d"
    _custom_plate_file(no_vertical, 2, 2, np.ones((2, 500)))  # Fx, Fy only
    return {
        "no force platforms": (no_plates, "no force platforms"),
        "no vertical channel": (no_vertical, "force plate 1 (type 2) has no vertical force"),
        "truncated": (good[: len(good) // 2], "truncated C3D file"),
        "corrupt": (good[:512] + bytes(1024) + good[1536:], "corrupt or truncated C3D file"),
        "not a C3D": (b"time,fz\n0,1\n" * 100, "not a C3D file"),
        "no quiet standing": ("wobbly", "no quiet standing in"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "no force platforms",
        "no vertical channel",
        "truncated",
        "corrupt",
        "not a C3D",
        "no quiet standing",
    ],
)
def test_bad_c3d_files_are_one_line_errors(case, tmp_path, capsys):
    good = c3d_bytes(_two_plate_trial())
    content, subject = _bad_files(tmp_path, good)[case]
    path = tmp_path / "trial.c3d"
    if content == "wobbly":
        trial = _two_plate_trial()
        wobble = trial.force + 100.0 * np.sin(40 * trial.time)
        content = c3d_bytes(trial_from_arrays(trial.time, wobble, source="w"))
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path = content
    with pytest.raises(InputError, match=re.escape(subject)) as err:
        analyse_trial(read_trial(path))
    assert "\n" not in str(err.value) and str(path) in str(err.value)
    assert main(["forceplate", str(path)]) == 2
    message = capsys.readouterr().err.strip()
    assert "\n" not in message and subject in message


def test_markers_missing(tmp_path, jump, model):
    data = simulated_c3d_bytes(jump, model)
    path = tmp_path / "sim.c3d"
    path.write_bytes(data)
    c = ezc3d.c3d(str(path))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    labels[labels.index("RKNE")] = "RTHI"
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    renamed = tmp_path / "noknee.c3d"
    c.write(str(renamed))
    with pytest.raises(InputError, match=r"noknee.c3d: markers missing: no right knee marker"):
        read_c3d_angles(renamed)
    assert read_c3d(renamed).angles is None  # the force plates are still read
    # a gap in the knee marker
    c = ezc3d.c3d(str(path))
    points = c["data"]["points"]
    points[:3, labels.index("RTHI"), 40:45] = np.nan
    c["data"]["points"] = points
    gap = tmp_path / "gap.c3d"
    c.write(str(gap))
    with pytest.raises(InputError, match=r"marker RKNE \(knee\) is missing in 5 frames"):
        read_c3d_angles(gap)


def test_subject_prefix_left_side_and_heel(tmp_path, jump, model):
    """Vicon's ``Subject:LTOE`` labels, the left side, the heel standing in for the ankle."""
    path = tmp_path / "sim.c3d"
    path.write_bytes(simulated_c3d_bytes(jump, model))
    c = ezc3d.c3d(str(path))
    names = {"RTOE": "Ann:LTOE", "RANK": "Ann:LHEE", "RKNE": "Ann:L_KNEE", "RHIP": "Ann:LGTR"}
    labels = [names.get(x, "Ann:LSHO") for x in c["parameters"]["POINT"]["LABELS"]["value"]]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    renamed = tmp_path / "left.c3d"
    c.write(str(renamed))
    read = read_c3d(renamed)
    assert read.markers["ankle"] == "Ann:LHEE" and read.markers["knee"] == "Ann:L_KNEE"
    np.testing.assert_allclose(read.angles.angles_deg, read_c3d(path).angles.angles_deg)


def test_report_lines_up_a_simulated_and_a_measured_countermovement_jump(tmp_path, capsys):
    """``report cmj.json athlete=trial.c3d``: both get the phase metrics, metric for
    metric, from their own GRF."""
    model = load_countermovement_model("revised")
    problem = OptimalControlProblem.create(model, CountermovementVariables.create())
    jump = simulate(model, problem.control(problem.variables.initial), problem.initial_state)
    result = save_result(jump, tmp_path / "cmj.json")
    trial = tmp_path / "trial.c3d"
    trial.write_bytes(simulated_c3d_bytes(jump, model, both_legs=True, noise_n=4.0, seed=1))
    report = tmp_path / "report"
    options = ["--no-animation", "--no-replay", "--formats", "png", "--figures", "work"]
    assert main(["report", str(result), f"athlete={trial}", "--out", str(report), *options]) == 0
    phases = json.loads((report / "report.json").read_text())["phases"]
    sim, measured = phases["cmj"], phases["athlete"]
    assert sim["jump"] == measured["jump"] == "cmj"
    assert sim["kind"] == "simulated" and measured["kind"] == "measured"
    # the bounds of the (1000 Hz, 4 N, 2 plates) row of tests/test_cmj_metrics.py, doubled
    # (both sides have their own error)
    assert abs(sim["countermovement_depth_m"] - measured["countermovement_depth_m"]) < 4e-3
    assert abs(sim["propulsive_impulse_ns"] - measured["propulsive_impulse_ns"]) < 1.4
    index = (report / "index.md").read_text()
    assert "Jump phases, simulated and measured" in index and "braking impulse" in index
