"""Manipulations: each changes exactly what it names, on a copy; order; geometry; errors."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from drake_jump.model import physics
from drake_jump.model.manipulations import (
    LEG_SEGMENTS,
    TRUNK_SEGMENT,
    apply_manipulations,
    normalise_manipulations,
    parse_manipulation,
    posture_manipulation,
)
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES, SEGMENT_NAMES, load_parameters
from drake_jump.model.posture import (
    balance_on_toe,
    segment_mass_properties,
    squat_depth_posture,
    squat_depth_series,
)
from drake_jump.model.skeleton import (
    geometry_angles,
    posture_to_positions,
    segment_com_offsets,
    total_mass,
)
from drake_jump.sim.model import manipulated_model
from drake_jump.sim.simulation import Model
from drake_jump.util.errors import EquilibriumError, InputError, ParameterError

SQUAT = (2.5277, 0.8295, 2.5385, 0.7504)
KNEE = JOINT_NAMES.index("knee")
ANKLE = JOINT_NAMES.index("ankle")


@pytest.fixture(scope="module")
def base():
    return load_parameters("revised")


@pytest.fixture(scope="module")
def sdf_props(base):
    """(mass, inertia) per segment of the unmanipulated plant."""
    return segment_mass_properties(base)


def flatten(data, prefix=()):
    """{path tuple: leaf value} of a nested mapping/list (paths as tuples: names may hold dots)."""
    out = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(flatten(v, prefix + (k,)))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out.update(flatten(v, prefix + (i,)))
    else:
        out[prefix] = data
    return out


def changed(before: dict, after: dict) -> set:
    a, b = flatten(before), flatten(after)
    return {k for k in a.keys() | b.keys() if a.get(k, "<absent>") != b.get(k, "<absent>")}


def fmax(name):
    return ("muscles", name, "max_isometric_force")


def strain(name):
    return ("muscles", name, "tendon_strain_at_max_force")


def knee_coefficients(name):
    return {("muscles", name, "mtc_length", "knee", i) for i in range(3)}


def apply_checked(base, strings):
    """Apply, and check that the caller's parameters (and their inner dicts) are untouched."""
    before = copy.deepcopy(base.to_dict())
    inner = (base.postures, base.segments, [m.mtc_length for m in base.muscles])
    inner_copy = copy.deepcopy(inner)
    applied = apply_manipulations(base, strings)
    assert base.to_dict() == before
    assert inner == inner_copy
    assert applied.parameters is not base
    return before, applied


# ------------------------------------------------------------------ exactly what they name


def test_strengthen_scales_only_the_named_max_forces(base):
    before, applied = apply_checked(base, ["strengthen:VAS,RF:1.2"])
    after = applied.parameters.to_dict()
    assert changed(before, after) == {fmax("VAS"), fmax("RF")}
    for name in ("VAS", "RF"):
        assert after["muscles"][name]["max_isometric_force"] == (
            1.2 * before["muscles"][name]["max_isometric_force"]
        )
    # the SE stiffness follows F_max at the same strain
    vas_old, vas_new = base.muscle("VAS"), applied.parameters.muscle("VAS")
    assert vas_new.se_stiffness == pytest.approx(1.2 * vas_old.se_stiffness, rel=1e-12)
    assert applied.manipulations == ("strengthen:VAS,RF:1.2",)


def test_strengthen_all(base):
    before, applied = apply_checked(base, ["strengthen:ALL:0.9"])
    assert changed(before, applied.parameters.to_dict()) == {fmax(m) for m in MUSCLE_NAMES}


@pytest.mark.parametrize(
    ("text", "muscles"),
    [("tendon-compliance:ALL:1.5", MUSCLE_NAMES), ("tendon-compliance:GAS,SOL:2", ("SOL", "GAS"))],
)
def test_tendon_compliance_scales_only_the_named_strains(base, text, muscles):
    factor = float(text.rsplit(":", 1)[1])
    before, applied = apply_checked(base, [text])
    after = applied.parameters.to_dict()
    assert changed(before, after) == {strain(m) for m in muscles}
    for m in muscles:
        assert after["muscles"][m]["tendon_strain_at_max_force"] == (
            factor * before["muscles"][m]["tendon_strain_at_max_force"]
        )
        old, new = base.muscle(m), applied.parameters.muscle(m)
        assert new.se_stiffness == pytest.approx(old.se_stiffness / factor**2, rel=1e-12)


