"""Bad input: a one-line typed error from the API, exit status 2 from the CLI."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import drake_jump
from drake_jump.cli import main
from drake_jump.model.resources import model_directory
from drake_jump.util.errors import (
    DrakeJumpError,
    EquilibriumError,
    InputError,
    NoTakeoffError,
    ParameterError,
)

NO_EQUILIBRIUM = [2.5277, 0.3, 2.9, 0.7504]  # knee deeply flexed, shank far forward


def revised_data() -> dict:
    return yaml.safe_load((model_directory() / "revised.yaml").read_text())


def write(tmp_path: Path, data, name="model.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def edit(data: dict, path: str, value):
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node[k]
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


BAD_MODELS = [
    ("muscles.VAS.colour", "red", "unknown key 'colour'"),
    ("contractile.hill_a_rel", KeyError, "missing key 'hill_a_rel'"),
    ("muscles.SOL.max_isometric_force", -8000.0, "max_isometric_force: must be > 0"),
    ("muscles.GAS.force_length_width", 0.0, "force_length_width: must be > 0"),
    ("activation.rate_constant", float("nan"), "must be finite"),
    ("postures.squat", [2.5, 0.8, 2.5], "expected 4 numbers"),
    ("muscles.RF.mtc_length.knee", [0.3, 0.04], "expected 3 numbers"),
    ("muscles.HAM.optimal_ce_length", "long", "expected a number"),
    ("segments", {"thigh": {"mass": -1.0}}, "segments.thigh.mass: must be > 0"),
    ("segments", {"tail": {"mass": 1.0}}, "unknown segment 'tail'"),
]


@pytest.mark.parametrize("path,value,message", BAD_MODELS)
def test_bad_parameter_file_api(tmp_path, path, value, message):
    file = write(tmp_path, edit(revised_data(), path, value))
    with pytest.raises(ParameterError) as info:
        drake_jump.load_model(str(file))
    text = str(info.value)
    assert message in text and str(file) in text and "\n" not in text


@pytest.mark.parametrize("path,value,message", BAD_MODELS[:4])
def test_bad_parameter_file_cli(tmp_path, capsys, path, value, message):
    file = write(tmp_path, edit(revised_data(), path, value))
    assert main(["simulate", "--model", str(file)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "target,message",
    [
        ("missing.yaml", "does not exist"),
        ("folder", "is a folder"),
        ("broken.yaml", "not valid YAML"),
        ("list.yaml", "expected a mapping"),
    ],
)
def test_bad_files(tmp_path, capsys, target, message):
    (tmp_path / "folder").mkdir()
    write(tmp_path, "name: [unclosed\n", "broken.yaml")
    write(tmp_path, "- 1\n- 2\n", "list.yaml")
    path = str(tmp_path / target)
    with pytest.raises(DrakeJumpError, match=message):
        drake_jump.load_model(path)
    assert main(["simulate", "--model", path]) == 2
    assert message in capsys.readouterr().err
    assert main(["simulate", "--initial-state", path]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_unknown_model_name(capsys):
    with pytest.raises(ParameterError, match="unknown model 'stiff'"):
        drake_jump.load_model("stiff")
    assert main(["simulate", "--model", "stiff"]) == 2
    assert "unknown model 'stiff'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "times,message",
    [
        ([0.1] * 5, "expected 6 values"),
        ([0.1] * 7, "expected 6 values"),
        ([0.1, 0.1, -0.01, 0.1, 0.1, 0.1], "switch time of VAS: must be >= 0"),
        ([0.1, math.inf, 0.1, 0.1, 0.1, 0.1], "switch time of GAS: must be finite"),
        ([0.1, math.nan, 0.1, 0.1, 0.1, 0.1], "switch time of GAS: must be finite"),
        ("0.1,0.1", "expected 6 numbers"),
    ],
)
def test_bad_switch_times_api(model, times, message):
    with pytest.raises(InputError, match=message):
        drake_jump.simulate(model, times)


@pytest.mark.parametrize(
    "text", ["0.1,0.1,0.1", "0.1,0.1,0.1,0.1,0.1,-1", "0.1,0.1,0.1,0.1,0.1,inf", "a,b,c,d,e,f"]
)
def test_bad_switch_times_cli(capsys, text):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--switch-times", text])
    assert info.value.code == 2
    assert "--switch-times" in capsys.readouterr().err


@pytest.mark.parametrize("rate", [0.0, -5.0, math.nan, "fast"])
def test_bad_ramp_rate(model, rate):
    with pytest.raises(InputError, match="ramp rate"):
        drake_jump.simulate(model, [0.1] * 6, ramp_rate=rate)


def test_posture_without_equilibrium(model, capsys, tmp_path):
    with pytest.raises(EquilibriumError, match="no static equilibrium"):
        drake_jump.simulate(model, [0.1] * 6, posture=NO_EQUILIBRIUM)
    data = edit(revised_data(), "postures.bent", NO_EQUILIBRIUM)
    file = write(tmp_path, data)
    assert main(["simulate", "--model", str(file), "--posture", "bent"]) == 2
    assert "no static equilibrium" in capsys.readouterr().err
    assert main(["simulate", "--posture", "tiptoe"]) == 2
    assert "unknown posture 'tiptoe'" in capsys.readouterr().err


def test_no_takeoff_before_time_limit(model, capsys):
    with pytest.raises(NoTakeoffError, match="no take-off within 0.2 s"):
        drake_jump.simulate(model, [0.3] * 6, max_time=0.2)
    assert main(["simulate", "--switch-times", "0.3,0.3,0.3,0.3,0.3,0.3", "--max-time", "0.2"]) == 2
    assert "no take-off" in capsys.readouterr().err


@pytest.mark.parametrize(
    "change,message",
    [
        ({"stim0": [0.1] * 5}, "stim0: expected 6 values"),
        ({"stim0": [0.1, 0.1, 1.5, 0.1, 0.1, 0.1]}, "stim0[VAS]: must be <= 1.0"),
        ({"lce_rel0": [1.0, 1.0, 1.0, -1.0, 1.0, 1.0]}, "lce_rel0[RF]: must be > 0.0"),
        ({"gamma0": None}, "missing key 'gamma0'"),
        ({"colour": "red"}, "unknown key 'colour'"),
    ],
)
def test_bad_initial_state(tmp_path, capsys, published_runs, change, message):
    data = dict(published_runs["stored_run_A"]["initial_state"])
    for k, v in change.items():
        if v is None:
            del data[k]
        else:
            data[k] = v
    with pytest.raises(InputError) as info:
        drake_jump.InitialState.from_mapping(data)
    assert message in str(info.value)
    file = write(tmp_path, data, "init.yaml")
    assert main(["simulate", "--initial-state", str(file)]) == 2
    assert message in capsys.readouterr().err


def test_cli_prints_no_traceback():
    """The installed entry point: one line on stderr, exit status 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "drake_jump.cli", "simulate", "--model", "/nonexistent.yaml"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "/nonexistent.yaml: parameter file does not exist" in proc.stderr


