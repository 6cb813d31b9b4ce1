"""A stimulation family describes itself once (drake_jump.control.spec): the built-in
families' descriptions are complete, the command line and study files read the same
options, and a family defined here -- one common switch time for all six MTCs -- is
usable from the command line and a study file after one ``register`` line."""

from __future__ import annotations

import argparse
import inspect
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
import yaml

from drake_jump.cli.families import command_line
from drake_jump.cli.main import build_parser, main
from drake_jump.control import registry
from drake_jump.control.base import (
    N_MUSCLES,
    Control,
    DecisionVariables,
    StimulationKernel,
    Variable,
)
from drake_jump.control.registry import SPECS, control_from_dict, register
from drake_jump.control.spec import (
    NUMBER,
    OPTIMIZE,
    RATE,
    SIMULATE,
    FamilySpec,
    Option,
    common_options,
    flag_of,
)
from drake_jump.model.numba_cache import jit
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.families import optimisation
from drake_jump.studies.format import load_study
from drake_jump.studies.sweep import load_sweep, plan, sweep_command
from drake_jump.util.checks import number, rate, rate_to_json
from drake_jump.util.errors import InputError

BUILTIN = ("switch_time", "countermovement", "free")

# ----------------------------------------------------------------------------- the built-ins


@pytest.mark.parametrize("name", BUILTIN)
def test_every_option_has_one_name_a_type_a_default_and_help(name):
    spec = SPECS[name]
    keys = [k for o in spec.options for k in o.keys]
    assert len(keys) == len(set(keys))  # one name (and its aliases) per option
    for option in spec.options:
        assert option.name.isidentifier() and option.name.islower()
        assert option.type.parse is not None and option.type.metavar
        assert option.help and not option.help.endswith(".")
        assert option.commands and set(option.commands) <= {SIMULATE, OPTIMIZE}
        assert "(default " in option.describe()
        assert option.flags[0] == flag_of(option.name)


@pytest.mark.parametrize("name", BUILTIN)
@pytest.mark.parametrize("command", [SIMULATE, OPTIMIZE])
def test_the_options_are_the_arguments_of_create_with_its_defaults(name, command):
    spec = SPECS[name]
    target = spec.control.create if command == SIMULATE else spec.variables.create
    parameters = inspect.signature(target).parameters
    names = [o.name for o in spec.options_of(command)]
    assert sorted(names) == sorted(parameters)
    if command == OPTIMIZE:  # a study file's "allowed:" lists them in create's order
        assert names == list(parameters)
    for option in spec.options_of(command):
        default = parameters[option.name].default
        if default is inspect.Parameter.empty:
            continue
        if isinstance(default, (tuple, list)):
            assert list(option.default) == list(default), option.name
        else:
            assert option.default == default, option.name


@pytest.mark.parametrize("name", BUILTIN)
def test_the_command_line_and_a_study_file_take_the_same_options(name):
    """Every option of ``optimize`` is a study-file key (by its name and aliases) and a
    flag of ``optimize --control NAME`` (the common ones the command's own --bounds,
    --scale, --absolute-times); every ``simulate`` option a flag of ``simulate``."""
    spec = SPECS[name]
    for command in (SIMULATE, OPTIMIZE):
        parser = build_parser([command])
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        flags = set(sub.choices[command]._option_string_actions)
        for option in spec.options_of(command):
            wanted = (
                ("--absolute-times",)
                if option.name == "first_switch_at_zero"
                else (option.flags[:1] if option.common else option.flags)
            )
            assert set(wanted) <= flags, (option.name, wanted)
            if command == OPTIMIZE:
                for key in option.keys:
                    assert spec.canonical({key: option.default}, OPTIMIZE, "f") == {
                        option.name: option.default
                    }


def test_every_family_has_a_ramp_option_of_both_commands():
    for name in BUILTIN:
        spec = SPECS[name]
        assert spec.option(spec.ramp_option, SIMULATE) is not None
        assert spec.option(spec.ramp_option, OPTIMIZE) is not None


