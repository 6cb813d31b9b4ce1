"""Regression against the published runs (tests/data/published_runs.yaml)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import drake_jump
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.fast.evaluator import CompiledEvaluator
from drake_jump.model.params import MUSCLE_NAMES

from .conftest import DATA, SHARED_REFERENCE


def test_reference_copy_matches_shared():
    shared = SHARED_REFERENCE / "published_runs.yaml"
    if not shared.exists():
        pytest.skip("no shared/reference beside this checkout")
    assert yaml.safe_load(shared.read_text()) == yaml.safe_load(
        (DATA / "published_runs.yaml").read_text()
    )


def test_run_a_at_the_crossing(run_a, published_runs):
    """Tolerances of the issue: apex 1 mm, take-off time 2 ms, vertical velocity 0.01
    m/s, each MTC's work 3 J, efficacy 0.005."""
    ref = published_runs["stored_run_A"]["outputs_at_crossing"]
    s = run_a.summary
    assert s["apex_height_m"] == pytest.approx(ref["apex_height_m"], abs=1e-3)
    assert s["takeoff_time_s"] == pytest.approx(ref["takeoff_time_s"], abs=2e-3)
    assert s["takeoff_vertical_velocity_m_s"] == pytest.approx(
        ref["takeoff_vertical_velocity_m_s"], abs=0.01
    )
    for name, work in zip(MUSCLE_NAMES, ref["mtc_work_J"], strict=True):
        assert s["mtc_work_J"][name] == pytest.approx(work, abs=3.0), name
    assert s["efficacy_ratio"] == pytest.approx(ref["efficacy_ratio"], abs=0.005)
    assert s["initial_cm_height_m"] == pytest.approx(
        published_runs["stored_run_A"]["outputs"]["initial_cm_height_m"], abs=1e-4
    )
    # the rest of the figures to their published precision
    assert s["takeoff_cm_height_m"] == pytest.approx(ref["takeoff_cm_height_m"], abs=2e-4)
    assert s["peak_vertical_grf_body_weights"] == pytest.approx(
        ref["peak_vertical_grf_body_weights"], abs=2e-3
    )
    for joint, angle in ref["takeoff_joint_angles_deg"].items():
        assert s["takeoff_joint_angles_deg"][joint] == pytest.approx(angle, abs=0.1), joint


def test_squat_equilibrium(model, published_runs):
    """STIM0 within 0.0005 of the two independent implementations."""
    ref = published_runs["revised_squat_equilibrium"]
    init = model.equilibrium("squat")
    assert init.stim0 == pytest.approx(ref["stim0"], abs=5e-4)
    assert init.lce_rel0 == pytest.approx(ref["lce_rel0"], abs=5e-4)
    assert init.tendon_force == pytest.approx(ref["tendon_force_N"], abs=0.5)
    gravity = model.gravity_generalized_forces(init.posture_phi)
    balance = ref["joint_moments_to_balance_Nm"]
    assert -gravity[1:] == pytest.approx(
        [balance["ankle"], balance["knee"], balance["hip"]], abs=0.01
    )


def test_apex_from_equilibrium_with_run_a_switch_times(model, published_runs, run_a_switch_times):
    ref = published_runs["revised_squat_equilibrium"]["apex_with_stored_run_A_switch_times_m"]
    result = drake_jump.simulate(model, run_a_switch_times)
    assert result.summary["apex_height_m"] == pytest.approx(ref, abs=1e-3)


@pytest.mark.parametrize("ramp_rate", [np.inf, 6.0])
def test_compiled_path_agrees_with_the_diagram(model, run_a_switch_times, ramp_rate):
    """The compiled right-hand side is derived from the same plant: at tight accuracy
    both give the same apex to 0.01 mm and the same take-off time and work."""
    init = model.equilibrium()
    diagram = drake_jump.simulate(model, run_a_switch_times, ramp_rate=ramp_rate, accuracy=1e-7)
    control = SwitchTimeControl.create(run_a_switch_times, ramp_rate)
    fast = CompiledEvaluator(model).takeoff(control, init)
    assert fast.took_off
    assert fast.apex_height_m == pytest.approx(diagram.summary["apex_height_m"], abs=1e-5)
    assert fast.time_s == pytest.approx(diagram.summary["takeoff_time_s"], abs=1e-5)
    np.testing.assert_allclose(fast.mtc_work_J, diagram.mtc_work[-1], atol=0.02)
