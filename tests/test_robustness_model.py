"""Bad model input answered with one line: skeleton files, manipulations, parameter values.

Every case is a typed :class:`~drake_jump.util.errors.DrakeJumpError` with a one-line
message naming the file or the manipulation and what is wrong, exit status 2 from the
command line, and no traceback.
"""

from __future__ import annotations

import concurrent.futures
import json
import logging
import warnings
from pathlib import Path

import pytest
import yaml
from pydrake.systems.framework import DiagramBuilder

from drake_jump.cli import main
from drake_jump.model import physics
from drake_jump.model.manipulations import apply_manipulations, check_manipulations
from drake_jump.model.params import load_parameters, parameters_from_dict, read_yaml
from drake_jump.model.resources import model_directory
from drake_jump.model.skeleton import JOINTS, add_skeleton
from drake_jump.util.errors import InputError, ParameterError

DATA = Path(__file__).parent / "data"

SHIPPED_SDF = (model_directory() / "jumper_revised.sdf").read_text()


def _one_line(err: BaseException | str) -> str:
    text = str(err)
    assert "\n" not in text.strip(), text
    assert "Traceback" not in text
    return text


def _sdf_without(tag: str) -> str:
    """The shipped SDF without the element starting with ``tag`` (up to its end tag)."""
    start = SHIPPED_SDF.index(tag)
    name = tag[1:].split()[0].rstrip(">")
    end = SHIPPED_SDF.index(f"</{name}>", start) + len(f"</{name}>")
    return SHIPPED_SDF[:start] + SHIPPED_SDF[end:]


# name -> (file content or None for a missing file or "DIR" for a folder, message part)
BAD_SKELETONS = {
    "missing": (None, "does not exist"),
    "folder": ("DIR", "is a folder"),
    "empty": ("", "not valid XML"),
    "not_xml": ("hello <not xml", "not valid XML"),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00", "not valid XML"),
    "urdf": ('<?xml version="1.0"?><robot name="r"><link name="foot"/></robot>', "not an SDF"),
    "world": ('<sdf version="1.9"><world name="w"/></sdf>', "no <model>"),
    "two_models": ('<sdf version="1.9"><model name="a"/><model name="b"/></sdf>', "2 <model>"),
    "other_model": (
        '<sdf version="1.7"><model name="m"><link name="a"><inertial><mass>1</mass>'
        "</inertial></link></model></sdf>",
        "has no link",
    ),
    "no_knee": (_sdf_without('<joint name="knee"'), "has no joint 'knee'"),
    "no_hat": (_sdf_without('<link name="hat"'), "has no link 'hat'"),
    "prismatic_hip": (
        SHIPPED_SDF.replace(
            '<joint name="hip" type="revolute">', '<joint name="hip" type="prismatic">'
        ),
        "joint 'hip' must be revolute",
    ),
    "swapped_chain": (
        SHIPPED_SDF.replace("<parent>shank</parent>", "<parent>foot</parent>"),
        "joint 'knee' must join shank to thigh",
    ),
    "negative_mass": (
        SHIPPED_SDF.replace("<mass>55.76702</mass>", "<mass>-1</mass>"),
        "link 'hat': the mass (kg) must be a finite number > 0, got '-1'",
    ),
    "zero_mass": (SHIPPED_SDF.replace("<mass>2.4675672</mass>", "<mass>0</mass>"), "got '0'"),
    "nan_mass": (SHIPPED_SDF.replace("<mass>2.4675672</mass>", "<mass>nan</mass>"), "got 'nan'"),
    "text_mass": (
        SHIPPED_SDF.replace("<mass>2.4675672</mass>", "<mass>heavy</mass>"),
        "the mass (kg) must be a finite number > 0, got 'heavy'",
    ),
    "no_inertial": (
        _sdf_without("<inertial>"),
        "link 'foot': the mass (kg) must be a finite number > 0, got none",
    ),
    "zero_inertia": (
        SHIPPED_SDF.replace("<iyy>0.02</iyy>", "<iyy>0</iyy>"),
        "link 'foot': the inertia Iyy (kg m^2) must be a finite number > 0",
    ),
    "tilted_axis": (
        SHIPPED_SDF.replace("<xyz>0 -1 0</xyz>", "<xyz>1 0 0</xyz>", 1),
        "joint 'toe': axis must be 0 -1 0",
    ),
}