def test_monoarticular_gas_changes_only_the_gas_knee_terms(base):
    before, applied = apply_checked(base, ["monoarticular-gas"])
    assert changed(before, applied.parameters.to_dict()) == knee_coefficients("GAS")
    a1, a2 = applied.parameters.muscle("GAS").mtc_length["knee"][1:]
    assert (a1, a2) == (0.0, 0.0)


def test_posture_by_name_changes_only_the_default_posture(base):
    before, applied = apply_checked(base, ["posture:original"])
    assert changed(before, applied.parameters.to_dict()) == {("default_posture",)}
    assert applied.settings.posture == base.posture("original")
    assert applied.settings.posture_name == "original"


def test_explicit_posture_is_stored_and_becomes_the_default(base):
    phi = (2.4, 0.9, 2.5, 0.8)
    text = posture_manipulation(phi)
    before, applied = apply_checked(base, [text])
    key = applied.settings.posture_name
    assert changed(before, applied.parameters.to_dict()) == {("default_posture",)} | {
        ("postures", key, i) for i in range(4)
    }
    assert applied.settings.posture == phi
    assert applied.parameters.posture() == phi
    assert parse_manipulation(text).angles == phi


def test_depth_posture_is_stored_and_becomes_the_default(base):
    before, applied = apply_checked(base, ["posture:depth=0.8"])
    key = applied.settings.posture_name
    assert key not in base.postures
    assert changed(before, applied.parameters.to_dict()) == {("default_posture",)} | {
        ("postures", key, i) for i in range(4)
    }
    assert applied.settings.posture == squat_depth_posture(base, 0.8)


def test_ramp_rate_is_a_setting_not_a_parameter(base):
    before, applied = apply_checked(base, ["ramp-rate:20"])
    assert changed(before, applied.parameters.to_dict()) == set()
    assert applied.settings.ramp_rate == 20.0
    assert apply_manipulations(base, []).settings.ramp_rate == math.inf
    assert applied.settings.simulate_options() == {"posture": "squat", "ramp_rate": 20.0}


def test_one_leg_changes_forces_and_segments_only(base, sdf_props):
    before, applied = apply_checked(base, ["one-leg"])
    after = applied.parameters.to_dict()
    expected = {fmax(m) for m in MUSCLE_NAMES}
    expected |= {("segments", s, f) for s in SEGMENT_NAMES for f in ("mass", "inertia")}
    assert changed(before, after) == expected
    for m in MUSCLE_NAMES:
        assert after["muscles"][m]["max_isometric_force"] == (
            0.5 * before["muscles"][m]["max_isometric_force"]
        )
    for seg in LEG_SEGMENTS:
        mass, inertia = sdf_props[seg]
        assert after["segments"][seg] == {"mass": 0.5 * mass, "inertia": 0.5 * inertia}


def test_one_leg_keeps_the_total_mass_in_the_plant(base, sdf_props):
    applied = apply_manipulations(base, ["one-leg"])
    plant_before = Model(base).jumper.plant
    plant_after = Model(applied.parameters).jumper.plant
    assert total_mass(plant_after) == pytest.approx(total_mass(plant_before), rel=1e-12)
    carried = sum(0.5 * sdf_props[s][0] for s in LEG_SEGMENTS)
    hat = plant_after.GetBodyByName(TRUNK_SEGMENT)
    assert hat.default_mass() == pytest.approx(sdf_props[TRUNK_SEGMENT][0] + carried, rel=1e-12)
    for seg in LEG_SEGMENTS:
        assert plant_after.GetBodyByName(seg).default_mass() == pytest.approx(
            0.5 * sdf_props[seg][0], rel=1e-12
        )
    # the plant got the overrides of inertia too, and no CM moved
    props = segment_mass_properties(applied.parameters)
    mass0, inertia0 = sdf_props[TRUNK_SEGMENT]
    assert props[TRUNK_SEGMENT][1] == pytest.approx(inertia0 * (mass0 + carried) / mass0, rel=1e-12)
    for seg in LEG_SEGMENTS:
        assert props[seg][1] == pytest.approx(0.5 * sdf_props[seg][1], rel=1e-12)
    np.testing.assert_array_equal(
        segment_com_offsets(plant_after), segment_com_offsets(plant_before)
    )
    for m in MUSCLE_NAMES:
        assert applied.parameters.muscle(m).max_isometric_force == (
            0.5 * base.muscle(m).max_isometric_force
        )


