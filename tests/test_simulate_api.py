"""The simulate API and CLI: result object, summary keys, JSON, Diagram reuse."""

from __future__ import annotations

import json

import numpy as np
import pytest

import drake_jump
from drake_jump.cli import main
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES

SUMMARY_KEYS = {
    "apex_height_m",
    "initial_cm_height_m",
    "takeoff_time_s",
    "takeoff_cm_height_m",
    "takeoff_vertical_velocity_m_s",
    "takeoff_horizontal_velocity_m_s",
    "peak_vertical_grf_N",
    "mtc_work_J",
    "ce_work_J",
    "total_mtc_work_J",
    "efficacy_ratio",
    "takeoff_joint_angles_deg",
    "switch_times_s",
    "stim0",
    "model",
    "version",
}
PER_MTC_SERIES = (
    "stim",
    "gamma",
    "active_state",
    "ce_length",
    "ce_velocity",
    "ce_force",
    "se_force",
    "pe_force",
    "mtc_length",
    "mtc_work",
    "ce_work",
)


def test_result_time_series(run_a):
    n = len(run_a.time)
    assert n > 100 and np.all(np.diff(run_a.time) > 0)
    for name in PER_MTC_SERIES:
        assert getattr(run_a, name).shape == (n, 6), name
    for name, width in (
        ("segment_angles", 4),
        ("segment_angular_velocities", 4),
        ("cm_position", 2),
        ("cm_velocity", 2),
        ("ground_reaction_force", 2),
        ("joint_angles", 3),
    ):
        assert getattr(run_a, name).shape == (n, width), name
    # F_SE = F_CE + F_PE (massless muscle)
    np.testing.assert_allclose(run_a.se_force, run_a.ce_force + run_a.pe_force)
    # STIM is 1 after each switch, STIM0 before
    for i in range(6):
        after = run_a.time >= run_a.switch_times[i]  # the sample at t_switch is after it
        assert np.all(run_a.stim[after, i] == 1.0)
        assert np.allclose(run_a.stim[~after, i], run_a.initial_state.stim0[i])


def test_summary_keys(run_a):
    s = run_a.summary
    assert SUMMARY_KEYS <= set(s)
    for key in ("mtc_work_J", "ce_work_J", "switch_times_s", "stim0"):
        assert list(s[key]) == list(MUSCLE_NAMES)
    assert list(s["takeoff_joint_angles_deg"]) == list(JOINT_NAMES)
    assert s["total_mtc_work_J"] == pytest.approx(sum(s["mtc_work_J"].values()))
    assert s["rise_m"] == pytest.approx(s["apex_height_m"] - s["initial_cm_height_m"])


def test_repeated_simulations_reuse_one_diagram(model, run_a_switch_times):
    diagram = model.jumper.diagram
    first = drake_jump.simulate(model, run_a_switch_times)
    shifted = [t + 0.01 for t in run_a_switch_times]
    second = drake_jump.simulate(model, shifted)
    third = drake_jump.simulate(model, run_a_switch_times)
    assert model.jumper.diagram is diagram
    # from an equilibrium start only differences of switch times matter
    assert second.summary["apex_height_m"] == pytest.approx(
        first.summary["apex_height_m"], abs=2e-5
    )
    assert second.summary["takeoff_time_s"] == pytest.approx(
        first.summary["takeoff_time_s"] + 0.01, abs=1e-4
    )
    # a re-run does not depend on what ran before
    assert third.summary["apex_height_m"] == first.summary["apex_height_m"]