def _skeleton_file(tmp_path: Path, case: str) -> Path:
    content, _ = BAD_SKELETONS[case]
    path = tmp_path / f"{case}.sdf"
    if content == "DIR":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    return path


def _yaml_with_skeleton(tmp_path: Path, skeleton: str, **changes) -> Path:
    data = yaml.safe_load((model_directory() / "revised.yaml").read_text())
    data["skeleton"] = skeleton
    data.update(changes)
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# ------------------------------------------------------------------------ the skeleton file


@pytest.mark.parametrize("case", sorted(BAD_SKELETONS))
def test_bad_skeleton_in_parameter_file_is_found_at_load(tmp_path, case):
    sdf = _skeleton_file(tmp_path, case)
    model = _yaml_with_skeleton(tmp_path, sdf.name)  # relative to the YAML's folder
    with pytest.raises(ParameterError) as info:
        load_parameters(model)
    message = _one_line(info.value)
    assert str(sdf) in message
    assert BAD_SKELETONS[case][1] in message
    assert message.startswith(str(model))


REORDERED_SDF = (
    # the knee's joint written before the ankle's: Drake orders its coordinates along
    # the chain, not in the file's order, so this is the same skeleton
    _sdf_without('<joint name="ankle"').replace(
        '<joint name="hip"',
        SHIPPED_SDF[
            SHIPPED_SDF.index('<joint name="ankle"') : SHIPPED_SDF.index('<joint name="knee"')
        ]
        + '<joint name="hip"',
    )
)


def test_skeleton_with_joints_in_another_order(tmp_path):
    sdf = tmp_path / "reordered.sdf"
    sdf.write_text(REORDERED_SDF)
    parameters = load_parameters(_yaml_with_skeleton(tmp_path, sdf.name))
    plant = add_skeleton(DiagramBuilder(), parameters).plant
    assert [plant.GetJointByName(j).position_start() for j in JOINTS] == [0, 1, 2, 3]


def test_shipped_skeletons_pass_the_check():
    for name in ("revised", "original"):
        assert load_parameters(name).skeleton.endswith(".sdf")


def test_unknown_package_uri_is_named(tmp_path):
    model = _yaml_with_skeleton(tmp_path, "package://other_package/jumper.sdf")
    with pytest.raises(ParameterError, match="package://other_package/jumper.sdf.*drake_jump"):
        load_parameters(model)