@pytest.mark.parametrize(
    ("text", "path", "expected"),
    [
        ("set:muscles.VAS.max_isometric_force=10000", fmax("VAS"), lambda old: 10000.0),
        ("set:contractile.hill_a_rel=0.3", ("contractile", "hill_a_rel"), lambda old: 0.3),
        (
            "scale:activation.rate_constant=0.5",
            ("activation", "rate_constant"),
            lambda old: 0.5 * old,
        ),
        ("set:muscles.GAS.mtc_length.knee.1=0", ("muscles", "GAS", "mtc_length", "knee", 1), None),
    ],
)
def test_set_and_scale_change_only_their_path(base, text, path, expected):
    before, applied = apply_checked(base, [text])
    after = applied.parameters.to_dict()
    assert changed(before, after) == {path}
    new = flatten(after)[path]
    old = flatten(before)[path]
    assert new == (expected(old) if expected else 0.0)


def test_scale_of_a_list_scales_each_entry(base):
    before, applied = apply_checked(base, ["scale:muscles.GAS.mtc_length.knee=0.5"])
    assert changed(before, applied.parameters.to_dict()) == knee_coefficients("GAS")
    old = base.muscle("GAS").mtc_length["knee"]
    assert applied.parameters.muscle("GAS").mtc_length["knee"] == tuple(0.5 * a for a in old)


def test_set_of_a_string_field(base):
    before, applied = apply_checked(base, ["set:default_posture=original"])
    assert changed(before, applied.parameters.to_dict()) == {("default_posture",)}
    assert applied.settings.posture == base.posture("original")


def test_segment_paths_default_to_the_sdf_values(base, sdf_props):
    before, applied = apply_checked(base, ["scale:segments.thigh.inertia=2"])
    assert changed(before, applied.parameters.to_dict()) == {("segments", "thigh", "inertia")}
    assert applied.parameters.segments["thigh"].inertia == 2 * sdf_props["thigh"][1]
    assert applied.parameters.segments["thigh"].mass is None
    props = segment_mass_properties(applied.parameters)
    assert props["thigh"][1] == pytest.approx(2 * sdf_props["thigh"][1], rel=1e-12)
    assert props["thigh"][0] == sdf_props["thigh"][0]
    _, applied = apply_checked(base, ["set:segments.hat.mass=60"])
    assert segment_mass_properties(applied.parameters)["hat"][0] == pytest.approx(60.0)


# ------------------------------------------------------------------ composition


def test_parameter_manipulations_apply_in_the_given_order(base):
    one = apply_manipulations(
        base, ["set:muscles.VAS.max_isometric_force=10000", "strengthen:VAS:1.2"]
    )
    two = apply_manipulations(
        base, ["strengthen:VAS:1.2", "set:muscles.VAS.max_isometric_force=10000"]
    )
    assert one.parameters.muscle("VAS").max_isometric_force == 1.2 * 10000.0
    assert two.parameters.muscle("VAS").max_isometric_force == 10000.0
    assert one.manipulations == (
        "set:muscles.VAS.max_isometric_force=10000",
        "strengthen:VAS:1.2",
    )


def test_repeated_factors_compose(base):
    applied = apply_manipulations(base, ["strengthen:VAS:1.2", "strengthen:VAS,RF:1.5"])
    assert applied.parameters.muscle("VAS").max_isometric_force == pytest.approx(
        1.2 * 1.5 * base.muscle("VAS").max_isometric_force, rel=1e-15
    )
    assert applied.parameters.muscle("RF").max_isometric_force == pytest.approx(
        1.5 * base.muscle("RF").max_isometric_force, rel=1e-15
    )


