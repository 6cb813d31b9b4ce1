"""The typed schema of study and sweep files and of the optimiser settings: strict
loading (one line naming the file and the key), documentation generated from it, and
one name per setting in files and on the command line."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from drake_jump.cli.common import optimizer_options, optimizer_settings_of
from drake_jump.cli.main import build_parser
from drake_jump.model.params import read_yaml
from drake_jump.model.resources import model_directory
from drake_jump.ocp.optimizer import (
    CmaesSettings,
    GradientSettings,
    IpoptSettings,
    NloptSettings,
    OptimizerSettings,
)
from drake_jump.studies.format import builtin_study
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.schema import (
    DOCS_PATH,
    OptimizerEntry,
    StudyFile,
    SweepFile,
    entry_values,
    formats_markdown,
    optimizer_settings,
)
from drake_jump.util.errors import InputError
from drake_jump.util.schema import load_typed, option_flag

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "path", sorted(model_directory().glob("study_*.yaml")), ids=lambda p: p.stem
)
def test_every_built_in_file_fits_the_schema(path):
    data = read_yaml(path, "study file")
    load_typed(SweepFile if "sweep" in data else StudyFile, data, str(path))


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"conditions": [{"name": "a", "nmae": 1}]}, "f.yaml: conditions[0]: unknown key 'nmae'"),
        ({"conditions": []}, "f.yaml: conditions: expected at least 1 entry"),
        (
            {"conditions": [{"name": "a"}], "optimizer": {"popsize": 1}},
            "f.yaml: optimizer: popsize: must be >= 2, got 1",
        ),
        (
            {"conditions": [{"name": "a"}], "optimizer": {"popsize": True}},
            "f.yaml: optimizer: popsize: expected a whole number, got True",
        ),
        (
            {"conditions": [{"name": "a"}], "optimizer": {"sigma0": "1"}},
            "f.yaml: optimizer: sigma0: expected a number, got '1'",
        ),
        (
            {"conditions": [{"name": "a"}], "optimizer": {"method": "bfgs"}},
            "f.yaml: optimizer: method: 'bfgs' is not one of",
        ),
        (
            {"conditions": [{"name": "a"}], "comparisons": [{"pairs": [{"baseline": "a"}]}]},
            "f.yaml: comparisons[0]: pairs[0]: missing key 'condition'",
        ),
        (
            {"conditions": [{"name": "a", "control": 5}]},
            "f.yaml: conditions[0]: control: expected text or list of number or mapping, got 5",
        ),
        ([1, 2], "f.yaml: top level: expected a mapping"),
    ],
)
def test_a_bad_study_file_is_one_line_naming_the_key(data, expected):
    with pytest.raises(InputError) as err:
        load_typed(StudyFile, data, "f.yaml")
    message = str(err.value)
    assert message.startswith(expected)
    assert "\n" not in message


def test_a_bad_sweep_file_names_the_key_inside_a_union():
    bad = {"sweep": {"tornado": [{"property": "fmax", "muscle": "VAS"}]}}
    with pytest.raises(InputError, match=r"^s.yaml: sweep: tornado\[0\]: unknown key 'muscle'"):
        load_typed(SweepFile, bad, "s.yaml")


def test_the_documentation_is_generated_from_the_schema():
    """docs/file_formats.md is what ``python -m drake_jump.studies.schema`` writes: run
    it again after changing the schema."""
    assert (ROOT / DOCS_PATH).read_text(encoding="utf-8") == formats_markdown()
    for cls in (StudyFile, SweepFile, OptimizerEntry):
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in formats_markdown()
            assert f.metadata["help"], f"{cls.__name__}.{f.name} has no help"


def test_every_back_end_setting_has_one_key_and_the_same_default():
    """Every field of every back end's settings is a key of OptimizerEntry (CMA-ES's by
    its own name, the others' prefixed by the back end), with the back end's default."""
    keys = {f.name for f in dataclasses.fields(OptimizerEntry)}
    backends = (
        ("", CmaesSettings),
        ("nlopt_", NloptSettings),
        ("ipopt_", IpoptSettings),
        ("gradient_", GradientSettings),
    )
    for prefix, cls in backends:
        for f in dataclasses.fields(cls):
            assert prefix + f.name in keys, f"{cls.__name__}.{f.name} cannot be set from a file"
    assert OptimizerEntry().settings() == OptimizerSettings()
    assert len(keys) == 3 + sum(len(dataclasses.fields(c)) for _, c in backends)


def test_settings_of_every_back_end_from_a_mapping():
    settings = optimizer_settings(
        {"method": "ipopt", "ipopt_tol": 1e-4, "nlopt_algorithm": "LN_SBPLX", "popsize": 8}
    )
    assert settings.method == "ipopt" and settings.ipopt.tol == 1e-4
    assert settings.nlopt.algorithm == "LN_SBPLX" and settings.cmaes.popsize == 8
    with pytest.raises(InputError, match=r"^fast: .*NLopt algorithm 'GD_MLSL'"):
        optimizer_settings({"nlopt_algorithm": "GD_MLSL"}, "fast")


def test_study_options_change_any_setting_by_its_key():
    study = builtin_study("strengthening")
    settings = StudyOptions(settings={"popsize": 12, "nlopt_algorithm": "LN_SBPLX"}).settings_for(
        study
    )
    assert settings.cmaes.popsize == 12 and settings.nlopt.algorithm == "LN_SBPLX"
    assert settings.max_evaluations == study.optimizer_settings().max_evaluations
    with pytest.raises(InputError, match=r"^options: popsize: must be >= 2"):
        StudyOptions(settings={"popsize": 1}).settings_for(study)
    # the inverse of OptimizerEntry.settings
    assert optimizer_settings(entry_values(settings)) == settings


def _subparser(name):
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


@pytest.mark.parametrize("command", ["optimize", "study"])
def test_every_setting_of_a_file_is_a_flag_of_the_commands(command):
    """A file's optimizer key and the flag are one name, both ways, in optimize and study;
    and where a command runs has the same flags in both."""
    flags = {s for a in _subparser(command)._actions for s in a.option_strings}
    for f in dataclasses.fields(OptimizerEntry):
        assert option_flag(f.name) in flags, f"{command} has no flag for {f.name}"
    for flag in ("--workers", "--scheduler", "--connect-timeout", "--no-progress"):
        assert flag in flags


def test_a_flag_sets_the_setting_of_its_key():
    parser = _subparser("optimize")
    args = parser.parse_args(["--popsize", "12", "--ipopt-tol", "1e-4", "--tolfun", "0"])
    given = optimizer_options(args)
    assert given == {"popsize": 12, "ipopt_tol": 1e-4, "tolfun_m": 0.0}
    settings = optimizer_settings_of(given)
    assert settings.cmaes.stall_tol_m == CmaesSettings().stall_tol_m  # --tolfun: tolfun only
    with pytest.raises(InputError, match=r"^--popsize: must be >= 2, got 1$"):
        optimizer_settings_of({"popsize": 1})