def test_ramp_is_slower_than_bang_bang(model, run_a_switch_times):
    bang = drake_jump.simulate(model, run_a_switch_times)
    ramp = drake_jump.simulate(model, run_a_switch_times, ramp_rate=5.0)
    i = 2  # VAS: STIM rises at 5 /s after its switch
    k = np.searchsorted(ramp.time, run_a_switch_times[i] + 0.1)
    assert ramp.stim[k, i] == pytest.approx(
        ramp.initial_state.stim0[i] + 5.0 * (ramp.time[k] - run_a_switch_times[i])
    )
    end = run_a_switch_times[i] + (1.0 - ramp.initial_state.stim0[i]) / 5.0
    after = ramp.stim[ramp.time >= end, i]
    assert after.size > 0 and np.all(after <= 1.0)  # the ramp is clamped at full STIM
    # full from its end on: ``end`` is computed here in another order than the kernel's
    # stim0 + rate (t - t_on), so at t = end the two differ by rounding (~1e-16)
    np.testing.assert_allclose(after, 1.0, rtol=0, atol=1e-12)
    # a slower rise of STIM gives a slower rise of force: lower peak GRF
    assert ramp.summary["peak_vertical_grf_N"] < bang.summary["peak_vertical_grf_N"]


def test_original_set_runs(published_runs):
    model = drake_jump.load_model("original")
    result = drake_jump.simulate(model, [0.12, 0.12, 0.1, 0.1, 0.09, 0.08], posture="original")
    # the original model's start CM height (docs/model.md section 1) and a real jump
    assert result.summary["initial_cm_height_m"] == pytest.approx(0.7751, abs=1e-4)
    assert result.summary["rise_m"] > 0.3


def test_cli_json(capsys, tmp_path):
    assert main(["simulate", "--initial-state", "sdf/run_a_initial_state.yaml", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert SUMMARY_KEYS <= set(data)
    assert data["apex_height_m"] == pytest.approx(1.4330, abs=1e-3)
    assert data["provenance"]["parameter_set"] == "revised"
    out = tmp_path / "run.json"
    assert main(["simulate", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "apex height" in text and "efficacy ratio" in text
    assert json.loads(out.read_text())["ramp_rate_per_s"] == "inf"


CMJ_TIMES = ["--off-times", "0,0,0.01,0,0,0", "--on-times", "0.26,0.26,0.25,0.26,0.23,0.23"]


def test_cli_control_family_and_its_alias_are_one_command(capsys):
    """``simulate --control countermovement`` and its alias ``countermovement simulate``
    run the same jump (heel contact on, from standing) and print the same summary."""
    main(["simulate", "--control", "countermovement", *CMJ_TIMES, "--drop-rate", "10"])
    printed = capsys.readouterr().out
    main(["countermovement", "simulate", *CMJ_TIMES, "--rate", "10"])
    assert capsys.readouterr().out == printed
    assert "switch-off (s)" in printed and "lowest CM" in printed and "heel" in printed
    records = []
    for argv in (
        ["simulate", "--control", "countermovement", *CMJ_TIMES, "--drop-rate", "10"],
        ["countermovement", "simulate", *CMJ_TIMES, "--rate", "10", "--rise-rate", "10"],
    ):
        assert main([*argv, "--json", "-"]) == 0
        record = json.loads(capsys.readouterr().out)
        records.append({k: v for k, v in record.items() if k != "provenance"})
    assert records[0] == records[1]
    record = records[0]
    assert record["jump"] == "countermovement" and record["heel_contact"] is True
    assert record["control"]["family"] == "countermovement"
    assert record["control"]["on_times_s"]["GLU"] == 0.23
    assert record["switch_times_s"] == record["control"]["on_times_s"]
    # from standing: the standing equilibrium sets the foot angle so the heel carries
    # its share of the weight
    standing = drake_jump.load_parameters("revised").posture("standing")
    assert record["initial_state"]["posture_phi"][1:] == list(standing[1:])


def test_cli_squat_jump_is_the_switch_time_family(capsys):
    assert main(["simulate", "--control", "switch_time", "--ramp-rate", "20", "--json", "-"]) == 0
    explicit = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--ramp-rate", "20", "--json", "-"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert explicit["apex_height_m"] == default["apex_height_m"]
    assert default["control"] == {
        "family": "switch_time",
        "switch_times_s": default["switch_times_s"],
        "ramp_rate_per_s": 20.0,
    }
    assert default["jump"] == "switch_time" and "heel_contact" not in default
