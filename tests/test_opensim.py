"""The OpenSim export, checked in the real OpenSim 4.6 (``pip install drake_jump[opensim]``).

Every comparison is of OpenSim's own computed values (muscle lengths and moment arms, mass
centre, inverse dynamics) against drake_jump's plant and physics.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drake_jump
from drake_jump.cli.main import main
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.export.opensim import (
    COORDINATE_RANGES,
    COORDINATES,
    INSTALL_HINT,
    import_opensim,
    path_polynomial,
    polynomial_terms,
    simulate_in_opensim,
    to_opensim,
    write_opensim_jump,
)
from drake_jump.model import physics
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.model.skeleton import GRAVITY, posture_to_positions
from drake_jump.util.errors import InputError

osim = pytest.importorskip("opensim", reason="OpenSim is not installed (pip install .[opensim])")

DATA = Path(__file__).parent / "data"
TOL = 1e-9


@pytest.fixture(scope="module")
def model():
    return drake_jump.load_model("revised")


@pytest.fixture(scope="module")
def exported(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("opensim") / "jumper.osim"
    assert to_opensim(model, path) == path
    return path


@pytest.fixture(scope="module")
def loaded(exported):
    om = osim.Model(str(exported))
    state = om.initSystem()
    return om, state


def set_q(om, state, q):
    coords = om.getCoordinateSet()
    for i, name in enumerate(COORDINATES):
        coords.get(name).setValue(state, float(q[i]), False)
        coords.get(name).setSpeedValue(state, 0.0)
    om.realizeVelocity(state)


def test_mass_and_mass_centre_at_three_postures(model, loaded):
    om, state = loaded
    assert abs(om.getTotalMass(state) - model.total_mass) < TOL
    plant = model.plant
    pc = plant.CreateDefaultContext()
    for name in ("squat", "original", "standing"):
        q = posture_to_positions(model.parameters.posture(name))
        set_q(om, state, q)
        p = om.calcMassCenterPosition(state)
        plant.SetPositions(pc, q)
        ours = plant.CalcCenterOfMassPositionInWorld(pc)
        # our (x, y, z) is OpenSim's (x, z, -y)
        theirs = np.array([p.get(0), p.get(1), p.get(2)])
        np.testing.assert_allclose(theirs, [ours[0], ours[2], -ours[1]], rtol=0, atol=TOL)


def test_lengths_and_moment_arms_at_random_postures(model, loaded):
    om, state = loaded
    table, _ = physics.pack(model.parameters)
    coords = om.getCoordinateSet()
    rng = np.random.default_rng(1)
    worst_length = worst_arm = 0.0
    for _ in range(50):
        q = np.array([rng.uniform(*COORDINATE_RANGES[c]) for c in COORDINATES])
        set_q(om, state, q)
        for i, name in enumerate(MUSCLE_NAMES):
            muscle = om.getMuscles().get(name)
            coefs = table[i, physics.COEF : physics.COEF + 9]
            grad = np.zeros(3)
            physics.mtc_length_gradient(coefs, q[1:], grad)
            worst_length = max(
                worst_length, abs(muscle.getLength(state) - physics.mtc_length(coefs, q[1:]))
            )
            assert abs(muscle.computeMomentArm(state, coords.get("q_toe"))) < TOL
            for j, c in enumerate(COORDINATES[1:]):
                arm = muscle.computeMomentArm(state, coords.get(c))
                worst_arm = max(worst_arm, abs(arm - (-grad[j])))  # moment arm = -dl/dq
    print(
        f"\nlargest residual over 50 postures: length {worst_length:.2e} m, "
        f"moment arm {worst_arm:.2e} m"
    )
    assert worst_length < TOL and worst_arm < TOL


def test_polynomial_terms_are_opensims_order():
    for dim, order in ((1, 2), (2, 2), (3, 2), (2, 1)):
        f = osim.MultivariatePolynomialFunction()
        f.setDimension(dim)
        f.setOrder(order)
        terms = polynomial_terms(dim, order)
        f.setCoefficients(osim.Vector(len(terms), 0.0))
        x = [1.7, -0.6, 2.3][:dim]
        v = osim.Vector(dim, 0.0)
        for i, xi in enumerate(x):
            v.set(i, xi)
        values = f.getTermValues(v)
        ours = [math.prod(xi**e for xi, e in zip(x, ex, strict=True)) for ex in terms]
        np.testing.assert_allclose([values.get(k) for k in range(values.size())], ours)


def test_path_polynomial_spans_only_the_muscles_joints(model):
    spans = {m: path_polynomial(model.parameters.muscle(m)).coordinates for m in MUSCLE_NAMES}
    assert spans == {
        "SOL": ("q_ankle",),
        "GAS": ("q_ankle", "q_knee"),
        "VAS": ("q_knee",),
        "RF": ("q_knee", "q_hip"),
        "GLU": ("q_hip",),
        "HAM": ("q_knee", "q_hip"),
    }


def test_gravity_joint_moments_in_the_squat(model, exported):
    om = osim.Model(str(exported))
    for i in range(om.getMuscles().getSize()):
        om.getMuscles().get(i).set_appliesForce(False)
    state = om.initSystem()
    phi = model.parameters.posture("squat")
    set_q(om, state, posture_to_positions(phi))
    om.realizeDynamics(state)
    residual = osim.InverseDynamicsSolver(om).solve(state, osim.Vector(4, 0.0))
    # at rest the mobility forces needed are minus gravity's generalized force
    theirs = -np.array([residual.get(i) for i in range(4)])
    np.testing.assert_allclose(theirs, model.gravity_generalized_forces(phi), rtol=0, atol=TOL)


def test_coordinates_and_muscle_parameters(model, loaded):
    om, state = loaded
    q0 = posture_to_positions(model.parameters.posture("squat"))
    coords = om.getCoordinateSet()
    for i, name in enumerate(COORDINATES):
        c = coords.get(name)
        assert c.getDefaultValue() == q0[i]
        assert c.getRangeMin() <= q0[i] <= c.getRangeMax()
    ce = model.parameters.contractile
    for name in MUSCLE_NAMES:
        ours = model.parameters.muscle(name)
        m = osim.DeGrooteFregly2016Muscle.safeDownCast(om.getMuscles().get(name))
        assert m.get_max_isometric_force() == ours.max_isometric_force
        assert m.get_optimal_fiber_length() == ours.optimal_ce_length
        assert m.get_tendon_slack_length() == ours.tendon_slack_length
        assert m.get_tendon_strain_at_one_norm_force() == ours.tendon_strain_at_max_force
        assert m.get_max_contraction_velocity() == ce.hill_b_rel / ce.hill_a_rel
        assert m.get_pennation_angle_at_optimal() == 0.0


@pytest.fixture(scope="module")
def optimal_jump(model):
    times = json.loads((DATA / "redesign_baseline.json").read_text())["optimize"]["seed_0"]
    control = SwitchTimeControl.create([times["switch_times_s"][m] for m in MUSCLE_NAMES])
    return control, drake_jump.simulate(model, control)


FORWARD_RUN = DATA / "opensim_forward_run.json"
"""The OpenSim run of the test below, recorded by tests/data/opensim_forward_run.py (its
command, versions, commit and machine are in the file)."""
OPENSIM_HEIGHT_TOL = 1e-3
"""m, OpenSim's apex and CM heights against the record. Made 10x coarser (1e-5) or finer
(1e-7), OpenSim's integrator accuracy moves the apex by +0.031 / -0.009 mm and the CM at
the sample times by at most 0.059 mm (the record's three runs); another machine's last
bits change the adaptive step sequence, an effect of the order of that integrator error.
1 mm is 17x the largest of those, and 1/69 of what a 20 ms late switch of every MTC
does to the apex (-69 mm)."""
OPENSIM_VELOCITY_TOL = 1e-2
"""m/s, OpenSim's vertical CM velocity against the record: 10x in accuracy moves it by
0.09 mm/s at the end and at most 0.28 mm/s at the sample times (linear interpolation
between states some 1.5-2 ms apart at 1e-5); 1 cm/s is 35x that, and 1/6 of what a
20 ms late switch does at the end (-58 mm/s)."""
END_TIME_TOL = 1e-5
"""s, drake_jump's take-off time (where the OpenSim run ends) against the record's: the
Diagram's witness locates it far closer than that on any machine, and 10 us moves
OpenSim's end state by under 0.05 mm (vz (1 + a_z / g) dt, vz < 2.7 m/s, a_z < g)."""
MODEL_APEX_TOL = 15e-3
"""m, OpenSim's apex against drake_jump's: not a tolerance of numerics but of models,
their muscle curves and activation dynamics differ (the record: -7.6 mm, README); twice
that bounds the export's mapping whatever the record, and a 20 ms late switch of the
export's excitations (-76 mm) is far outside it."""
MODEL_VELOCITY_TOL = 0.15
"""m/s, OpenSim's vertical CM velocity at drake_jump's take-off against drake_jump's
(the record: +0.068 m/s, OpenSim being lower and faster there): twice that, as above."""


def test_forward_simulation_in_opensim(model, exported, optimal_jump):
    record = json.loads(FORWARD_RUN.read_text())
    control, ours = optimal_jump
    t_to = ours.summary["takeoff_time_s"]
    # the inputs of the record: its switch times, and drake_jump's take-off as its end
    assert record["switch_times_s"] == dict(
        zip(MUSCLE_NAMES, control.switch_on_times.tolist(), strict=True)
    )
    assert t_to == pytest.approx(record["end_time_s"], abs=END_TIME_TOL)
    assert record["accuracy"] == 1e-6
    run = simulate_in_opensim(exported, model, control, ours.initial_state, t_to, accuracy=1e-6)
    for values in (run.q, run.cm_position, run.cm_velocity, run.vertical_force):
        assert np.all(np.isfinite(values))
    assert run.time[-1] == pytest.approx(t_to, abs=1e-12)
    # the start is the same static state: OpenSim's tendon forces are ours, its CM ours
    np.testing.assert_allclose(run.initial_tendon_force, ours.initial_state.tendon_force, rtol=1e-6)
    assert run.vertical_force[0] == pytest.approx(ours.ground_reaction_force[0, 1], rel=1e-5)
    np.testing.assert_allclose(run.cm_position[0], ours.cm_position[0], rtol=0, atol=TOL)
    # it extends (knee and hip open, the foot plantar-flexes) and the CM rises
    assert run.q[-1, 2] < run.q[0, 2] - 1.0
    assert run.q[-1, 3] > run.q[0, 3] + 1.0
    assert run.q[-1, 0] < run.q[0, 0]
    # against the record of this run (OpenSim's numbers, tolerances above)
    expected = record["opensim"]
    times = record["sample_times_s"]
    z = np.interp(times, run.time, run.cm_position[:, 1])
    vz = np.interp(times, run.time, run.cm_velocity[:, 1])
    apex, end_vz = run.apex_height_m, float(run.cm_velocity[-1, 1])
    print(
        f"\nOpenSim against its record: apex {apex:.5f} m "
        f"({(apex - expected['apex_height_m']) * 1000:+.3f} mm), take-off vz {end_vz:.4f} m/s "
        f"({(end_vz - expected['end_vertical_velocity_m_s']) * 1000:+.3f} mm/s), CM at "
        + ", ".join(
            f"{t:g} s {(zk - e) * 1000:+.3f} mm"
            for t, zk, e in zip(times, z, expected["cm_height_m"], strict=True)
        )
    )
    assert apex == pytest.approx(expected["apex_height_m"], abs=OPENSIM_HEIGHT_TOL)
    assert end_vz == pytest.approx(expected["end_vertical_velocity_m_s"], abs=OPENSIM_VELOCITY_TOL)
    assert float(run.cm_position[-1, 1]) == pytest.approx(
        expected["end_cm_height_m"], abs=OPENSIM_HEIGHT_TOL
    )
    np.testing.assert_allclose(z, expected["cm_height_m"], rtol=0, atol=OPENSIM_HEIGHT_TOL)
    np.testing.assert_allclose(
        vz, expected["cm_vertical_velocity_m_s"], rtol=0, atol=OPENSIM_VELOCITY_TOL
    )
    # against drake_jump's own jump: the same skeleton and start, other muscle models
    ours_apex = ours.summary["apex_height_m"]
    ours_vz = ours.summary["takeoff_vertical_velocity_m_s"]
    print(
        f"apex: drake_jump {ours_apex:.4f} m, OpenSim at drake_jump's take-off ({t_to:.4f} s) "
        f"{apex:.4f} m ({(apex - ours_apex) * 1000:+.1f} mm); take-off vz {ours_vz:.3f} "
        f"against {end_vz:.3f} m/s; OpenSim {run.wall_time_s * 1000:.0f} ms"
    )
    assert apex == pytest.approx(ours_apex, abs=MODEL_APEX_TOL)
    assert end_vz == pytest.approx(ours_vz, abs=MODEL_VELOCITY_TOL)


def test_jump_files(model, optimal_jump, tmp_path):
    _, ours = optimal_jump
    files = write_opensim_jump(ours, tmp_path / "jump")
    keep = np.concatenate([np.diff(ours.time) > 0, [True]])
    coords = osim.TimeSeriesTable(str(files["coordinates"]))
    assert list(coords.getColumnLabels()) == list(COORDINATES)
    assert coords.getTableMetaDataAsString("inDegrees") == "no"
    q = coords.getMatrix().to_numpy()
    # the STO writer prints 16 significant digits
    np.testing.assert_allclose(q, ours.q[keep], rtol=1e-15, atol=1e-15)
    excitations = osim.TimeSeriesTable(str(files["excitations"]))  # kept: it owns the matrix
    stim = excitations.getMatrix().to_numpy()
    np.testing.assert_allclose(stim, ours.stim[keep], rtol=1e-15, atol=1e-15)
    grf = osim.TimeSeriesTable(str(files["grf"]))
    fy = grf.getDependentColumn("ground_force_vy").to_numpy()
    np.testing.assert_allclose(fy, ours.ground_reaction_force[keep, 1], rtol=1e-15, atol=1e-12)
    loads = osim.ExternalLoads(str(files["external_loads"]), True)
    assert loads.getDataFileName() == files["grf"].name
    assert loads.get(0).get_applied_to_body() == "foot"


def test_cli_export_and_its_errors(tmp_path, capsys):
    out = tmp_path / "jumper.osim"
    assert main(["export", "opensim", "--model", "original", "--out", str(out)]) == 0
    om = osim.Model(str(out))
    assert om.getName() == "drake_jump_original"
    capsys.readouterr()
    assert main(["export", "opensim", "--model", "nosuch", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nosuch" in err
    bad = tmp_path / "missing" / "jumper.osim"
    assert main(["export", "opensim", "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "missing" in err and not bad.parent.exists()
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        code = main(["export", "opensim", "--out", str(locked / "jumper.osim")])
        err = capsys.readouterr().err
        if code == 0:  # root writes anywhere
            assert (locked / "jumper.osim").is_file()
        else:
            assert code == 2 and err.count("\n") == 1 and "cannot write" in err
    finally:
        locked.chmod(0o700)


def test_missing_opensim_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "opensim", None)
    with pytest.raises(InputError, match=r"pip install drake_jump\[opensim\]") as info:
        import_opensim()
    assert "\n" not in str(info.value) and INSTALL_HINT in str(info.value)


def test_gravity_is_ours(loaded):
    om, _ = loaded
    g = om.get_gravity()
    assert (g.get(0), g.get(1), g.get(2)) == (0.0, -GRAVITY, 0.0)


def test_cli_exports_a_jump(tmp_path, capsys):
    record = tmp_path / "jump.json"
    assert main(["simulate", "--json", str(record)]) == 0
    out = tmp_path / "jumper.osim"
    assert main(["export", "opensim", "--jump", str(record), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("jumper.osim", "jumper_coordinates.mot", "jumper_grf.mot"):
        assert (tmp_path / name).is_file() and name in printed
    code = main(
        ["export", "opensim", "--jump", str(record), "--model", "original", "--out", str(out)]
    )
    assert code == 2 and capsys.readouterr().err.count("\n") == 1


def test_opensim_leaves_no_log_file_in_the_working_folder(model, tmp_path):
    """OpenSim opens ./opensim.log when it is imported (a file wherever the user is):
    the package removes that sink. In a fresh process, since the sink is opened at import."""
    path = to_opensim(model, tmp_path / "jumper.osim")
    script = (
        "import sys\n"
        "from drake_jump.export.opensim import import_opensim\n"
        "import_opensim().Model(sys.argv[1]).initSystem()  # loading logs an info line\n"
    )
    subprocess.run([sys.executable, "-c", script, str(path)], cwd=tmp_path, check=True)
    assert not (tmp_path / "opensim.log").exists()