def test_composed_manipulations_each_change_their_own_fields(base):
    before, applied = apply_checked(
        base, ["strengthen:VAS,RF:1.2", "tendon-compliance:ALL:2", "ramp-rate:10"]
    )
    assert changed(before, applied.parameters.to_dict()) == {fmax("VAS"), fmax("RF")} | {
        strain(m) for m in MUSCLE_NAMES
    }
    assert applied.settings.ramp_rate == 10.0


def test_monoarticular_gas_freezes_at_the_start_posture_wherever_it_stands(base):
    first = apply_manipulations(base, ["monoarticular-gas", "posture:original"])
    last = apply_manipulations(base, ["posture:original", "monoarticular-gas"])
    assert first.parameters == last.parameters
    assert first.manipulations == last.manipulations == ("posture:original", "monoarticular-gas")
    squat = apply_manipulations(base, ["monoarticular-gas"])
    assert first.parameters.muscle("GAS").mtc_length != squat.parameters.muscle("GAS").mtc_length


def test_depth_posture_is_balanced_with_the_manipulated_masses(base):
    for strings in (["one-leg", "posture:depth=0.8"], ["posture:depth=0.8", "one-leg"]):
        applied = apply_manipulations(base, strings)
        assert abs(cm_x(applied.parameters, applied.settings.posture)) < 1e-6
    two_legs = apply_manipulations(base, ["posture:depth=0.8"]).settings.posture
    one_leg = apply_manipulations(base, ["one-leg", "posture:depth=0.8"]).settings.posture
    assert two_legs[0] != one_leg[0]  # HAT heavier: the body turns to keep the CM over the toe
    assert np.allclose(np.diff(two_legs), np.diff(one_leg), rtol=0, atol=1e-12)


def test_model_records_the_normalised_manipulations(base):
    applied = apply_manipulations(base, ["strengthen: RF , VAS :1.20", "ramp-rate:20.0"])
    model = manipulated_model(applied)
    assert model.manipulations == ("strengthen:VAS,RF:1.2", "ramp-rate:20")
    assert model.parameters is applied.parameters
    params, settings, strings = applied  # unpacks as a triple
    assert strings == model.manipulations


# ------------------------------------------------------------------ geometry


def gas_length(params, phi):
    table, _ = physics.pack(params)
    i = MUSCLE_NAMES.index("GAS")
    return physics.mtc_length(
        table[i, physics.COEF : physics.COEF + 9], geometry_angles(posture_to_positions(phi))
    )


def gas_gradient(params, phi):
    table, _ = physics.pack(params)
    i = MUSCLE_NAMES.index("GAS")
    out = np.zeros(len(JOINT_NAMES))
    physics.mtc_length_gradient(
        table[i, physics.COEF : physics.COEF + 9], geometry_angles(posture_to_positions(phi)), out
    )
    return out


def with_knee(phi, knee):
    """The posture with the knee geometry angle replaced (foot and shank kept)."""
    q = posture_to_positions(phi)
    q[1 + KNEE] = knee
    return np.cumsum(q)


@pytest.mark.parametrize("posture", [None, "original"])
def test_monoarticular_gas_no_longer_depends_on_the_knee(base, posture):
    strings = ["monoarticular-gas"] + ([f"posture:{posture}"] if posture else [])
    applied = apply_manipulations(base, strings)
    start = applied.settings.posture
    assert start == base.posture(posture)
    new = applied.parameters
    l0 = gas_length(base, start)
    assert gas_length(new, start) == pytest.approx(l0, abs=1e-15)
    knee0 = geometry_angles(posture_to_positions(start))[KNEE]
    for knee in knee0 + np.array([-0.8, -0.3, 0.4, 1.0]):
        phi = with_knee(start, knee)
        assert gas_length(new, phi) == pytest.approx(l0, abs=1e-15)
        assert gas_length(base, phi) != pytest.approx(l0, abs=1e-6)  # it did depend on it
        grad = gas_gradient(new, phi)
        assert grad[KNEE] == 0.0
        assert grad[ANKLE] == gas_gradient(base, phi)[ANKLE]


