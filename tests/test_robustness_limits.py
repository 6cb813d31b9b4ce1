"""Hostile sizes and values answered with one line: parameter ranges, the work of one
simulation, the sizes of reports, trials and sweeps, overflowing numbers, a closed pipe.

Each case was a traceback, an out-of-memory kill, hours of work, or a silently wrong
answer before the limit it checks.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from drake_jump.analysis.forceplate import (
    MIN_SAMPLE_RATE_HZ,
    analyse_trial,
    trial_from_arrays,
)
from drake_jump.analysis.results import load_result
from drake_jump.cli import main
from drake_jump.cli.scale import parse_moments
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.model.params import PARAMETER_RANGES, load_parameters, parameters_from_dict
from drake_jump.model.resources import model_directory
from drake_jump.model.scaling import Subject
from drake_jump.sim import simulation
from drake_jump.studies import sweep as sweeps
from drake_jump.studies.format import study_from_dict
from drake_jump.util.errors import InputError, OutputError, ParameterError, WorkLimitError

DATA = Path(__file__).parent / "data"
LEGACY_RESULT = DATA / "legacy_squat_result.json"
TRIAL = DATA / "subject_trial.csv"


def _one_line(err: BaseException | str) -> str:
    text = str(err)
    assert "\n" not in text.strip(), text
    assert "Traceback" not in text
    return text


def _revised() -> dict:
    return yaml.safe_load((model_directory() / "revised.yaml").read_text())


# ------------------------------------------------------------------ item 10: parameter ranges


@pytest.mark.parametrize("value", [1e300, 1e9, 0.01])
def test_activation_rate_outside_its_range_is_refused_at_load(value):
    data = _revised()
    data["activation"]["rate_constant"] = value
    with pytest.raises(ParameterError) as info:
        parameters_from_dict(data, source="model.yaml")
    message = _one_line(info.value)
    assert message.startswith("model.yaml: activation.rate_constant:")
    assert "outside the physical range 0.5-1000 1/s" in message


def test_a_manipulation_cannot_leave_the_range():
    base = load_parameters("revised")
    with pytest.raises(ParameterError, match="activation.rate_constant: 1e\\+300 1/s lies outside"):
        apply_manipulations(base, ["set:activation.rate_constant=1e300"])


def test_cli_refuses_a_stiff_set_in_one_line(tmp_path, capsys):
    data = _revised()
    data["activation"]["rate_constant"] = 1e300
    data["skeleton"] = str(model_directory() / "jumper_revised.sdf")
    path = tmp_path / "stiff.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["simulate", "--model", str(path)]) == 2
    err = capsys.readouterr().err
    assert _one_line(err).startswith("drake-jump simulate: error: ")
    assert "activation.rate_constant" in err and "RuntimeError" not in err


@pytest.mark.parametrize("name", ["revised", "original"])
def test_shipped_sets_lie_well_inside_every_range(name):
    """Every range holds the shipped value (the loader would refuse it otherwise) with a
    margin, and names a unit and a reason."""
    data = load_parameters(name).to_dict()
    for r in PARAMETER_RANGES:
        assert r.low < r.high and r.unit and r.reason
        section, _, key = r.key.rpartition(".")
        if section == "muscles.*":
            values = [m[key] for m in data["muscles"].values()]
        elif section.startswith("segments"):
            continue  # no override in the shipped sets
        else:
            values = [data[section][key]]
        for v in values:
            assert r.low <= v <= r.high, r.key


def test_segment_inertia_override_outside_its_range(tmp_path):
    data = _revised()
    data["segments"] = {"hat": {"inertia": 1e6}}
    with pytest.raises(ParameterError, match="segments.hat.inertia: 1e\\+06 kg m\\^2 lies outside"):
        parameters_from_dict(data, source="m.yaml")


# ------------------------------------------------------------------ item 10: work of one jump


def test_a_simulation_beyond_its_work_bound_stops_with_one_line(model, monkeypatch):
    monkeypatch.setattr(simulation, "MAX_DERIVATIVE_EVALUATIONS", 500)  # the jump takes ~1300
    with pytest.raises(WorkLimitError) as info:
        simulation.simulate(model, switch_times=[0.111, 0.109, 0.098, 0.101, 0.096, 0.088])
    assert "more than 500 right-hand-side evaluations" in _one_line(info.value)


# ------------------------------------------------------------------ item 9: sizes


def test_report_refuses_a_device_as_result_file():
    start = time.perf_counter()
    with pytest.raises(InputError, match="/dev/zero: is a device"):
        load_result("/dev/zero")
    assert time.perf_counter() - start < 5


def test_report_refuses_a_stick_interval_of_a_nanosecond(tmp_path, capsys):
    args = ["report", str(LEGACY_RESULT), "--interval", "1e-9", "--out", str(tmp_path / "r")]
    assert main(args) == 2
    assert "--interval: must be at least 0.001 s" in _one_line(capsys.readouterr().err)


def _grid_sweep(n: int) -> dict:
    factors = [round(0.5 + 0.001 * k, 4) for k in range(n)]
    axes = [{"property": "fmax", "muscles": [m], "factors": factors} for m in ("VAS", "GAS")]
    return {"name": "big", "sweep": {"grids": [{"name": "g", "axes": axes}]}}


def test_a_sweep_above_the_point_limit_is_refused_before_its_points_are_made():
    start = time.perf_counter()
    with pytest.raises(InputError) as info:
        sweeps.sweep_from_dict(_grid_sweep(1000), source="big.yaml")  # a million points
    message = _one_line(info.value)
    assert "1000001 points (grid 'g' 1000 x 1000)" in message
    assert "--max-points 1000001" in message
    assert time.perf_counter() - start < 10
    with pytest.raises(InputError, match="401 points"):
        sweeps.sweep_from_dict(_grid_sweep(20), source="s.yaml", max_points=400)
    assert sweeps.sweep_from_dict(_grid_sweep(20), source="s.yaml", max_points=401)


@pytest.mark.parametrize(
    "option, message",
    [
        (["--rate", "1e12"], "--rate: must lie in 200-100000 Hz"),
        (["--rate", "10"], "--rate: must lie in 200-100000 Hz"),
        (["--quiet", "1e9"], "--quiet: must be at most 60 s"),
        (["--seed", "-1"], "--seed: must be an integer >= 0"),
    ],
)
def test_forceplate_export_refuses_sizes_beyond_any_plate(tmp_path, capsys, option, message):
    out = tmp_path / "trial.csv"
    assert main(["forceplate", str(LEGACY_RESULT), "--export", str(out), *option]) == 2
    assert message in _one_line(capsys.readouterr().err)
    assert not out.exists()


# ------------------------------------------------------------------ items 11, 12: force plates


def _jump_trial(rate: float, peak: float = 1600.0):
    """Quiet standing at 800 N, a push-off, a flight: a trial at ``rate``."""
    t = np.arange(-1.0, 1.2, 1.0 / rate)
    f = np.where(t < 0, 800.0, 0.0)
    push = (t >= 0) & (t < 0.3)
    f[push] = 800.0 + (peak - 800.0) * np.sin(np.pi * t[push] / 0.3)
    fall = (t >= 0.3) & (t < 0.35)
    f[fall] = 800.0 * (0.35 - t[fall]) / 0.05
    return t, f


def test_a_trial_sampled_below_the_minimum_rate_is_refused():
    t, f = _jump_trial(10.0)
    with pytest.raises(InputError) as info:
        analyse_trial(trial_from_arrays(t, f, source="slow.csv"))
    assert f"below the {MIN_SAMPLE_RATE_HZ:g} Hz" in _one_line(info.value)
    t, f = _jump_trial(1000.0)
    assert analyse_trial(trial_from_arrays(t, f)).metrics.jump_height_impulse_m > 0


def test_a_force_of_1e300_newtons_is_refused():
    t, f = _jump_trial(1000.0)
    f[500] = 1e300
    with pytest.raises(InputError, match="the force at sample 501 .* exceeds 100000 N"):
        trial_from_arrays(t, f, source="big.csv")


def test_an_implausible_body_mass_is_refused(capsys):
    t, f = _jump_trial(1000.0)
    with pytest.raises(InputError, match="body mass: must lie in 12-300 kg"):
        analyse_trial(trial_from_arrays(t, f), body_mass=1e-300)
    assert main(["forceplate", str(TRIAL), "--body-mass", "1e-300"]) == 2
    assert "--body-mass: must lie in 12-300 kg" in _one_line(capsys.readouterr().err)


# ------------------------------------------------------------------ item 11: other overflows


def test_connect_timeout_beyond_a_week_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["optimize", "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1e12"])
    assert info.value.code == 2
    assert "--connect-timeout: must be at most 604800 s" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("key, value", [("fast", True), ("optimizer", 5), ("fast", [1])])
def test_study_settings_that_are_no_mapping(key, value):
    data = {key: value, "conditions": [{"name": "a", "control": "optimise"}]}
    with pytest.raises(InputError) as info:
        study_from_dict(data, source="study.yaml")
    message = _one_line(info.value)
    assert message.startswith(f"study.yaml: {key}: expected a mapping")


def test_sweep_file_with_fast_true():
    data = {**_grid_sweep(2), "fast": True}
    with pytest.raises(InputError, match="sweep.yaml: fast: expected a mapping"):
        sweeps.sweep_from_dict(data, source="sweep.yaml")


def test_a_full_disk_during_a_sweep_is_one_line_saying_what_is_kept(tmp_path):
    store = sweeps.Store(tmp_path / "sweep.sqlite")
    store.db.execute(f"CREATE TABLE points ({', '.join(sweeps.COLUMNS)})")
    store.db.execute("CREATE TABLE runs (run, computed)")
    store.insert([{"id": "reference", "apex_m": 1.4}], 1)
    pages = store.db.execute("PRAGMA page_count").fetchone()[0]
    store.db.execute(f"PRAGMA max_page_count = {pages}")  # the disk is full now
    with pytest.raises(OutputError) as info:
        store.insert([{"id": "tornado/x", "apex_m": "x" * 100_000}], 1)
    message = _one_line(info.value)
    assert "database or disk is full" in message
    assert "the 1 points stored before are kept" in message
    store.close()
    assert sqlite3.connect(tmp_path / "sweep.sqlite").execute(
        "SELECT id FROM points"
    ).fetchall() == [("reference",)]


def test_a_closed_pipe_ends_quietly():
    command = [sys.executable, "-m", "drake_jump.cli", "forceplate", str(TRIAL)]
    run = subprocess.run(
        f"{' '.join(command)} | head -1", shell=True, capture_output=True, text=True, timeout=120
    )
    assert run.stdout.count("\n") == 1
    assert run.stderr == ""


# ------------------------------------------------------------------ item 12: scaling, inertia


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"body_mass": 1e-300, "height": 1.8}, "body mass: must lie in 12-300 kg"),
        ({"body_mass": 1000.0, "height": 1.8}, "body mass: must lie in 12-300 kg"),
        ({"body_mass": 250.0, "height": 1.2}, "body mass index 173.6 kg/m^2 lies outside"),
        (
            {"body_mass": 70.0, "height": 1.8, "segment_lengths": (0.165, 100.0, 0.445, 0.846)},
            "segment length of the shank: 100 m lies outside 0.266-0.664 m",
        ),
        (
            {"body_mass": 70.0, "height": 1.8, "segment_lengths": (0.165, 0.445, 0.0445, 0.846)},
            "segment length of the thigh: 0.0445 m lies outside",
        ),
    ],
)
def test_scale_refuses_a_subject_no_human_is(kwargs, message):
    with pytest.raises(InputError) as info:
        Subject(**kwargs)
    assert message in _one_line(info.value)


def test_scale_refuses_a_joint_given_twice():
    with pytest.raises(InputError, match="knee given twice \\(300 and 400\\)"):
        parse_moments("knee=300,knee=400")
    assert parse_moments("knee=300,hip=400") == {"knee": 300.0, "hip": 400.0}


def test_an_inertia_that_breaks_the_triangle_inequality_is_refused(tmp_path):
    sdf = (model_directory() / "jumper_revised.sdf").read_text()
    old = "<ixx>0.135978</ixx><iyy>0.135978</iyy><izz>0.135978</izz>"
    assert old in sdf
    bad = sdf.replace(old, "<ixx>0.01</ixx><iyy>0.135978</iyy><izz>0.5</izz>")
    (tmp_path / "bad.sdf").write_text(bad)
    data = _revised()
    data["skeleton"] = "bad.sdf"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError) as info:
        load_parameters(path)
    message = _one_line(info.value)
    assert "link 'shank'" in message and "breaks the triangle inequality" in message