@pytest.mark.parametrize("case", ["missing", "not_xml", "other_model", "folder"])
def test_bad_skeleton_in_parameter_file_cli(tmp_path, capsys, case):
    sdf = _skeleton_file(tmp_path, case)
    model = _yaml_with_skeleton(tmp_path, str(sdf))
    assert main(["simulate", "--model", str(model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert str(sdf) in err and BAD_SKELETONS[case][1] in err


@pytest.mark.parametrize("value", ["missing.sdf", "/nonexistent/folder/x.sdf"])
def test_set_skeleton_to_a_missing_file(capsys, value):
    parameters = load_parameters("revised")
    text = f"set:skeleton={value}"
    # (a study's loader checks only the path and the type: a bad value fails when the
    # condition's model is built, as a negative force does)
    check_manipulations(parameters, [text])
    with pytest.raises(ParameterError) as info:
        apply_manipulations(parameters, [text])
    message = _one_line(info.value)
    assert text in message and "does not exist" in message
    assert value in message
    assert main(["simulate", "--manipulation", text]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err and value in err


def test_set_skeleton_to_another_good_file():
    parameters = load_parameters("revised")
    # resolved relative to the set's file (the shipped sdf folder)
    out = apply_manipulations(parameters, ["set:skeleton=jumper_original.sdf"]).parameters
    assert out.skeleton == "jumper_original.sdf"


@pytest.mark.parametrize("case", ["missing", "other_model", "not_xml"])
def test_report_of_a_result_with_a_bad_skeleton(tmp_path, capsys, case):
    sdf = _skeleton_file(tmp_path, case)
    result = json.loads((DATA / "legacy_squat_result.json").read_text())
    result["parameters"]["skeleton"] = str(sdf)
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result))
    out = tmp_path / "report"
    assert main(["report", "--out", str(out), "--no-animation", "--no-replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert str(sdf) in err and BAD_SKELETONS[case][1] in err
    assert not out.exists()


THICK_SDF = SHIPPED_SDF.replace("<radius>0.035</radius>", "<radius>thick</radius>", 1)
"""A skeleton of the right structure that Drake's parser rejects (a visual's radius)."""


@pytest.mark.parametrize("segments", [False, True])
def test_drake_parser_error_is_one_line(tmp_path, capfd, segments):
    """An SDF that passes the structural check but that Drake's parser rejects."""
    sdf = tmp_path / "thick.sdf"
    sdf.write_text(THICK_SDF)
    changes = {"segments": {"hat": {"mass": 50.0}}} if segments else {}
    model = _yaml_with_skeleton(tmp_path, sdf.name, **changes)
    load_parameters(model)  # the structure is right
    assert main(["simulate", "--model", str(model)]) == 2
    err = capfd.readouterr().err  # what Drake logs too
    assert err.count("\n") == 1, err
    assert str(sdf) in err and "Drake cannot parse" in err
    assert "Unable to set value [thick] for key[radius]" in err  # SDFormat's message


def test_drake_logger_is_restored_after_a_parser_error(tmp_path):
    sdf = tmp_path / "thick.sdf"
    sdf.write_text(THICK_SDF)
    parameters = load_parameters(_yaml_with_skeleton(tmp_path, sdf.name))
    log = logging.getLogger("drake")
    before = (list(log.handlers), log.propagate)
    with pytest.raises(ParameterError, match="Drake cannot parse"):
        add_skeleton(DiagramBuilder(), parameters)
    assert (list(log.handlers), log.propagate) == before


def test_skeleton_changed_after_loading(tmp_path):
    """The file is checked again where Drake parses it (it may change after loading)."""
    sdf = tmp_path / "jumper.sdf"
    sdf.write_text(SHIPPED_SDF)
    parameters = load_parameters(_yaml_with_skeleton(tmp_path, sdf.name))
    sdf.unlink()
    with pytest.raises(ParameterError) as info:
        add_skeleton(DiagramBuilder(), parameters)
    assert str(sdf) in _one_line(info.value)


def test_skeleton_of_a_dict_resolves_against_its_source():
    data = load_parameters("revised").to_dict()
    data["skeleton"] = "nowhere.sdf"
    with pytest.raises(
        ParameterError, match=r"^<dict>: skeleton 'nowhere.sdf' \(/.*/nowhere.sdf\) does not exist"
    ):
        parameters_from_dict(data)


# ------------------------------------------------------------------ set: of a boolean field


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("true", True),
        ("false", False),
        ("yes", True),
        ("no", False),
        ("True", True),
        ("on", True),
        ("off", False),
        ("1", True),
        ("0", False),
    ],
)
def test_set_a_boolean_field(text, expected):
    parameters = load_parameters("revised")
    manipulation = f"set:heel_contact.enabled={text}"
    applied = apply_manipulations(parameters, [manipulation])
    assert applied.parameters.heel_contact.enabled is expected
    assert parameters.heel_contact.enabled is False  # the caller's set is unchanged
    # the recorded string reads back as the same manipulation
    again = apply_manipulations(parameters, list(applied.manipulations))
    assert again.parameters == applied.parameters


@pytest.mark.parametrize("text", ["maybe", "2", "0.5", "[1]", "null"])
def test_set_a_boolean_field_to_a_non_boolean(text):
    parameters = load_parameters("revised")
    manipulation = f"set:heel_contact.enabled={text}"
    with pytest.raises(InputError) as info:
        check_manipulations(parameters, [manipulation])
    message = _one_line(info.value)
    assert manipulation in message
    assert "heel_contact.enabled needs true or false" in message
    assert "section" not in message


def test_set_a_section_names_its_fields():
    parameters = load_parameters("revised")
    with pytest.raises(InputError) as info:
        check_manipulations(parameters, ["set:heel_contact=true"])
    message = _one_line(info.value)
    assert "heel_contact is a section" in message
    assert "enabled" in message and "stiffness" in message


def test_set_a_string_field_to_a_yaml_boolean_word():
    """A string field takes the word as written (YAML would read 'yes' as a boolean)."""
    parameters = load_parameters("revised")
    out = apply_manipulations(parameters, ["set:description=yes"]).parameters
    assert out.description == "yes"


def test_boolean_manipulation_from_the_cli(capsys):
    assert main(["simulate", "--manipulation", "set:heel_contact.enabled=maybe"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs true or false" in err


# -------------------------------------------------------------- values that break the physics


@pytest.mark.parametrize(
    ("manipulation", "message"),
    [
        # k_SE = F_max / (strain l_SE,slack)^2 would divide by zero or overflow
        (
            "set:muscles.VAS.tendon_strain_at_max_force=1e-300",
            "muscles.VAS.tendon_strain_at_max_force: 1e-300 lies outside the physical range",
        ),
        (
            "set:muscles.VAS.tendon_slack_length=1e300",
            "muscles.VAS.tendon_slack_length: 1e+300 m lies outside the physical range",
        ),
        # k_PE = F_max / 2 / ((1 + width - r_PE) l_CE,opt)^2
        (
            "set:muscles.VAS.optimal_ce_length=1e-300",
            "muscles.VAS.optimal_ce_length: 1e-300 m lies outside the physical range",
        ),
        ("set:muscles.GAS.force_length_width=0.5", "muscles.GAS: the PE stiffness"),
        ("set:contractile.pe_rest_length_rel=1.56", "muscles.SOL: the PE stiffness"),
    ],
)
def test_parameters_whose_stiffness_is_not_finite(manipulation, message):
    parameters = load_parameters("revised")
    with pytest.raises(ParameterError) as info:
        apply_manipulations(parameters, [manipulation])
    text = _one_line(info.value)
    assert manipulation in text and message in text


def test_stiffness_of_the_published_sets_unchanged():
    for name in ("revised", "original"):
        parameters = load_parameters(name)
        table, _ = physics.pack(parameters)
        r_pe = parameters.contractile.pe_rest_length_rel
        for i, m in enumerate(parameters.muscles):
            extension = m.tendon_strain_at_max_force * m.tendon_slack_length
            assert table[i, physics.KSE] == m.max_isometric_force / extension**2
            span = ((1.0 + m.force_length_width) - r_pe) * m.optimal_ce_length
            assert table[i, physics.KPE] == 0.5 * m.max_isometric_force / span**2


# ------------------------------------------------------------ numbers that YAML reads as text


def test_set_a_list_with_exponents():
    """YAML 1.1 reads 1e-3 (no decimal point) as text; a list of a set: takes it as a number."""
    parameters = load_parameters("revised")
    text = "set:muscles.VAS.mtc_length.knee=[1e-1, 5e-2, 0]"
    out = apply_manipulations(parameters, [text]).parameters
    assert out.muscle("VAS").mtc_length["knee"] == (0.1, 0.05, 0.0)


@pytest.mark.parametrize(
    "value", ["[nan, 0.8, 2.5, 0.75]", "[.nan, 0.8, 2.5, 0.75]", "[inf, 0, 0, 0]"]
)
def test_set_a_posture_with_nan(value):
    parameters = load_parameters("revised")
    text = f"set:postures.squat={value}"
    with pytest.raises(ParameterError) as info:
        apply_manipulations(parameters, [text])
    message = _one_line(info.value)
    assert text in message and "postures.squat[0]: must be finite" in message


def test_parameter_file_number_written_as_text(tmp_path):
    data = yaml.safe_load((model_directory() / "revised.yaml").read_text())
    text = yaml.safe_dump(data).replace(
        "max_isometric_force: 8000.0", "max_isometric_force: 8e3", 1
    )
    assert "8e3" in text
    path = tmp_path / "model.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        load_parameters(path)
    message = _one_line(info.value)
    assert "max_isometric_force: expected a number, got the text '8e3'" in message
    assert "1.0e4" in message  # how to write it


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("postures.squat", [float("nan"), 0.8, 2.5, 0.75], "postures.squat[0]: must be finite"),
        ("segments", {"hat": {"mass": float("nan")}}, "segments.hat.mass: must be finite"),
        ("heel_contact.enabled", "yes", "heel_contact.enabled: expected true or false"),
    ],
)
def test_bad_values_in_a_parameter_file(tmp_path, capsys, path, value, message):
    data = yaml.safe_load((model_directory() / "revised.yaml").read_text())
    node = data
    keys = path.split(".")
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = value
    file = tmp_path / "model.yaml"
    file.write_text(yaml.safe_dump(data))
    assert main(["simulate", "--model", str(file)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@pytest.mark.parametrize(
    ("manipulation", "message"),
    [
        ("set:segments.hat.mass=-1", "segments.hat.mass: must be > 0"),
        ("set:segments.thigh.inertia=0", "segments.thigh.inertia: must be > 0"),
        ("scale:segments.hat.mass=-1", "segments.hat.mass: must be > 0"),
        ("set:segments.hat.mass=nan", "segments.hat.mass: must be finite"),
    ],
)
def test_negative_mass_through_a_manipulation(capsys, manipulation, message):
    assert main(["simulate", "--manipulation", manipulation]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and manipulation in err and message in err


@pytest.mark.parametrize(
    ("skeleton", "message"),
    [
        ("x" * 5000 + ".sdf", "cannot be looked up"),  # a name too long for the file system
        ("", "skeleton: expected a package:// URI or a file path, got ''"),
        ("   ", "skeleton: expected a package:// URI or a file path, got '   '"),
    ],
)
def test_skeleton_paths_the_file_system_refuses(tmp_path, skeleton, message):
    with pytest.raises(ParameterError) as info:
        load_parameters(_yaml_with_skeleton(tmp_path, skeleton))
    assert message in _one_line(info.value)


def test_integer_too_large_for_a_float(tmp_path):
    data = yaml.safe_load((model_directory() / "revised.yaml").read_text())
    data["muscles"]["VAS"]["max_isometric_force"] = 10**400
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError) as info:
        load_parameters(path)
    assert "muscles.VAS.max_isometric_force: must be finite" in _one_line(info.value)


def test_parameter_file_with_a_duplicate_key(tmp_path, capsys):
    """YAML keys are unique; PyYAML alone keeps the last of two silently."""
    text = (model_directory() / "revised.yaml").read_text()
    text = text.replace("  rate_constant:", "  rate_constant: 1.0\n  rate_constant:", 1)
    path = tmp_path / "model.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        load_parameters(path)
    message = _one_line(info.value)
    assert str(path) in message and "duplicate key 'rate_constant'" in message
    assert main(["simulate", "--model", str(path)]) == 2
    assert "duplicate key 'rate_constant'" in capsys.readouterr().err


def test_yaml_merge_keys_still_allowed(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("base: &b {a: 1, b: 2}\nderived:\n  <<: *b\n  b: 3\n")
    assert read_yaml(path) == {"base": {"a": 1, "b": 2}, "derived": {"a": 1, "b": 3}}


def test_overflowing_mtc_length_is_one_line(capfd):
    """l_OI coefficients near the largest float: no equilibrium, and no numpy warnings."""
    argv = ["simulate", "--manipulation", "scale:muscles.VAS.mtc_length.knee=1e308"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(argv) == 2
    assert not [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    err = capfd.readouterr().err
    assert err.count("\n") == 1, err
    assert "no static equilibrium" in err


def test_segment_override_outside_its_range(capsys):
    """A mass Drake would find not physically valid is refused by its range first."""
    assert main(["simulate", "--manipulation", "set:segments.hat.mass=1e308"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "segments.hat.mass: 1e+308 kg lies outside the physical range 0.01-500 kg" in err


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("stim0: [0.0535", "stim0: [1" + "0" * 400, "stim0: an integer too large for a float"),
        (
            "gamma0: [7.34753123e-6",
            "gamma0: [7e-6",
            "gamma0: expected a number, got the text '7e-6'",
        ),
        ("stim0: [0.0535", "stim0: [abc", "stim0: 'abc' is not a number"),
    ],
)
def test_bad_numbers_in_an_initial_state_file(tmp_path, capsys, old, new, message):
    text = (model_directory() / "run_a_initial_state.yaml").read_text()
    assert old in text
    path = tmp_path / "init.yaml"
    path.write_text(text.replace(old, new, 1))
    assert main(["simulate", "--initial-state", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"{path}: {message}" in err  # the file named once


def test_parameters_of_a_result_find_a_relative_skeleton(tmp_path, monkeypatch):
    """A set whose YAML names its SDF relative to itself is recorded (in every result)
    with the resolved path, so the result can be re-read from any folder."""
    folder = tmp_path / "models"
    folder.mkdir()
    (folder / "mine.sdf").write_text(SHIPPED_SDF)
    parameters = load_parameters(_yaml_with_skeleton(folder, "mine.sdf"))
    assert parameters.skeleton == "mine.sdf"  # the set keeps what its file says
    recorded = parameters.to_dict()
    assert recorded["skeleton"] == str(folder / "mine.sdf")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    again = parameters_from_dict(recorded, source="<parameters of result.json>")
    assert again.to_dict() == recorded
    # the shipped sets keep their package URI
    assert (
        load_parameters("revised").to_dict()["skeleton"]
        == "package://drake_jump/jumper_revised.sdf"
    )


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_device_files_are_refused(tmp_path):
    """/dev/zero never ends: reading it as a parameter file or an SDF would fill memory."""
    with pytest.raises(ParameterError, match=r"/dev/zero: is a device, expected a YAML"):
        load_parameters("/dev/zero")
    with pytest.raises(ParameterError, match=r"skeleton /dev/zero is not a regular file"):
        load_parameters(_yaml_with_skeleton(tmp_path, "/dev/zero"))


def test_oversized_parameter_file_is_refused(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as f:
        f.truncate(65 * 2**20)  # sparse: 65 MB of zero bytes
    with pytest.raises(ParameterError, match=r"huge.yaml: larger than 64 MB"):
        load_parameters(path)


def test_skeletons_parsed_in_threads_leave_the_logger_as_it_was(tmp_path):
    """Threaded workers build plants at once: the held-back log handler never stays."""
    good = load_parameters("revised")
    sdf = tmp_path / "thick.sdf"
    sdf.write_text(THICK_SDF)
    bad = load_parameters(_yaml_with_skeleton(tmp_path, sdf.name))
    log = logging.getLogger("drake")
    before = (list(log.handlers), log.propagate)

    def build(parameters):
        try:
            add_skeleton(DiagramBuilder(), parameters)
        except ParameterError:
            pass

    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        list(pool.map(build, [good, bad] * 16))
    assert (list(log.handlers), log.propagate) == before
