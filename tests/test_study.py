"""Study files: the loader's validation (before any simulation), order, and the built-ins."""

from __future__ import annotations

import fnmatch
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

import drake_jump.sim.model
import drake_jump.sim.simulation
from drake_jump.control.countermovement import CountermovementControl, CountermovementVariables
from drake_jump.control.switch_time import SwitchTimeControl, SwitchTimeVariables
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.model.params import MUSCLE_NAMES, load_parameters
from drake_jump.model.resources import model_directory
from drake_jump.model.skeleton import posture_to_positions
from drake_jump.ocp.optimizer import CmaesSettings
from drake_jump.studies.families import OPTIMISATION, control_times, optimisation, with_times
from drake_jump.studies.format import (
    BUILTIN_STUDIES,
    EXPLICIT,
    OPTIMISE,
    REUSE,
    builtin_study,
    builtin_study_path,
    load_study,
    load_study_file,
    study_from_dict,
)
from drake_jump.util.errors import EquilibriumError, InputError, ParameterError

ROOT = Path(__file__).resolve().parent.parent
TIMES = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]


def minimal(**extra):
    data = {
        "name": "demo",
        "model": "revised",
        "conditions": [
            {"name": "reference", "control": "optimise"},
            {
                "name": "stronger",
                "manipulations": ["strengthen:VAS,RF:1.2"],
                "control": {"reuse": "reference"},
            },
        ],
    }
    data.update(extra)
    return data


def write(tmp_path, data, name="study.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False) if not isinstance(data, str) else data)
    return path


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if anything builds a Model, a Diagram or simulates."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the study loader must not build models or simulate")

    monkeypatch.setattr(drake_jump.sim.model.Model, "__init__", forbidden)
    monkeypatch.setattr(drake_jump.sim.simulation, "simulate", forbidden)
    monkeypatch.setattr(drake_jump.sim.model, "build_jumper_diagram", forbidden)
    monkeypatch.setattr("drake_jump.model.skeleton.add_skeleton", forbidden)


# ------------------------------------------------------------------ a valid file


def test_minimal_study_loads(tmp_path, no_simulation):
    study = load_study_file(write(tmp_path, minimal()))
    assert study.name == "demo"
    assert study.names == ("reference", "stronger")
    ref, strong = study.conditions
    assert ref.control.kind == OPTIMISE and ref.manipulations == ()
    assert strong.control.kind == REUSE and strong.control.source == "reference"
    assert strong.manipulations == ("strengthen:VAS,RF:1.2",)
    assert study.parameters == load_parameters("revised")
    assert study.source == str(tmp_path / "study.yaml")
    # default comparison: all conditions, the first as the baseline
    assert len(study.comparisons) == 1
    assert study.comparisons[0].conditions == study.names
    assert study.comparisons[0].baseline == "reference"


def test_defaults_name_control_and_normalised_strings(tmp_path, no_simulation):
    data = {"conditions": [{"name": "a", "manipulations": ["strengthen: RF,VAS :1.20"]}]}
    study = load_study_file(write(tmp_path, data, "my_study.yaml"))
    assert study.name == "my_study"
    assert study.base_model == "revised"
    assert study.conditions[0].control.kind == OPTIMISE
    assert study.conditions[0].manipulations == ("strengthen:VAS,RF:1.2",)
    assert study.comparisons == ()


@pytest.mark.parametrize(
    "control",
    [
        TIMES,
        {"switch_times": TIMES},
        {"switch_times": dict(zip(MUSCLE_NAMES, TIMES, strict=True))},
    ],
)
def test_explicit_switch_times(control, no_simulation):
    data = {"conditions": [{"name": "a", "control": control}]}
    condition = study_from_dict(data).conditions[0]
    assert condition.control.kind == EXPLICIT
    assert condition.control.switch_times == tuple(TIMES)


def test_common_manipulations_come_first(no_simulation):
    data = minimal(manipulations=["ramp-rate:20"])
    study = study_from_dict(data)
    assert study.manipulations == ("ramp-rate:20",)
    assert study.condition("reference").manipulations == ("ramp-rate:20",)
    assert study.condition("stronger").manipulations == ("ramp-rate:20", "strengthen:VAS,RF:1.2")