def test_aliases_of_todays_flags_and_keys():
    st, cm = SPECS["switch_time"], SPECS["countermovement"]
    assert st.option_of_flag("--reference").name == "reference_muscle"
    assert st.option_of_flag("--reference-muscle").name == "reference_muscle"
    assert st.option_of_flag("--lower").name == "lower_s"
    assert cm.option_of_flag("--rate").name == "drop_rate"
    assert cm.option_of_flag("--off-bounds").name == "off_bounds_s"
    assert cm.option_of_flag("--reference") is None  # its reference is another MTC's switch-off
    assert SPECS["free"].option_of_flag("--horizon").name == "horizon_s"
    with pytest.raises(InputError, match="given twice"):
        st.create({"reference": "GAS", "reference_muscle": "SOL"}, "f")


def test_a_countermovement_study_takes_a_ramp_rate_manipulation_as_its_rise_rate():
    """The ramp option of the countermovement family (rise_rate) is the one a study file's
    ramp-rate:R sets, as on the command line."""
    entry = optimisation(SPECS["countermovement"].control)
    assert entry.rate_option == "rise_rate"
    variables = entry.create({"drop_rate": 5, entry.rate_option: 8.0}, "here")
    assert (variables.drop_rate, variables.rise_rate) == (5.0, 8.0)


def test_the_countermovement_scale_of_every_variable(capsys):
    variables = SPECS["countermovement"].create({"scale_s": 0.004})
    assert set(variables.scale) == {0.004}


# ----------------------------------------------------------------------------- a new family

P_SWITCH, P_RATE = N_MUSCLES, N_MUSCLES + 1


@jit
def _common_stimulation(t, p, phase, out):
    for i in range(6):
        if not (phase[i] > 0.5 or t > p[6]):
            out[i] = p[i]
        elif math.isinf(p[7]):
            out[i] = 1.0
        else:
            out[i] = min(1.0, p[i] + p[7] * max(0.0, t - p[6]))


@jit
def _common_segment(t, p, phase):
    for i in range(6):
        phase[i] = 1.0 if p[6] <= t else 0.0


@dataclass(frozen=True)
class CommonSwitchControl(Control):
    """Every MTC switched on at one time (s), at a rate (1/s; inf: instant)."""

    family: ClassVar[str] = "common_switch"
    kernel: ClassVar[StimulationKernel] = StimulationKernel(
        _common_stimulation, _common_segment, N_MUSCLES + 2
    )

    switch_time_s: float
    ramp_rate: float = math.inf

    @classmethod
    def create(cls, switch_time_s: float = 0.0, ramp_rate: float = math.inf):
        t = number(switch_time_s, "switch time")
        if t < 0:
            raise InputError(f"switch time: must be >= 0 s, got {t:g}")
        return cls(t, rate(ramp_rate))

    def parameters(self, stim0: Sequence[float]) -> np.ndarray:
        return np.concatenate([np.asarray(stim0, float), [self.switch_time_s, self.ramp_rate]])

    def breakpoints(self, stim0: Sequence[float]) -> np.ndarray:
        ends = (
            []
            if math.isinf(self.ramp_rate)
            else [self.switch_time_s + (1.0 - s) / self.ramp_rate for s in stim0]
        )
        return np.unique(np.array([self.switch_time_s, *ends]))

    @property
    def switch_on_times(self) -> np.ndarray:
        return np.full(N_MUSCLES, self.switch_time_s)

    @property
    def rise_rate(self) -> float:
        return self.ramp_rate

    def to_dict(self) -> dict[str, Any]:
        return {"family": self.family, "switch_time_s": self.switch_time_s,
                "ramp_rate_per_s": rate_to_json(self.ramp_rate)}  # fmt: skip

    @classmethod
    def from_dict(cls, data: Any, where: str = "control") -> CommonSwitchControl:
        if not isinstance(data, Mapping) or set(data) != {"family", "switch_time_s",
                                                          "ramp_rate_per_s"}:  # fmt: skip
            raise InputError(f"{where}: expected family, switch_time_s, ramp_rate_per_s")
        return cls.create(data["switch_time_s"], data["ramp_rate_per_s"])


