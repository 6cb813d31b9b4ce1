"""The demonstration model of the efficacy ratio (drake_jump.demo): energy balance, the
wire's tension, the slack wire, the interior optimum and its explanation by efficacy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_jump.cli.main import main
from drake_jump.demo.jump import initial_wire_distance, simulate_demo
from drake_jump.demo.model import build_demo_diagram
from drake_jump.model.skeleton import GRAVITY

SLACKS = (0.01, 0.02, 0.04)
"""m of slack at release: short, near the optimum, long."""


@pytest.fixture(scope="module")
def demo():
    return build_demo_diagram()


@pytest.fixture(scope="module")
def jumps(demo):
    d0 = initial_wire_distance(demo)
    out = {s: simulate_demo(demo, d0 + s) for s in SLACKS}
    out[math.inf] = simulate_demo(demo, math.inf)
    return out


def test_ports(demo):
    forces = demo.forces
    assert [forces.get_input_port(i).get_name() for i in range(forces.num_input_ports())] == [
        "multibody_state"
    ]
    names = [forces.get_output_port(i).get_name() for i in range(forces.num_output_ports())]
    assert names == ["generalized_force", "toe_force", "wire_force", "spring_torque"]
    assert [demo.plant.get_joint(j).name() for j in demo.plant.GetJointIndices()] == [
        "rail",
        "hip",
        "knee",
        "ankle",
    ]


@pytest.mark.heavy
def test_energy_at_takeoff_equals_spring_energy_released(jumps):
    for jump in jumps.values():
        n = jump.numbers
        assert jump.took_off
        total = n["kinetic_energy_J"] + n["potential_energy_gain_J"] + n["wire_energy_J"]
        assert abs(total - n["spring_energy_released_J"]) <= 1e-6 * n["spring_energy_released_J"]
        assert abs(n["toe_work_J"]) <= 1e-6 * n["spring_energy_released_J"]
        # Koenig: effective gain + the three other parts = kinetic + potential gain
        parts = (
            n["effective_energy_gain_J"]
            + n["rotational_energy_J"]
            + n["cm_horizontal_kinetic_energy_J"]
            + n["relative_motion_energy_J"]
        )
        assert parts == pytest.approx(
            n["kinetic_energy_J"] + n["potential_energy_gain_J"], abs=1e-9 * total
        )


def test_wire_force_never_negative(jumps):
    for slack in SLACKS:
        assert jumps[slack].wire_force.min() >= 0.0
        assert jumps[slack].wire_force.max() > 1000.0  # the wire did pull


def test_slack_wire_gives_the_jump_without_it(demo, jumps):
    free = jumps[math.inf]
    distance = np.linalg.norm(free.wire_points[:, 1] - free.wire_points[:, 0], axis=1)
    slack = simulate_demo(demo, float(distance.max()) + 0.01)
    assert slack.wire_force.max() == 0.0
    assert slack.numbers["apex_height_m"] == pytest.approx(free.numbers["apex_height_m"], abs=1e-12)
    np.testing.assert_allclose(slack.q, free.q, atol=1e-12)


def test_height_has_an_interior_maximum(jumps):
    apex = {s: jumps[s].numbers["apex_height_m"] for s in SLACKS}
    assert apex[0.02] > apex[0.01] + 0.005
    assert apex[0.02] > apex[0.04] + 0.01
    assert apex[0.02] > jumps[math.inf].numbers["apex_height_m"] + 0.1


def test_efficacy_explains_the_differences(demo, jumps):
    mass = demo.plant.CalcTotalMass(demo.plant.CreateDefaultContext())
    released = np.array([jumps[s].numbers["spring_energy_released_J"] for s in SLACKS])
    # the same energy released (the spring slack by take-off, or nearly)
    assert np.ptp(released) <= 0.005 * released.mean()
    z0 = {jumps[s].numbers["initial_cm_height_m"] for s in SLACKS}
    assert np.ptp(list(z0)) < 1e-12  # one start posture
    for s in SLACKS:
        n = jumps[s].numbers
        rise = n["apex_height_m"] - n["initial_cm_height_m"]
        assert mass * GRAVITY * rise == pytest.approx(
            n["efficacy_ratio"] * n["spring_energy_released_J"], rel=1e-9
        )
    # the differences in height come from the effective share, not from the energy
    apex = np.array([jumps[s].numbers["apex_height_m"] for s in SLACKS])
    efficacy = np.array([jumps[s].numbers["efficacy_ratio"] for s in SLACKS])
    assert list(np.argsort(apex)) == list(np.argsort(efficacy))
    from_energy = np.ptp(released) / (mass * GRAVITY)
    assert np.ptp(apex) > 10 * from_energy
    # the lost share ends as segment rotation and motion relative to the CM
    for s in (0.01, 0.04):
        lost = (
            jumps[s].numbers["rotational_energy_J"] + jumps[s].numbers["relative_motion_energy_J"]
        )
        best = jumps[0.02].numbers
        assert lost > best["rotational_energy_J"] + best["relative_motion_energy_J"]


@pytest.mark.parametrize(
    ("lengths", "message"),
    [
        ("abc", "--wire-lengths: 'abc' is not a number of metres"),
        ("0.1", "wire length 0.1 m: shorter than the attachment distance at release"),
        ("-1", "--wire-lengths: '-1' must be a finite length > 0 m"),
        ("", "--wire-lengths: give at least one length"),
    ],
)
def test_cli_bad_wire_lengths(lengths, message, tmp_path, capsys):
    assert main(["demo", "efficacy", "--wire-lengths", lengths, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"drake-jump demo: error: {message}") and "\n" not in err, err
    assert list(tmp_path.iterdir()) == []  # refused before writing anything


def test_cli_writes_the_folder(tmp_path, capsys):
    assert main(["demo", "efficacy", "--wire-lengths", "none", "--out", str(tmp_path)]) == 0
    for name in ("sweep.json", "sweep.md", "efficacy.png", "sticks.png"):
        assert (tmp_path / name).is_file()


def test_cli_refuses_a_foreign_folder_before_sweeping(tmp_path, capsys, monkeypatch):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    swept = []
    monkeypatch.setattr("drake_jump.cli.demo.sweep", lambda lengths: swept.append(lengths))
    assert main(["demo", "efficacy", "--wire-lengths", "none", "--out", str(foreign)]) == 2
    assert "not a demonstration folder" in capsys.readouterr().err
    assert swept == [] and (foreign / "notes.txt").read_text() == "keep me"


def test_cli_replaces_its_own_folder_whole(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "efficacy", "--wire-lengths", "none", "--out", str(out)]) == 0
    (out / "stale.txt").write_text("from before")
    assert main(["demo", "efficacy", "--wire-lengths", "none", "--out", str(out)]) == 0
    assert (out / "sweep.json").is_file() and not (out / "stale.txt").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries
