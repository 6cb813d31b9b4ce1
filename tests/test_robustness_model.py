"""Bad model input answered with one line: skeleton files, manipulations, parameter values.

Every case is a typed :class:`~drake_jump.util.errors.DrakeJumpError` with a one-line
message naming the file or the manipulation and what is wrong, exit status 2 from the
command line, and no traceback.
"""

from __future__ import annotations

import pytest

from drake_jump.cli import main
from drake_jump.model.manipulations import apply_manipulations, check_manipulations
from drake_jump.model.params import load_parameters
from drake_jump.util.errors import InputError


def _one_line(err: BaseException | str) -> str:
    text = str(err)
    assert "\n" not in text.strip(), text
    assert "Traceback" not in text
    return text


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


def test_set_a_string_field_to_a_yaml_boolean_word(tmp_path):
    """A string field takes the word as written (YAML would read 'yes' as a boolean)."""
    parameters = load_parameters("revised")
    out = apply_manipulations(parameters, ["set:description=yes"]).parameters
    assert out.description == "yes"


def test_boolean_manipulation_from_the_cli(capsys):
    assert main(["simulate", "--manipulation", "set:heel_contact.enabled=maybe"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs true or false" in err