def test_comparison_forms(no_simulation):
    data = minimal(comparisons=["stronger", "reference"])
    (one,) = study_from_dict(data).comparisons
    assert one.conditions == ("stronger", "reference") and one.baseline == "stronger"
    data = minimal(
        comparisons=[
            ["reference", "stronger"],
            {"conditions": ["reference", "stronger"], "baseline": "stronger"},
        ]
    )
    first, second = study_from_dict(data).comparisons
    assert first.baseline == "reference"
    assert second.baseline == "stronger"


def test_model_path_is_relative_to_the_study_file(tmp_path, no_simulation):
    params = load_parameters("revised").to_dict()
    params["name"] = "custom"
    (tmp_path / "sets").mkdir()
    (tmp_path / "sets" / "custom.yaml").write_text(yaml.safe_dump(params))
    study = load_study_file(write(tmp_path, minimal(model="sets/custom.yaml")))
    assert study.parameters.name == "custom"
    assert study.base_model == "sets/custom.yaml"


def test_round_trip(no_simulation):
    data = minimal(
        manipulations=["ramp-rate:20"],
        comparisons=[{"conditions": ["reference", "stronger"], "baseline": "stronger"}],
    )
    data["conditions"].append({"name": "fixed", "control": {"switch_times": TIMES}})
    study = study_from_dict(data)
    again = study_from_dict(yaml.safe_load(yaml.safe_dump(study.to_dict())))
    assert again == study


# ------------------------------------------------------------------ order


def chain_study():
    """c reuses b, b reuses a; listed c, b, d, a."""
    return study_from_dict(
        {
            "conditions": [
                {"name": "c", "control": {"reuse": "b"}},
                {"name": "b", "control": {"reuse": "a"}},
                {"name": "d", "control": "optimise"},
                {"name": "a", "control": TIMES},
            ]
        }
    )


def test_order_puts_each_reuse_after_its_source():
    study = chain_study()
    order = [c.name for c in study.order()]
    assert sorted(order) == sorted(study.names)
    for c in study.conditions:
        if c.control.kind == REUSE:
            assert order.index(c.control.source) < order.index(c.name)
    assert order == ["d", "a", "b", "c"]  # otherwise file order


def test_stages_and_dependents():
    study = chain_study()
    stages = [[c.name for c in stage] for stage in study.stages()]
    assert stages == [["d", "a"], ["b"], ["c"]]
    assert study.dependents("a") == ("c", "b")
    assert study.dependents("b") == ("c",)
    assert study.dependents("d") == ()
    with pytest.raises(InputError, match="no condition 'x'"):
        study.dependents("x")


def test_file_order_is_kept_without_reuse(no_simulation):
    study = builtin_study("compliance")
    assert [c.name for c in study.order()] == list(study.names)


# ------------------------------------------------------------------ bad files


def bad(mutate):
    data = minimal()
    mutate(data)
    return data


def set_manipulation(text):
    return lambda d: d["conditions"][1].__setitem__("manipulations", [text])


def set_control(control, index=1):
    return lambda d: d["conditions"][index].__setitem__("control", control)