def cm_x(params, phi):
    """Horizontal CM position relative to the toe, m, from the Drake plant of a Model."""
    plant = Model(params).jumper.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, posture_to_positions(phi))
    toe = plant.GetBodyByName("foot").EvalPoseInWorld(context).translation()
    return float(plant.CalcCenterOfMassPositionInWorld(context)[0] - toe[0])


DEPTHS = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)


def test_squat_depth_series_keeps_the_cm_above_the_toe(base):
    series = squat_depth_series(base, DEPTHS)
    assert len(series) == len(DEPTHS)
    ref_joints = np.diff(base.posture())
    heights = []
    for depth, phi in zip(DEPTHS, series, strict=True):
        assert abs(cm_x(base, phi)) < 1e-6
        np.testing.assert_allclose(np.diff(phi), depth * ref_joints, rtol=0, atol=1e-12)
        plant = Model(base).jumper.plant
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, posture_to_positions(phi))
        heights.append(plant.CalcCenterOfMassPositionInWorld(context)[2])
    assert np.all(np.diff(heights) < 0)  # deeper squats start lower
    # depth 1 is the reference, re-balanced: the squat's CM is almost exactly above the toe
    assert np.allclose(series[DEPTHS.index(1.0)], base.posture(), rtol=0, atol=1e-3)


def test_balance_on_toe_fixes_an_unbalanced_posture(base):
    original = base.posture("original")
    # docs/model.md: the original posture needs heel support
    assert abs(cm_x(base, original)) > 1e-3
    balanced = balance_on_toe(base, original)
    assert abs(cm_x(base, balanced)) < 1e-6
    np.testing.assert_allclose(np.diff(balanced), np.diff(original), rtol=0, atol=1e-12)


def test_series_postures_parse_back_and_have_an_equilibrium(base):
    phi = squat_depth_series(base, [0.8])[0]
    applied = apply_manipulations(base, [posture_manipulation(phi)])
    assert applied.settings.posture == phi
    state = manipulated_model(applied, check_equilibrium=True).equilibrium(
        applied.settings.posture_name
    )
    assert state.posture_phi == phi


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    "text",
    [
        "stronger:VAS:1.2",
        "strengthen:VASTUS:1.2",
        "strengthen:VAS,ALL:1.2",
        "strengthen:VAS:1,2",
        "strengthen:VAS:abc",
        "strengthen:VAS:-1",
        "strengthen:VAS:0",
        "strengthen:VAS:nan",
        "strengthen:1.2",
        "strengthen",
        "tendon-compliance:ALL:inf",
        "monoarticular-gas:1",
        "one-leg:yes",
        "posture:nowhere",
        "posture:1,2,3",
        "posture:1,2,x,4",
        "posture:depth=-1",
        "posture:depth=3",
        "ramp-rate:-5",
        "ramp-rate:fast",
        "set:muscles.VAS.max_force=1",
        "set:muscles.VAS.max_force=1.0",
        "scale:activation.rate=2.0",
        "set:muscles.XYZ.max_isometric_force=1",
        "set:muscles.GAS.mtc_length.knee.3=0",
        "set:muscles.VAS.max_isometric_force",
        "set:muscles.VAS.max_isometric_force=abc",
        "set:muscles.VAS=1",
        "set:muscles..VAS=1",
        "set:segments.toe.mass=1",
        "scale:name=2",
        "scale:activation.rate_constant=x",
        "scale:source=2",
        "",
    ],
)
def test_bad_strings_give_one_line_naming_the_string(base, text):
    with pytest.raises(InputError) as info:
        apply_manipulations(base, [text])
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"manipulation {text!r}: ")


def test_unknown_path_error_names_the_path(base):
    with pytest.raises(InputError, match=r"unknown parameter path 'activation\.rate'"):
        apply_manipulations(base, ["scale:activation.rate=2"])


def test_non_string_is_an_input_error(base):
    with pytest.raises(InputError):
        apply_manipulations(base, [1.2])