@dataclass(frozen=True)
class CommonSwitchVariables(DecisionVariables):
    """One variable: the common switch time (s)."""

    time: Variable
    ramp_rate: float = math.inf

    family: ClassVar[type[Control]] = CommonSwitchControl

    @classmethod
    def create(cls, initial_s=0.05, lower_s=0.0, upper_s=0.2, bounds=None, scale_s=0.02,
               first_switch_at_zero=False, ramp_rate=math.inf):  # fmt: skip
        lo, hi = dict(bounds or {}).get("ALL", (lower_s, upper_s))
        return cls(Variable("ALL", initial_s, scale_s, lo, hi), rate(ramp_rate))

    @property
    def variables(self) -> tuple[Variable, ...]:
        return (self.time,)

    def control(self, x):
        return CommonSwitchControl(float(self.check_vector(x)[0]), self.ramp_rate)

    def simulated_switch_times(self, x):
        return np.full(N_MUSCLES, float(self.check_vector(x)[0]))

    def decision_vector(self, control):
        return np.array([control.switch_time_s])

    def to_dict(self):
        return {"family": "common_switch", "time": self.time.to_dict(),
                "ramp_rate_per_s": rate_to_json(self.ramp_rate)}  # fmt: skip


COMMON_SPEC = FamilySpec(
    control=CommonSwitchControl,
    variables=CommonSwitchVariables,
    options=(
        Option(
            "switch_time_s", NUMBER, 0.0, "when every MTC switches on", "s", commands=(SIMULATE,)
        ),
        Option("initial_s", NUMBER, 0.05, "starting switch time", "s", commands=(OPTIMIZE,)),
        Option("lower_s", NUMBER, 0.0, "lower bound of the switch time", "s", commands=(OPTIMIZE,)),
        Option("upper_s", NUMBER, 0.2, "upper bound of the switch time", "s", commands=(OPTIMIZE,)),
        *common_options(0.02),
        Option("ramp_rate", RATE, math.inf, "STIM rise rate after the switch", "1/s"),
    ),  # fmt: skip
    ramp_option="ramp_rate",
    warm_start=lambda options, control: {**options, "initial_s": 0.0},
    times=lambda control: (("ALL",), np.array([control.switch_time_s])),
    with_times=lambda control, times: CommonSwitchControl.create(times[0], control.ramp_rate),
    describe=lambda control: [f"common switch       {control['switch_time_s']:.4f} s"],
    bounds_name="ALL",
    bounds_example="ALL=0:0.1",
)


@pytest.fixture
def common_family():
    register(COMMON_SPEC)  # the one line that makes the family known
    yield COMMON_SPEC
    registry.unregister(COMMON_SPEC.name)