BAD = {
    "unknown manipulation": (set_manipulation("stronger:VAS:1.2"), "unknown manipulation"),
    "unknown muscle": (set_manipulation("strengthen:VASTUS:1.2"), "unknown muscle 'VASTUS'"),
    "bad number": (set_manipulation("strengthen:VAS:1.2x"), "is not a number"),
    "unknown parameter path": (
        set_manipulation("scale:activation.rate=2"),
        "unknown parameter path 'activation.rate'",
    ),
    "unknown posture": (set_manipulation("posture:tiptoe"), "unknown posture 'tiptoe'"),
    "posture twice": (
        lambda d: (
            d.update(manipulations=["posture:original"])
            or d["conditions"][1].__setitem__("manipulations", ["posture:squat"])
        ),
        "given twice",
    ),
    "not a string": (set_manipulation({"strengthen": 1.2}), "manipulations[0]: expected text"),
    "manipulations not a list": (
        lambda d: d["conditions"][1].__setitem__("manipulations", "strengthen:VAS:1.2"),
        "expected a list",
    ),
    "bad common manipulation": (
        lambda d: d.update(manipulations=["one-leg:2"]),
        "manipulations: manipulation 'one-leg:2'",
    ),
    "reuse of a missing condition": (
        set_control({"reuse": "nowhere"}),
        "reuse of a missing condition 'nowhere'",
    ),
    "reuse of itself": (set_control({"reuse": "stronger"}), "reuse cycle stronger -> stronger"),
    "reuse cycle": (set_control({"reuse": "stronger"}, index=0), "reuse cycle"),
    "unknown top-level key": (lambda d: d.update(condition=[]), "unknown key 'condition'"),
    "unknown condition key": (
        lambda d: d["conditions"][0].update(manipulation=[]),
        "unknown key 'manipulation'",
    ),
    "unknown control key": (set_control({"reused": "reference"}), "unknown key 'reused'"),
    "two control keys": (
        set_control({"reuse": "reference", "switch_times": TIMES}),
        "exactly one of",
    ),
    "unknown control word": (set_control("optimal"), "'optimal' is not a control"),
    "five switch times": (set_control({"switch_times": TIMES[:5]}), "expected 6 values"),
    "negative switch time": (set_control([-0.1] + TIMES[1:]), "must be >= 0"),
    "switch time mapping missing a muscle": (
        set_control({"switch_times": dict(zip(MUSCLE_NAMES[:5], TIMES, strict=False))}),
        "switch times: missing HAM",
    ),
    "duplicate condition": (
        lambda d: d["conditions"][1].__setitem__("name", "reference"),
        "a second condition",
    ),
    "bad condition name": (
        lambda d: d["conditions"][1].__setitem__("name", "stronger/x"),
        "name 'stronger/x'",
    ),
    "condition without name": (lambda d: d["conditions"][1].pop("name"), "missing key 'name'"),
    "condition not a mapping": (
        lambda d: d["conditions"].__setitem__(1, "stronger"),
        "conditions[1]: expected a mapping",
    ),
    "no conditions": (lambda d: d.update(conditions=[]), "conditions: expected at least 1 entry"),
    "missing conditions": (lambda d: d.pop("conditions"), "missing key 'conditions'"),
    "comparison of an unknown condition": (
        lambda d: d.update(comparisons=[["reference", "weaker"]]),
        "unknown condition 'weaker'",
    ),
    "comparison of one": (lambda d: d.update(comparisons=[["reference"]]), "at least two"),
    "comparison baseline": (
        lambda d: d.update(
            comparisons=[{"conditions": ["reference", "stronger"], "baseline": "other"}]
        ),
        "baseline 'other'",
    ),
    "unknown model": (lambda d: d.update(model="revisited"), "'revisited' is neither"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_files_fail_in_one_line_before_any_simulation(tmp_path, no_simulation, case):
    mutate, expected = BAD[case]
    path = write(tmp_path, bad(mutate))
    with pytest.raises(InputError) as info:
        load_study_file(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    assert expected in message


def test_condition_is_named_in_the_error(tmp_path, no_simulation):
    path = write(tmp_path, bad(set_manipulation("strengthen:VASTUS:1.2")))
    with pytest.raises(InputError, match=r"condition 'stronger': manipulation 'strengthen:VASTUS"):
        load_study_file(path)


@pytest.mark.parametrize(
    ("text", "expected"),
    [("conditions: [a, b", "not valid YAML"), ("- just\n- a list\n", "expected a mapping")],
)
def test_unreadable_files(tmp_path, no_simulation, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=expected):
        load_study_file(path)


def test_missing_file_and_unknown_name(tmp_path, no_simulation):
    with pytest.raises(InputError, match="does not exist"):
        load_study(tmp_path / "nothing.yaml")
    with pytest.raises(InputError, match="unknown study 'strength'"):
        load_study("strength")
    with pytest.raises(InputError, match="unknown study"):
        builtin_study("strength")


def test_an_invalid_model_is_a_condition_error_not_a_file_error(no_simulation):
    data = {
        "conditions": [
            {"name": "ok"},
            {"name": "negative", "manipulations": ["set:muscles.VAS.max_isometric_force=-1"]},
            {"name": "too_weak", "manipulations": ["strengthen:ALL:0.01"]},
            {"name": "too_deep", "manipulations": ["posture:depth=3"]},
        ]
    }
    study = study_from_dict(data)  # loads: these are reported per condition by a runner
    assert study.names == ("ok", "negative", "too_weak", "too_deep")


def test_invalid_conditions_fail_when_their_model_is_built():
    data = {
        "conditions": [
            {"name": "ok"},
            {"name": "negative", "manipulations": ["set:muscles.VAS.max_isometric_force=-1"]},
            {"name": "too_weak", "manipulations": ["strengthen:ALL:0.01"]},
            {"name": "too_deep", "manipulations": ["posture:depth=3"]},
        ]
    }
    study = study_from_dict(data)
    model, settings = study.model("ok")
    assert model.manipulations == ()
    with pytest.raises(ParameterError, match="condition 'negative'"):
        study.model("negative")
    with pytest.raises(EquilibriumError, match="condition 'too_weak'"):
        study.model("too_weak")
    with pytest.raises(InputError, match="condition 'too_deep'"):
        study.model("too_deep")


# ------------------------------------------------------------------ built-in studies


def test_builtin_study_files_are_package_data():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["drake_jump.sdf"]
    folder = config["tool"]["setuptools"]["package-dir"]["drake_jump.sdf"]
    for name in BUILTIN_STUDIES:
        path = builtin_study_path(name)
        assert path.is_file()
        assert path.parent == model_directory()
        assert (ROOT / folder / path.name).is_file()
        assert any(fnmatch.fnmatch(path.name, p) for p in patterns), path.name


@pytest.mark.parametrize("name", BUILTIN_STUDIES)
def test_builtin_studies_load_and_every_condition_has_an_equilibrium(name):
    study = builtin_study(name)
    assert study.name == name
    assert load_study(name) == study
    assert len(study.conditions) >= 2
    assert study.comparisons
    for condition in study.order():
        model, settings = study.model(condition.name)  # checks the equilibrium
        assert model.manipulations == condition.manipulations
        state = model.equilibrium(settings.posture_name)
        assert state.posture_phi == settings.posture
        assert all(0.0 <= s <= 1.0 for s in state.stim0)


def test_strengthening_study():
    study = builtin_study("strengthening")
    assert study.names == ("reference", "stronger_not_reoptimised", "stronger_reoptimised")
    ref, old, new = study.conditions
    assert ref.manipulations == () and ref.control.kind == OPTIMISE
    assert old.manipulations == new.manipulations == ("strengthen:VAS,RF:1.2",)
    assert old.control.kind == REUSE and old.control.source == "reference"
    assert new.control.kind == OPTIMISE
    # the stronger model starts from its own equilibrium, not the reference's
    ref_model, _ = study.model("reference")
    old_model, _ = study.model("stronger_not_reoptimised")
    assert old_model.parameters.muscle("VAS").max_isometric_force == (
        1.2 * ref_model.parameters.muscle("VAS").max_isometric_force
    )
    assert old_model.equilibrium().stim0 != ref_model.equilibrium().stim0


def test_gastrocnemius_study():
    study = builtin_study("gastrocnemius")
    kinds = {c.name: c.manipulations for c in study.conditions}
    assert sorted(kinds.values()) == [(), ("monoarticular-gas",)]
    assert all(c.control.kind == OPTIMISE for c in study.conditions)


def test_compliance_study_is_a_sweep_of_all_tendons():
    study = builtin_study("compliance")
    base = study.parameters
    factors = []
    for condition in study.conditions:
        assert condition.control.kind == OPTIMISE
        params = study.apply(condition.name).parameters
        ratio = {
            params.muscle(m).tendon_strain_at_max_force / base.muscle(m).tendon_strain_at_max_force
            for m in MUSCLE_NAMES
        }
        assert len(ratio) == 1  # all six MTCs alike
        factors.append(ratio.pop())
    assert factors == sorted(factors) and len(set(factors)) == len(factors)
    assert min(factors) < 1 < max(factors) and 1.0 in [pytest.approx(f) for f in factors]


def test_squat_depth_study_balances_every_start_on_the_toe():
    study = builtin_study("squat-depth")
    heights = []
    for condition in study.conditions:
        assert condition.control.kind == OPTIMISE
        model, settings = study.model(condition.name)
        plant = model.jumper.plant
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, posture_to_positions(settings.posture))
        cm = plant.CalcCenterOfMassPositionInWorld(context)
        toe = plant.GetBodyByName("foot").EvalPoseInWorld(context).translation()
        assert abs(cm[0] - toe[0]) < 1e-6
        heights.append(cm[2])
    assert len(set(heights)) == len(heights)  # a sweep: every start posture differs
    assert heights == sorted(heights, reverse=True)  # listed from shallow to deep


def test_condition_settings_feed_simulate_options():
    study = builtin_study("squat-depth")
    condition = study.conditions[0]
    _, settings = study.model(condition.name, check_equilibrium=False)
    applied = apply_manipulations(study.parameters, condition.manipulations)
    assert settings == applied.settings
    assert settings.simulate_options() == {"posture": settings.posture_name, "ramp_rate": math.inf}


# ------------------------------------------------------------------ control families


def family_study(*conditions, **extra):
    return {"conditions": list(conditions), **extra}


@pytest.mark.parametrize(
    ("control", "family", "options"),
    [
        ("optimise", SwitchTimeControl, {}),
        ({"optimise": None}, SwitchTimeControl, {}),
        (
            {"optimize": {"family": "switch_time", "ramp_rate": 5}},
            SwitchTimeControl,
            {"ramp_rate": 5},
        ),
        ({"optimise": "countermovement"}, CountermovementControl, {}),
        (
            {"optimise": {"family": "countermovement", "drop_rate": 5, "rise_rate": 10}},
            CountermovementControl,
            {"drop_rate": 5, "rise_rate": 10},
        ),
    ],
)
def test_a_condition_names_the_family_it_optimises(control, family, options, no_simulation):
    study = study_from_dict(family_study({"name": "a", "control": control}))
    (condition,) = study.conditions
    assert condition.control.kind == OPTIMISE
    assert condition.control.family is family
    assert condition.control.options == options
    assert study.family("a") is family
    # the options are those of the family's decision variables
    variables = optimisation(family).create(options, "here")
    assert isinstance(variables, OPTIMISATION[family].variables)
    assert variables.family is family


def test_plain_optimise_writes_back_as_plain_optimise(no_simulation):
    data = family_study(
        {"name": "a", "control": "optimise"},
        {"name": "b", "control": {"optimise": {"family": "countermovement", "drop_rate": 5}}},
    )
    study = study_from_dict(data)
    a, b = study.to_dict()["conditions"]
    assert a["control"] == "optimise"
    assert b["control"] == {"optimise": {"family": "countermovement", "drop_rate": 5}}


def test_an_explicit_control_mapping_is_read_through_the_registry(no_simulation):
    control = CountermovementControl.create([0.0] * 6, [0.25] * 6, drop_rate=5.0)
    data = family_study({"name": "a", "control": control.to_dict()})
    condition = study_from_dict(data).conditions[0]
    assert condition.control.kind == EXPLICIT
    assert condition.control.control == control
    assert study_from_dict(data).family("a") is CountermovementControl
    again = study_from_dict(yaml.safe_load(yaml.safe_dump(study_from_dict(data).to_dict())))
    assert again.conditions[0].control.control == control


def test_a_reuse_has_its_source_family(no_simulation):
    data = family_study(
        {"name": "cmj", "control": {"optimise": {"family": "countermovement"}}},
        {"name": "copy", "control": {"reuse": "cmj"}},
        {"name": "copy2", "control": {"reuse": "copy"}},
    )
    study = study_from_dict(data)
    assert study.family("copy2") is CountermovementControl


def test_warm_starts_and_lowest_posture_starts_order_the_conditions(no_simulation):
    data = family_study(
        {
            "name": "sj2",
            "start": {"lowest_posture_of": "cmj2"},
            "control": {"optimise": {"initial": "sj1"}},
        },
        {"name": "cmj2", "control": {"optimise": {"family": "countermovement", "initial": "cmj1"}}},
        {
            "name": "sj1",
            "start": {"lowest_posture_of": "cmj1"},
            "control": {"optimise": {"initial": "cmj1"}},
        },
        {"name": "cmj1", "control": {"optimise": "countermovement"}},
    )
    study = study_from_dict(data)
    assert [[c.name for c in stage] for stage in study.stages()] == [
        ["cmj1"],
        ["cmj2", "sj1"],
        ["sj2"],
    ]
    assert [c.name for c in study.order()] == ["cmj1", "cmj2", "sj1", "sj2"]
    assert study.dependents("cmj1") == ("sj2", "cmj2", "sj1")
    assert study.condition("sj2").needs == ("sj1", "cmj2")
    assert study_from_dict(yaml.safe_load(yaml.safe_dump(study.to_dict()))) == study


FAMILY_BAD = {
    "unknown family": (
        {"optimise": {"family": "squat"}},
        "condition 'b': control: optimise: unknown control family 'squat': use one of "
        "switch_time, countermovement",
    ),
    "unknown family (short form)": ({"optimise": "free_form"}, "unknown control family"),
    "option of another family": (
        {"optimise": {"family": "countermovement", "ramp_rate": 5}},
        "unknown option 'ramp_rate' of the countermovement family (allowed: initial_off_s",
    ),
    "bad option value": (
        {"optimise": {"family": "switch_time", "ramp_rate": -1}},
        "ramp rate: must be > 0 (1/s) or inf",
    ),
    "bad depth limit": (
        {"optimise": {"family": "countermovement", "minimum_cm_height": -0.3}},
        "minimum_cm_height: must be > 0 m",
    ),
    "warm start of a missing condition": (
        {"optimise": {"initial": "nowhere"}},
        "initial of a missing condition 'nowhere'",
    ),
    "warm start from another family": (
        {"optimise": {"family": "countermovement", "initial": "a"}},
        "initial 'a' is a switch_time control; the countermovement family starts from one of",
    ),
    "bad control mapping": (
        {"family": "countermovement", "off_times_s": [0] * 6},
        "condition 'b': control: expected a mapping with the keys",
    ),
    "unknown family of a control mapping": (
        {"family": "squat", "switch_times_s": TIMES},
        "unknown control family 'squat'",
    ),
}


@pytest.mark.parametrize("case", sorted(FAMILY_BAD))
def test_bad_families_fail_in_one_line(tmp_path, no_simulation, case):
    control, expected = FAMILY_BAD[case]
    data = family_study({"name": "a"}, {"name": "b", "control": control})
    path = write(tmp_path, data)
    with pytest.raises(InputError) as info:
        load_study_file(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    assert expected in message


@pytest.mark.parametrize(
    ("conditions", "expected"),
    [
        (
            [{"name": "a", "start": {"lowest_posture_of": "z"}}],
            "start of a missing condition 'z'",
        ),
        ([{"name": "a", "start": {"lowest_posture_of": "a"}}], "dependency cycle a -> a"),
        ([{"name": "a", "start": {"posture": "squat"}}], "unknown key 'posture'"),
        (
            [
                {"name": "a", "control": {"optimise": {"initial": "b"}}},
                {"name": "b", "start": {"lowest_posture_of": "a"}},
            ],
            "dependency cycle a -> b -> a",
        ),
        (
            [
                {
                    "name": "a",
                    "manipulations": ["ramp-rate:5"],
                    "control": {"optimise": {"ramp_rate": 10}},
                }
            ],
            "ramp-rate:5 and ramp_rate: 10 disagree",
        ),
        (
            [
                {"name": "a"},
                {"name": "b", "manipulations": ["ramp-rate:5"], "control": {"reuse": "a"}},
            ],
            "a ramp-rate manipulation other than that of 'a'",
        ),
        ([{"name": "a"}], None),
    ],
)
def test_bad_needs_fail_in_one_line(conditions, expected, no_simulation):
    data = family_study(*conditions)
    if expected is None:
        study_from_dict(data)
        return
    with pytest.raises(InputError) as info:
        study_from_dict(data)
    assert "\n" not in str(info.value) and expected in str(info.value)


def test_a_ramp_rate_manipulation_sets_the_rise_rate_of_a_countermovement(no_simulation):
    """Every family with a ramp option takes it from ``ramp-rate:R`` (the
    countermovement family's is its rise rate after the switch-on)."""
    study = study_from_dict(
        family_study(
            {
                "name": "a",
                "manipulations": ["ramp-rate:5"],
                "control": {"optimise": "countermovement"},
            }
        )
    )
    condition = study.condition("a")
    assert condition.ramp_rate == 5.0
    assert optimisation(study.family("a")).rate_option == "rise_rate"


@pytest.mark.parametrize(
    ("comparisons", "expected"),
    [
        (
            [{"pairs": [{"baseline": "a", "condition": "b"}], "keys": ["apex_height_m"]}],
            "needs a name",
        ),
        (
            [{"name": "x", "pairs": [{"baseline": "a", "condition": "b"}], "keys": ["apex"]}],
            "'apex' is not a comparable key",
        ),
        (
            [{"name": "x", "pairs": [{"baseline": "a", "condition": "a"}]}],
            "two different conditions",
        ),
        ([{"name": "x", "pairs": [{"baseline": "a", "condition": "c"}]}], "unknown condition 'c'"),
        (
            [{"name": "x", "axis": "rate", "pairs": [{"baseline": "a", "condition": "b"}]}],
            "every pair needs its x",
        ),
        ([{"name": "x", "conditions": ["a", "b"], "pairs": []}], "either conditions"),
        (
            [{"name": "x", "conditions": ["a", "b"]}, {"name": "x", "conditions": ["b", "a"]}],
            "two comparisons named 'x'",
        ),
        ([{"conditions": ["a", "b"], "explain": True}], "need a name"),
    ],
)
def test_bad_comparisons_fail_in_one_line(comparisons, expected, no_simulation):
    data = family_study({"name": "a"}, {"name": "b"}, comparisons=comparisons)
    with pytest.raises(InputError) as info:
        study_from_dict(data)
    assert "\n" not in str(info.value) and expected in str(info.value)


def test_named_comparisons_of_pairs(no_simulation):
    data = family_study(
        {"name": "a"},
        {"name": "b"},
        {"name": "c"},
        comparisons=[
            ["a", "b", "c"],
            {"name": "named", "conditions": ["a", "b", "c"], "baseline": "b"},
            {
                "name": "pairs",
                "keys": ["apex_height_m", "propulsion_mtc_work_J"],
                "axis": "rate (1/s)",
                "explain": True,
                "pairs": [
                    {"baseline": "a", "condition": "b", "label": "inf", "x": "inf"},
                    {"baseline": "c", "condition": "b", "x": 5},
                ],
            },
        ],
    )
    plain, named, pairs = study_from_dict(data).comparisons
    assert plain.name is None and plain.keys == ()
    assert [(p.baseline, p.condition) for p in plain.pairs] == [("a", "b"), ("a", "c")]
    assert named.keys == ("apex_height_m", "total_mtc_work_J", "efficacy_ratio")
    assert [(p.baseline, p.condition) for p in named.pairs] == [("b", "a"), ("b", "c")]
    assert pairs.conditions == ("a", "b", "c") and pairs.baseline is None
    assert [(p.label, p.x) for p in pairs.pairs] == [("inf", math.inf), ("b", 5.0)]
    assert pairs.explain and not pairs.report
    again = study_from_dict(yaml.safe_load(yaml.safe_dump(study_from_dict(data).to_dict())))
    assert again.comparisons == study_from_dict(data).comparisons


def test_optimizer_settings_of_a_study(no_simulation):
    study = study_from_dict(
        family_study({"name": "a"}, optimizer={"max_evaluations": 300, "popsize": 12, "seed": 3})
    )
    settings = study.optimizer_settings()
    assert (settings.max_evaluations, settings.cmaes.popsize, settings.seed) == (300, 12, 3)
    fast = study.optimizer_settings(fast=True)
    assert (fast.max_evaluations, fast.cmaes.popsize) == (160, 8)
    with pytest.raises(InputError, match="optimizer: unknown key 'budget'"):
        study_from_dict(family_study({"name": "a"}, optimizer={"budget": 3}))
    # the CMA-ES settings: step and stopping tests
    cmaes = {
        "sigma0": 0.3,
        "tolfun_m": 1e-7,
        "stall_tol_m": 1e-5,
        "stall_generations": 20,
        "stall_median_gap_m": 1e-4,
    }
    tuned = study_from_dict(family_study({"name": "a"}, optimizer=cmaes)).optimizer_settings()
    assert {k: getattr(tuned.cmaes, k) for k in cmaes} == cmaes
    assert tuned.cmaes.popsize == CmaesSettings().popsize  # the others keep their defaults
    with pytest.raises(InputError, match="optimizer: sigma0: must be > 0"):
        study_from_dict(family_study({"name": "a"}, optimizer={"sigma0": 0}))
    with pytest.raises(InputError, match="optimizer: stall_generations"):
        study_from_dict(family_study({"name": "a"}, optimizer={"stall_generations": 2.5}))
    with pytest.raises(InputError, match="fast: budget of 4 evaluations is less"):
        study_from_dict(family_study({"name": "a"}, fast={"max_evaluations": 4}))


def test_the_countermovement_study_file(no_simulation):
    study = builtin_study("countermovement")
    rates = ["inf", "10", "5", "2.5"]
    assert study.names == tuple(f"{jump}_{r}" for r in rates for jump in ("CMJ", "SJ"))
    assert study.heel_contact
    assert study.optimizer_settings().max_evaluations == 3000  # room to stop on convergence
    assert study.optimizer_settings().cmaes.popsize == 8
    assert study.optimizer_settings().cmaes.sigma0 == 0.3  # a refinement of its starts
    assert study.optimizer_settings(fast=True).max_evaluations == 16
    for r in rates:
        rate = math.inf if r == "inf" else float(r)
        cmj, sj = study.condition(f"CMJ_{r}"), study.condition(f"SJ_{r}")
        assert cmj.control.family is CountermovementControl
        options = dict(cmj.control.options)
        assert options.pop("drop_rate") == rate  # the rise rate follows
        # each rate its own start; SOL the reference, so that GLU's lead is one variable
        assert set(options) == {
            "initial_off_s",
            "initial_on_s",
            "reference_muscle",
            "free_off",
            "scale_s",
        }
        assert options["reference_muscle"] == "SOL" and options["free_off"] == ["GAS", "GLU"]
        variables = CountermovementVariables.create(**cmj.control.options)  # within the bounds
        assert "GLU.off" in variables.names and "SOL.off" not in variables.names
        assert cmj.control.seeds == 3 and sj.control.seeds == 1
        assert sj.control.family is SwitchTimeControl
        assert sj.control.options == {"ramp_rate": rate}
        assert sj.start_from == cmj.name  # the SJ starts where its CMJ was lowest
        assert cmj.control.initial is None
        assert sj.control.initial == cmj.name  # from its CMJ's switch-on times
        assert cmj.control.minimum_cm_height == "default"  # the family's: the squat CM
    assert CountermovementVariables.default_minimum_cm_height == "squat"
    (comparison,) = study.comparisons
    assert [(p.baseline, p.condition) for p in comparison.pairs] == [
        (f"SJ_{r}", f"CMJ_{r}") for r in rates
    ]
    assert [p.x for p in comparison.pairs] == [math.inf, 10.0, 5.0, 2.5]
    assert comparison.explain and comparison.report
    assert {"apex_height_m", "lowest_cm_height_m", "propulsion_work_J"} <= set(comparison.keys)


def test_the_countermovement_study_models_stand_on_toe_and_heel():
    study = builtin_study("countermovement")
    for name in ("CMJ_inf", "SJ_inf"):
        model, _ = study.model(name)
        assert model.parameters.heel_contact.enabled
    model, _ = study.model("CMJ_inf")
    assert model.start_posture(study.family("CMJ_inf")) == "standing"


def test_family_times_for_the_sensitivity():
    st = SwitchTimeControl.create(TIMES, 5.0)
    names, times = control_times(st)
    assert names == tuple(MUSCLE_NAMES) and list(times) == TIMES
    assert with_times(st, times + 0.01) == SwitchTimeControl.create([t + 0.01 for t in TIMES], 5.0)
    cm = CountermovementControl.create([0.0] * 6, [0.25] * 6, drop_rate=5.0, rise_rate=10.0)
    names, times = control_times(cm)
    assert names[0] == "SOL.off" and names[-1] == "HAM.on" and len(times) == 12
    assert with_times(cm, times) == cm
    with pytest.raises(InputError, match="before its switch-off"):
        with_times(cm, np.concatenate([times[:6] + 0.3, times[6:]]))


def test_warm_starts_take_the_initial_values_of_a_control():
    cm = CountermovementControl.create(
        [0.0, 0.01, 0.0, 0.02, 0.0, 0.0], [0.25, 0.26, 0.24, 0.3, 0.2, 0.21]
    )
    entry = OPTIMISATION[CountermovementControl]
    variables = entry.create(entry.warm_start({"drop_rate": 5}, cm), "here")
    assert variables.drop_rate == variables.rise_rate == 5.0
    np.testing.assert_allclose(variables.initial, variables.decision_vector(cm))
    entry = OPTIMISATION[SwitchTimeControl]
    variables = entry.create(entry.warm_start({}, cm), "here")
    assert isinstance(variables, SwitchTimeVariables)
    on = np.array(cm.on_times)
    np.testing.assert_allclose(variables.switch_times(variables.initial), on - on.min())