@pytest.mark.parametrize(
    "strings",
    [
        ["posture:original", "posture:squat"],
        ["ramp-rate:10", "ramp-rate:20"],
        ["one-leg", "one-leg"],
        ["monoarticular-gas", "monoarticular-gas"],
    ],
)
def test_once_only_manipulations(base, strings):
    with pytest.raises(InputError, match="given twice"):
        apply_manipulations(base, strings)


@pytest.mark.parametrize(
    "text",
    [
        "set:muscles.VAS.max_isometric_force=-5",
        "tendon-compliance:ALL:30",
        "set:default_posture=nowhere",
        "scale:contractile.eccentric_force_asymptote=0.5",
    ],
)
def test_invalid_results_are_parameter_errors_naming_the_manipulation(base, text):
    with pytest.raises(ParameterError) as info:
        apply_manipulations(base, [text])
    assert str(info.value).startswith(f"manipulation {text!r}: ")
    assert "\n" not in str(info.value)


def test_no_equilibrium_is_an_equilibrium_error(base):
    applied = apply_manipulations(base, ["strengthen:ALL:0.01"])  # far too weak to stand
    manipulated_model(applied)  # building is fine; the check finds no equilibrium
    with pytest.raises(EquilibriumError, match="strengthen:ALL:0.01"):
        manipulated_model(applied, check_equilibrium=True)


def test_normalised_strings_read_back(base):
    texts = [
        "strengthen:RF,VAS:1.20",
        "tendon-compliance:ALL:2.0",
        "posture:depth=0.80",
        "posture:2.5277, 0.8295, 2.5385, 0.7504",
        "ramp-rate:inf",
        "set:muscles.VAS.max_isometric_force=1e4",
        "scale:activation.rate_constant=0.50",
        "one-leg",
        "monoarticular-gas",
    ]
    normal = normalise_manipulations(texts)
    assert normal[0] == "strengthen:VAS,RF:1.2"
    assert normal[5] == "set:muscles.VAS.max_isometric_force=10000"
    for text, norm in zip(texts, normal, strict=True):
        assert parse_manipulation(norm) == parse_manipulation(text)
        assert parse_manipulation(norm).text == norm


# ------------------------------------------------------------------ command line


def run_cli(capsys, *argv):
    from drake_jump.cli import main

    status = main(["simulate", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_cli_records_and_applies_manipulations(base, capsys):
    import json

    status, out, _ = run_cli(
        capsys,
        "--manipulation",
        "strengthen:RF,VAS:1.2",
        "--manipulation",
        "ramp-rate:30",
        "--json",
        "-",
    )
    assert status == 0
    record = json.loads(out)
    assert record["manipulations"] == ["strengthen:VAS,RF:1.2", "ramp-rate:30"]
    assert record["provenance"]["manipulations"] == record["manipulations"]
    assert record["ramp_rate_per_s"] == 30.0
    expected = apply_manipulations(base, ["strengthen:VAS,RF:1.2"]).parameters.to_dict()
    assert record["parameters"]["muscles"] == expected["muscles"]


def test_cli_posture_option_is_the_start_posture_of_the_manipulations(base, capsys):
    import json

    status, out, _ = run_cli(
        capsys, "--posture", "original", "--manipulation", "monoarticular-gas", "--json", "-"
    )
    assert status == 0
    record = json.loads(out)
    expected = apply_manipulations(base, ["posture:original", "monoarticular-gas"])
    assert record["parameters"]["muscles"]["GAS"] == expected.parameters.to_dict()["muscles"]["GAS"]
    assert record["initial_state"]["posture_phi"] == list(base.posture("original"))


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--manipulation", "strengthen:VASX:1.2"], "unknown muscle 'VASX'"),
        (["--posture", "original", "--manipulation", "posture:squat"], "not both"),
        (["--ramp-rate", "10", "--manipulation", "ramp-rate:20"], "not both"),
        (
            ["--initial-state", "sdf/run_a_initial_state.yaml", "--manipulation", "posture:squat"],
            "--initial-state has its own posture",
        ),
    ],
)
def test_cli_manipulation_errors_are_one_line(capsys, argv, expected):
    status, out, err = run_cli(capsys, *argv)
    assert status == 2
    assert err.count("\n") == 1 and expected in err
