"""Scaling the parameter set to a subject (drake_jump.model.scaling, drake-jump scale)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

import drake_jump
from drake_jump.cli.main import main
from drake_jump.model.params import MUSCLE_NAMES, SEGMENT_NAMES, load_parameters
from drake_jump.model.posture import cm_offset_from_toe, segment_mass_properties
from drake_jump.model.scaling import (
    AGONISTS,
    MUSCLE_SEGMENT,
    REFERENCE_HEIGHT_M,
    Subject,
    agonist_moments,
    reference_mass,
    reference_segment_lengths,
    scale_parameters,
    write_scaled,
)
from drake_jump.model.skeleton import add_skeleton, segment_com_offsets
from drake_jump.util.errors import InputError

PROVENANCE_KEYS = ("name", "description", "skeleton")


def _plant_numbers(parameters):
    skeleton = add_skeleton(DiagramBuilder(), parameters)
    return (
        segment_mass_properties(parameters),
        segment_com_offsets(skeleton.plant).tolist(),
        skeleton.segment_lengths.tolist(),
    )


def _schema(parameters) -> dict:
    data = parameters.to_dict()
    for key in PROVENANCE_KEYS:
        data.pop(key)
    return data


@pytest.mark.parametrize("name", ["revised", "original"])
def test_reference_subject_gives_back_the_reference_exactly(name, tmp_path):
    reference = load_parameters(name)
    subject = Subject(reference_mass(reference), REFERENCE_HEIGHT_M)
    scaled = write_scaled(scale_parameters(reference, subject), tmp_path / "subject.yaml")
    assert _schema(scaled) == _schema(reference)
    assert _plant_numbers(scaled) == _plant_numbers(reference)
    assert set(scale_parameters(reference, subject).force_scale.values()) == {1.0}


def test_reference_lengths_and_moments_give_back_the_reference(tmp_path):
    reference = load_parameters("revised")
    subject = Subject(
        reference_mass(reference),
        1.75,  # ignored for lengths when they are given
        segment_lengths=reference_segment_lengths(reference),
        isometric_moments=agonist_moments(reference),
    )
    scaled = write_scaled(scale_parameters(reference, subject), tmp_path / "subject.yaml")
    assert _plant_numbers(scaled) == _plant_numbers(reference)
    for m in MUSCLE_NAMES:
        ours, theirs = scaled.muscle(m), reference.muscle(m)
        assert ours.max_isometric_force == pytest.approx(theirs.max_isometric_force, rel=1e-13)
        assert ours.mtc_length == theirs.mtc_length
        assert ours.optimal_ce_length == theirs.optimal_ce_length


def test_reference_subject_jumps_like_the_reference(tmp_path, run_a_switch_times):
    reference = drake_jump.load_model("revised")
    subject = Subject(reference.total_mass, REFERENCE_HEIGHT_M)
    parameters = write_scaled(
        scale_parameters(reference.parameters, subject), tmp_path / "subject.yaml"
    )
    ours = drake_jump.simulate(drake_jump.load_model(parameters.source), run_a_switch_times)
    theirs = drake_jump.simulate(reference, run_a_switch_times)
    assert ours.summary["apex_height_m"] == theirs.summary["apex_height_m"]
    assert ours.summary["takeoff_time_s"] == theirs.summary["takeoff_time_s"]


def test_the_scaling_rules(tmp_path):
    reference = load_parameters("revised")
    ref_lengths = reference_segment_lengths(reference)
    lengths = (0.16, 0.42, 0.47, 0.80)
    subject = Subject(64.0, 1.70, segment_lengths=lengths, isometric_moments={"knee": 320.0})
    scaled_set = scale_parameters(reference, subject)
    scaled = write_scaled(scaled_set, tmp_path / "subject.yaml")
    s = {seg: lengths[i] / ref_lengths[i] for i, seg in enumerate(SEGMENT_NAMES)}
    mu = 64.0 / reference_mass(reference)
    before, after = segment_mass_properties(reference), segment_mass_properties(scaled)
    for seg in SEGMENT_NAMES:
        assert after[seg][0] == pytest.approx(before[seg][0] * mu, rel=1e-12)
        assert after[seg][1] == pytest.approx(before[seg][1] * mu * s[seg] ** 2, rel=1e-12)
    assert sum(m for m, _ in after.values()) == pytest.approx(64.0, rel=1e-12)
    plant_before = add_skeleton(DiagramBuilder(), reference)
    plant_after = add_skeleton(DiagramBuilder(), scaled)
    np.testing.assert_allclose(plant_after.segment_lengths[:3], lengths[:3], rtol=1e-12)
    np.testing.assert_allclose(
        segment_com_offsets(plant_after.plant),
        segment_com_offsets(plant_before.plant) * np.array([s[g] for g in SEGMENT_NAMES]),
        rtol=1e-12,
    )
    for m in MUSCLE_NAMES:
        k = s[MUSCLE_SEGMENT[m]]
        ours, theirs = scaled.muscle(m), reference.muscle(m)
        for joint, coefficients in theirs.mtc_length.items():
            np.testing.assert_allclose(ours.mtc_length[joint], np.array(coefficients) * k)
        assert ours.optimal_ce_length == pytest.approx(theirs.optimal_ce_length * k)
        assert ours.tendon_slack_length == pytest.approx(theirs.tendon_slack_length * k)
        if m not in AGONISTS["knee"]:  # the size rule: PCSA ~ mass / length
            assert ours.max_isometric_force == pytest.approx(
                theirs.max_isometric_force * mu / k, rel=1e-12
            )
    # the knee's measured moment, shared in the reference's proportions
    assert agonist_moments(scaled)["knee"] == pytest.approx(320.0, rel=1e-12)
    ratio = [
        scaled.muscle(m).max_isometric_force / reference.muscle(m).max_isometric_force
        for m in AGONISTS["knee"]
    ]
    assert ratio[0] == pytest.approx(ratio[1], rel=1e-12)  # both lie along the thigh
    # unequal segment factors: the default posture re-balanced on the toe, joint angles kept
    posture = scaled.posture()
    assert abs(cm_offset_from_toe(scaled, posture)) < 1e-9
    assert abs(cm_offset_from_toe(reference, posture)) > 1e-4
    np.testing.assert_allclose(np.diff(posture), np.diff(reference.posture()), atol=1e-12)
    heel = scaled.heel_contact.toe_to_heel_distance
    assert heel == pytest.approx(reference.heel_contact.toe_to_heel_distance * s["foot"])


def test_height_alone_scales_every_segment_alike(tmp_path):
    reference = load_parameters("revised")
    scaled_set = scale_parameters(reference, Subject(90.0, 1.90))
    assert set(scaled_set.length_scale.values()) == {1.90 / REFERENCE_HEIGHT_M}
    scaled = write_scaled(scaled_set, tmp_path / "tall.yaml")
    assert scaled.postures == reference.postures
    assert cm_offset_from_toe(scaled, scaled.posture()) == pytest.approx(
        cm_offset_from_toe(reference, reference.posture()) * 1.90 / REFERENCE_HEIGHT_M, abs=1e-12
    )


BAD_SUBJECTS = [
    # (the Subject's arguments, the message's subject and problem, with the value given)
    ({"body_mass": 0.0, "height": 1.8}, r"body mass: must be a finite number > 0 kg, got 0\.0"),
    ({"body_mass": -70.0, "height": 1.8}, r"body mass: must be a finite number > 0 kg, got -70"),
    ({"body_mass": math.nan, "height": 1.8}, r"body mass: must be a finite number > 0 kg, got nan"),
    ({"body_mass": 70.0, "height": 0.99}, r"height: must lie in 1\.0-2\.5 m, got 0\.99"),
    ({"body_mass": 70.0, "height": 2.51}, r"height: must lie in 1\.0-2\.5 m, got 2\.51"),
    (
        {"body_mass": 70.0, "height": 1.8, "segment_lengths": (0.1, 0.4, 0.4)},
        r"segment lengths: expected 4 \(foot, shank, thigh, HAT\), got 3",
    ),
    (
        {"body_mass": 70.0, "height": 1.8, "segment_lengths": (0.1, 0.4, -0.4, 0.8)},
        r"segment length of the thigh: must be > 0 m, got -0\.4",
    ),
    (
        {"body_mass": 70.0, "height": 1.8, "isometric_moments": {"elbow": 50.0}},
        r"isometric moments: unknown joint 'elbow'",
    ),
    (
        {"body_mass": 70.0, "height": 1.8, "isometric_moments": {"knee": 0.0}},
        r"isometric moment at the knee: must be > 0 N m, got 0\.0",
    ),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_SUBJECTS)
def test_bad_subjects_are_one_line_errors(kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        Subject(**kwargs)
    assert "\n" not in str(err.value)


def test_the_bad_subject_messages_tell_the_errors_apart():
    """Each case's ``match`` fails on the other cases' errors (those of another subject
    or value): the test above checks which error, not only that there is one."""
    messages = []
    for kwargs, _ in BAD_SUBJECTS:
        with pytest.raises(InputError) as err:
            Subject(**kwargs)
        messages.append(str(err.value))
    for i, (_, pattern) in enumerate(BAD_SUBJECTS):
        matched = [j for j, text in enumerate(messages) if re.search(pattern, text)]
        assert matched == [i], (pattern, [messages[j] for j in matched])


def test_scale_command_writes_a_loadable_set(tmp_path, capsys):
    out = tmp_path / "athlete.yaml"
    code = main(
        [
            "scale",
            "--body-mass",
            "75",
            "--height",
            "1.78",
            "--isometric-moments",
            "ankle=300,knee=420,hip=500",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert (tmp_path / "athlete.sdf").is_file()
    model = drake_jump.load_model(str(out))
    assert model.total_mass == pytest.approx(75.0, rel=1e-12)
    moments = agonist_moments(model.parameters)
    assert moments == pytest.approx({"ankle": 300.0, "knee": 420.0, "hip": 500.0}, rel=1e-12)
    assert "static start" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["athlete.sdf", "athlete.yaml"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--body-mass", "0", "--height", "1.8"],
            r"body mass: must be a finite number > 0 kg, got 0\.0$",
        ),
        (["--body-mass", "-3", "--height", "1.8"], r"body mass: .*got -3\.0$"),
        (["--body-mass", "70", "--height", "0.5"], r"height: must lie in 1\.0-2\.5 m, got 0\.5$"),
        (["--body-mass", "70", "--height", "3"], r"height: must lie in 1\.0-2\.5 m, got 3\.0$"),
        (
            ["--body-mass", "70", "--height", "1.8", "--segment-lengths", "0.1,0.4"],
            r"--segment-lengths '0\.1,0\.4': expected 4 comma-separated lengths",
        ),
        (
            ["--body-mass", "70", "--height", "1.8", "--isometric-moments", "knee"],
            r"--isometric-moments 'knee': expected JOINT=NM",
        ),
        (
            ["--body-mass", "70", "--height", "1.8", "--isometric-moments", "neck=3"],
            r"--isometric-moments: unknown joint 'neck'",
        ),
        (  # a valid subject too weak at the knee to hold the squat
            ["--body-mass", "70", "--height", "1.8", "--isometric-moments", "knee=20"],
            r"no static equilibrium in squat .*the MTCs cannot balance the gravitational moments",
        ),
    ],
)
def test_scale_command_bad_input(extra, message, tmp_path, capsys):
    out = tmp_path / "s.yaml"
    assert main(["scale", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-jump scale: error: ") and "\n" not in err
    assert re.search(message, err.removeprefix("drake-jump scale: error: ")), err
    assert list(tmp_path.iterdir()) == []