def _exit_status(argv: list[str]) -> int:
    """main's status, or the status of argparse's exit for a malformed argument."""
    try:
        return main(argv)
    except SystemExit as exit:
        return int(exit.code)


SIX = "0.1,0.1,0.1,0.1,0.1,0.1"


@pytest.mark.parametrize(
    "argv,message",
    [
        (
            ["simulate", "--control", "twitch"],
            "drake-jump simulate: error: unknown control family 'twitch': use one of "
            "switch_time, countermovement",
        ),
        (["optimize", "--control", "twitch"], "unknown control family 'twitch'"),
        (
            ["simulate", "--off-times", SIX],
            "--off-times is an option of --control countermovement, not of --control switch_time",
        ),
        (
            ["simulate", "--control", "countermovement", "--switch-times", SIX],
            "--switch-times is an option of --control switch_time",
        ),
        (
            ["optimize", "--control", "countermovement", "--reference", "GAS"],
            "--reference is an option of --control switch_time",
        ),
        (["countermovement", "simulate", "--ramp-rate", "5"], "unrecognized arguments"),
        (["simulate", "--control", "countermovement", "--drop-rate", "0"], "--drop-rate"),
        (
            [
                "simulate",
                "--control",
                "countermovement",
                "--rise-rate",
                "5",
                "--manipulation",
                "ramp-rate:20",
            ],
            "give the ramp rate by --rise-rate or by ramp-rate:, not both",
        ),
        (["simulate", "--switch-times", "0.1,0.1"], "argument --switch-times"),
    ],
)
def test_cli_control_family_errors_are_one_line(capsys, argv, message):
    assert _exit_status(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_cli_unknown_control_prints_one_line():
    proc = subprocess.run(
        [sys.executable, "-m", "drake_jump.cli", "simulate", "--control", "twitch"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "unknown control family 'twitch'" in proc.stderr