def test_a_new_family_is_simulated_from_the_command_line(common_family, tmp_path, capsys):
    out = tmp_path / "jump.json"
    argv = ["simulate", "--control", "common_switch", "--switch-time", "0.02",
            "--manipulation", "ramp-rate:9", "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    record = json.loads(out.read_text())
    control = control_from_dict(record["control"])
    assert control == CommonSwitchControl(0.02, 9.0)
    assert "common switch       0.0200 s" in capsys.readouterr().out
    # an option of another family is refused naming both
    assert main(["simulate", "--control", "common_switch", "--off-times", "0,0,0,0,0,0"]) == 2
    assert "--off-times is an option of --control countermovement, not of --control " \
        "common_switch" in capsys.readouterr().err  # fmt: skip


def test_a_new_family_is_optimised_from_the_command_line(common_family, tmp_path, capsys):
    out = tmp_path / "best.json"
    argv = [
        "optimize",
        "--control",
        "common_switch",
        "--upper",
        "0.1",
        "--ramp-rate",
        "7",
        "--bounds",
        "ALL=0:0.08",
        "--optimizer",
        "nlopt",
        "--max-evaluations",
        "6",
        "--no-progress",
        "--json",
        str(out),
    ]  # fmt: skip (CMA-ES needs 2 variables)
    assert main(argv) == 0
    record = json.loads(out.read_text())
    control = control_from_dict(record["control"])
    assert isinstance(control, CommonSwitchControl) and control.ramp_rate == 7.0
    assert 0.0 <= control.switch_time_s <= 0.08
    variables = record["optimization"]["variables"]
    assert variables["family"] == "common_switch"
    assert variables["time"]["upper_s"] == 0.08  # --bounds over --upper


def test_a_new_family_from_a_study_file(common_family, tmp_path):
    study = {
        "conditions": [
            {"name": "common", "manipulations": ["ramp-rate:6"],
             "control": {"optimise": {"family": "common_switch", "upper_s": 0.15}}},
        ]
    }  # fmt: skip
    path = tmp_path / "common.yaml"
    path.write_text(yaml.safe_dump(study))
    loaded = load_study(path)
    (condition,) = loaded.conditions
    assert condition.control.family is CommonSwitchControl
    entry = optimisation(condition.control.family)
    options = {**condition.control.options, entry.rate_option: condition.ramp_rate}
    variables = entry.create(options, "here")
    assert isinstance(variables, CommonSwitchVariables)
    assert (variables.time.upper, variables.ramp_rate) == (0.15, 6.0)
    path.write_text(
        yaml.safe_dump(
            {
                "conditions": [
                    {"name": "c", "control": {"optimise": {"family": "common_switch", "nodes": 3}}}
                ]
            }
        )
    )
    with pytest.raises(InputError, match="unknown option 'nodes' of the common_switch family"):
        load_study(path)


def test_a_new_family_in_a_sweep(common_family, tmp_path):
    """A sweep optimises the family its ``control`` names at every point; its store and
    folder hold each point's control and switch-on times, whatever the family."""
    sweep = {
        "name": "common-sweep",
        "control": {"family": "common_switch", "upper_s": 0.15},
        "optimizer": {"method": "nlopt", "max_evaluations": 6},
        "sweep": {"tornado": [{"property": "fmax", "muscles": "VAS", "factors": [1.1]}]},
    }
    path = tmp_path / "common-sweep.yaml"
    path.write_text(yaml.safe_dump(sweep))
    loaded = load_sweep(path)
    the_plan = plan(loaded, loaded.optimizer_settings())
    variables = {type(t.optimisation.variables) for t in the_plan.tasks.values()}
    assert variables == {CommonSwitchVariables}
    outcome = sweep_command(
        path, tmp_path / "out", workers=1, fast=False, progress=False, stream=io.StringIO()
    )
    assert [r["status"] for r in outcome.rows] == ["ok", "ok"]
    for row in outcome.rows:
        control = control_from_dict(json.loads(row["control"]))
        assert isinstance(control, CommonSwitchControl) and 0.0 <= control.switch_time_s <= 0.15
        # every MTC switches on at the family's one time
        assert len({row[f"switch_{m}_s"] for m in MUSCLE_NAMES}) == 1
    with pytest.raises(InputError, match="control: a sweep's points take no initial"):
        load_sweep_dict = {**sweep, "control": {"family": "common_switch", "seeds": 2}}
        path.write_text(yaml.safe_dump(load_sweep_dict))
        load_sweep(path)


def test_the_new_family_leaves_the_registry_with_its_test(common_family):
    assert "common_switch" in registry.FAMILIES
    assert command_line("common_switch").bounds_example == "ALL=0:0.1"


def test_registering_a_description_that_is_not_its_create_fails():
    broken = FamilySpec(
        control=CommonSwitchControl,
        variables=CommonSwitchVariables,
        options=COMMON_SPEC.options[1:],  # no switch_time_s
        ramp_option="ramp_rate",
        warm_start=COMMON_SPEC.warm_start,
        times=COMMON_SPEC.times,
        with_times=COMMON_SPEC.with_times,
        describe=COMMON_SPEC.describe,
    )
    with pytest.raises(ValueError, match="are not the arguments of"):
        register(broken)
    assert "common_switch" not in SPECS
