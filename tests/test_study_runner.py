"""Running studies: the strengthening experiment, the study folder, invalid conditions,
a study of two families in fast mode, and fast mode itself."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from drake_jump.analysis.results import load_result
from drake_jump.cli import main
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.problem import constrained_apex
from drake_jump.studies.format import builtin_study, study_from_dict
from drake_jump.studies.options import FAST_ENV
from drake_jump.studies.runner import (
    StudyOptions,
    fast_mode,
    findings,
    run_study,
    study_command,
    timing_change,
)
from drake_jump.util.errors import InputError
from drake_jump.util.files import json_text

from .test_simulate_api import SUMMARY_KEYS

CONDITIONS = ("reference", "stronger_not_reoptimised", "stronger_reoptimised")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    """The strengthening study in fast mode, its conditions optimised on a process pool of
    two workers (the suite's one study on a pool; the others run in this process, whose
    numbers are the same, without the workers' start-up)."""
    out = tmp_path_factory.mktemp("study") / "strengthening"
    outcome = run_study(
        builtin_study("strengthening"),
        out,
        StudyOptions.fast(workers=2, progress=False, command="test"),
    )
    return outcome, out


@pytest.fixture(scope="module")
def full_run():
    """The strengthening study at the default optimiser settings (no folder), in this
    process."""
    return run_study(
        builtin_study("strengthening"),
        None,
        StudyOptions(workers=1, progress=False, animation=False, replay=False),
    )


@pytest.mark.heavy
def test_strengthening_reproduces_the_seed_pattern(full_run):
    """Bobbert (2009): with the old control the stronger model jumps lower, with less
    work and a lower efficacy; with re-optimised control it jumps higher."""
    s = {name: full_run.conditions[name].result.summary for name in CONDITIONS}
    ref, old, new = (s[n] for n in CONDITIONS)
    assert old["apex_height_m"] < ref["apex_height_m"]
    assert old["total_mtc_work_J"] < ref["total_mtc_work_J"]
    assert old["efficacy_ratio"] < ref["efficacy_ratio"]
    assert new["apex_height_m"] > ref["apex_height_m"]
    # the reference optimum beats the published run A (1.4330 m)
    assert ref["apex_height_m"] > 1.4330
    # and its total work and efficacy are within a few % of Table 1 (659 J, 0.87)
    assert ref["total_mtc_work_J"] == pytest.approx(659, rel=0.03)
    assert ref["efficacy_ratio"] == pytest.approx(0.87, abs=0.01)


@pytest.mark.heavy
def test_study_folder_contents(fast_run):
    outcome, out = fast_run
    for name in (
        "index.md",
        "index.html",
        "study.json",
        "summary.md",
        "summary.csv",
        "switch_times.md",
        "sensitivity.md",
        "sensitivity.csv",
        "published.md",
        "published.csv",
        "report/index.html",
        "report/stick.png",
        "report/muscles.png",
        "report/work.csv",
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in CONDITIONS:
        loaded = load_result(out / "conditions" / f"{name}.json")
        assert loaded.result.summary["apex_height_m"] == pytest.approx(
            outcome.conditions[name].result.summary["apex_height_m"], abs=1e-6
        )
    assert not list(out.parent.glob(".strengthening.tmp-*"))  # nothing half-written left
    # fast mode writes PNG figures only, and the pages link no SVG copy
    assert not list(out.rglob("*.svg"))
    assert ".svg" not in (out / "report" / "index.md").read_text()


def test_study_json_and_summary_table_hold_the_results(fast_run):
    outcome, out = fast_run
    data = json.loads((out / "study.json").read_text())
    assert list(data["conditions"]) == list(CONDITIONS)
    # what drake-jump study --json writes: each condition's summary, its control's times
    summaries = json.loads(json_text(outcome.summaries()))
    assert list(summaries) == list(CONDITIONS)
    for entry in summaries.values():
        assert SUMMARY_KEYS <= set(entry) and "switch_times_s" in entry
    for name in CONDITIONS:
        entry = data["conditions"][name]
        assert SUMMARY_KEYS <= set(entry)
        assert entry["apex_height_m"] == outcome.conditions[name].result.summary["apex_height_m"]
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["condition"] for r in rows] == list(CONDITIONS)
    for r in rows:
        s = outcome.conditions[r["condition"]].result.summary
        assert float(r["apex (m)"]) == pytest.approx(s["apex_height_m"])
        assert float(r["efficacy"]) == pytest.approx(s["efficacy_ratio"])


def test_reuse_applies_the_source_switch_times(fast_run):
    outcome, _ = fast_run
    ref = outcome.conditions["reference"]
    old = outcome.conditions["stronger_not_reoptimised"]
    np.testing.assert_array_equal(old.switch_times_s, ref.switch_times_s)
    # from the stronger model's own equilibrium, not the reference's
    assert old.result.initial_state.stim0 != ref.result.initial_state.stim0
    assert old.optimization is None and old.sensitivity is None
    assert set(ref.sensitivity) == set(MUSCLE_NAMES)


def test_published_table_matches_the_reference_data(fast_run, published_runs):
    outcome, out = fast_run
    table = published_runs["bobbert2009_table1"]
    pub = outcome.study.published["conditions"]
    assert pub["reference"]["mtc_work_J"] == table["reference"]["mtc_work_J"]
    assert (
        pub["stronger_not_reoptimised"]["total_J"] == table["stronger_not_reoptimised"]["total_J"]
    )
    assert pub["stronger_reoptimised"]["mtc_work_J"] == table["stronger_reoptimised"]["mtc_work_J"]
    rows = list(csv.reader((out / "published.csv").open()))
    ours = [r for r in rows if r[:2] == ["reference", "drake_jump"]][0]
    s = outcome.conditions["reference"].result.summary
    assert [float(v) for v in ours[2:8]] == pytest.approx(
        [s["mtc_work_J"][m] for m in MUSCLE_NAMES]
    )


def test_timing_change_is_independent_of_a_common_shift():
    before = np.array([0.1, 0.1, 0.09, 0.1, 0.08, 0.08])
    after = before + 0.02
    assert timing_change(before, after) == pytest.approx(np.zeros(6))
    later_vas = before.copy()
    later_vas[2] += 0.006
    change = timing_change(before, later_vas)
    assert change[2] == pytest.approx(0.006)
    assert change[0] == pytest.approx(-0.006 / 5)


def test_invalid_condition_is_reported_and_the_study_goes_on(tmp_path):
    study = study_from_dict(
        {
            "name": "mixed",
            "conditions": [
                {
                    "name": "fine",
                    "control": {"switch_times": [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]},
                },
                {"name": "too_deep", "manipulations": ["posture:depth=1.3"], "control": "optimise"},
                {"name": "copy", "control": {"reuse": "too_deep"}},
            ],
        }
    )
    outcome = run_study(study, tmp_path / "mixed", StudyOptions.fast(workers=1, progress=False))
    assert outcome.conditions["fine"].status == "ok"
    assert outcome.conditions["too_deep"].status == "invalid"
    assert "too_deep" in outcome.conditions["too_deep"].error
    assert outcome.conditions["copy"].status == "skipped"
    summary = (tmp_path / "mixed" / "summary.md").read_text()
    assert "invalid" in summary and "skipped" in summary


SMALL_STUDY = {
    "name": "small",
    "fast": {"max_evaluations": 16, "popsize": 8},
    "conditions": [
        {"name": "reference", "control": "optimise"},
        {
            "name": "stronger",
            "manipulations": ["strengthen:VAS,RF:1.2"],
            "control": {"reuse": "reference"},
        },
    ],
}
"""A study file of an optimised condition and one that reuses its control: the command
line's path of the strengthening study (its JSON, from the same summaries, is checked on
the study run above) at a third of its cost."""


def test_cli_study_json(capsys, tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL_STUDY))
    out = tmp_path / "results" / "s"
    out.parent.mkdir()  # a missing parent folder is refused, never made
    assert (
        main(
            [
                "study",
                str(path),
                "--fast",
                "--no-progress",
                "--workers",
                "1",
                "--out",
                str(out),
                "--json",
                "-",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert list(data) == ["reference", "stronger"]
    for entry in data.values():
        assert SUMMARY_KEYS <= set(entry) and "switch_times_s" in entry
    # the study's fast settings (16 jumps, popsize 8): the start, then one generation
    assert data["reference"]["evaluations"] == 1 + 8
    assert data["stronger"]["switch_times_s"] == data["reference"]["switch_times_s"]
    assert (out / "study.json").is_file()


def test_cli_bad_study(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("conditions:\n  - name: a\n    manipulations: ['strengthen:XYZ:1.2']\n")
    assert main(["study", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "XYZ" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    assert main(["study", "strengthening", "--fast", "--out", str(tmp_path / "taken")]) == 2
    assert "not a study folder" in capsys.readouterr().err
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"


# ------------------------------------------------------------------ fast mode


@pytest.mark.parametrize(
    ("value", "on"),
    [("1", True), ("true", True), ("Yes", True), (" TRUE ", True)]
    + [("0", False), ("false", False), ("no", False), ("", False), ("False", False)],
)
def test_fast_mode_reads_the_environment(monkeypatch, value, on):
    monkeypatch.setenv(FAST_ENV, value)
    assert fast_mode() is on


def test_fast_mode_is_off_without_the_variable_and_rejects_other_values(monkeypatch):
    monkeypatch.delenv(FAST_ENV, raising=False)
    assert fast_mode() is False
    monkeypatch.setenv(FAST_ENV, "maybe")
    with pytest.raises(InputError, match="DRAKE_JUMP_FAST='maybe': use 1, true or yes"):
        fast_mode()


def test_study_options_choose_the_settings():
    """The study file's ``optimizer`` settings, or its ``fast`` ones in fast mode (read
    here from the file itself: its budgets are the study's to choose), with the options'
    seed and budget over them."""
    study = builtin_study("countermovement")
    data = yaml.safe_load((ROOT / "sdf" / "study_countermovement.yaml").read_text())
    full, small = data["optimizer"], data["fast"]
    chosen = StudyOptions().settings_for(study)
    assert (chosen.max_evaluations, chosen.cmaes.popsize) == (
        full["max_evaluations"],
        full["popsize"],
    )
    fast = StudyOptions.fast().settings_for(study)
    assert (fast.max_evaluations, fast.cmaes.popsize) == (
        small["max_evaluations"],
        small["popsize"],
    )
    chosen = StudyOptions.fast(seed=4, max_evaluations=40).settings_for(study)
    assert (chosen.max_evaluations, chosen.seed, chosen.cmaes.popsize) == (40, 4, small["popsize"])
    assert StudyOptions().settings_for(builtin_study("strengthening")).max_evaluations == 5000
    with pytest.raises(InputError, match="workers"):
        StudyOptions(workers=0)


# ------------------------------------------------------------------ two families


CMJ_5 = builtin_study("countermovement").condition("CMJ_5").control.options
"""The countermovement study's start at dSTIM/dt 5/s (drop_rate and initial times): 16
jumps from it make a countermovement whose lowest posture has a static equilibrium."""
TINY = {
    "name": "tiny",
    "heel_contact": True,
    "fast": {"max_evaluations": 16, "popsize": 8},
    "conditions": [
        {"name": "cmj", "control": {"optimise": {"family": "countermovement", **CMJ_5}}},
        {
            "name": "sj",
            "start": {"lowest_posture_of": "cmj"},
            "control": {"optimise": {"ramp_rate": 5, "initial": "cmj"}},
        },
        {"name": "copy", "control": {"reuse": "cmj"}},
        {"name": "given", "control": {"switch_times": [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]}},
    ],
    "comparisons": [
        {
            "name": "effect",
            "keys": [
                "apex_height_m",
                "lowest_cm_height_m",
                "propulsion_work_J",
                "active_state_at_start_of_shortening",
            ],
            "axis": "dSTIM/dt (1/s)",
            "explain": True,
            "report": True,
            "pairs": [{"baseline": "sj", "condition": "cmj", "label": "5", "x": 5}],
        }
    ],
}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "tiny"
    outcome = run_study(
        study_from_dict(TINY), out, StudyOptions.fast(workers=1, progress=False, command="test")
    )
    return outcome, out


@pytest.mark.heavy
def test_a_study_of_two_families_in_fast_mode(tiny_run):
    outcome, out = tiny_run
    c = outcome.conditions
    assert all(x.status == "ok" for x in c.values()), {n: x.error for n, x in c.items()}
    assert c["cmj"].control.family == "countermovement"
    assert c["sj"].control.family == "switch_time" and c["sj"].control.ramp_rate == 5.0
    assert c["cmj"].control.drop_rate == c["cmj"].control.rise_rate == 5.0
    assert c["copy"].control == c["cmj"].control and c["copy"].optimization is None
    for name in ("cmj", "sj"):
        assert c[name].optimization["evaluations"] == 1 + 8  # start, one generation of 8
        assert c[name].model.parameters.heel_contact.enabled  # the study's heel contact
        # the Diagram re-run of the optimum scores what the optimiser's compiled engine
        # found (the objective: the apex less the depth limit's penalties)
        o, summary = c[name].optimization["describe"], c[name].result.summary
        objective = constrained_apex(
            summary["apex_height_m"],
            summary["lowest_cm_height_m"],
            o["minimum_cm_height_m"],
            summary["peak_pe_force_N"],
        )
        assert objective == pytest.approx(o["engine_apex_height_m"], abs=1e-4)
    # the CMJ starts standing, the SJ where the CMJ was lowest, at rest
    cmj, sj = c["cmj"].summary(), c["sj"].summary()
    assert "standing" in c["cmj"].start and "lowest-CM posture of 'cmj'" in c["sj"].start
    assert sj["initial_cm_height_m"] == pytest.approx(cmj["lowest_cm_height_m"], abs=2e-3)
    assert sj["other_kinetic_energy_at_lowest_cm_J"] < 1e-3
    assert cmj["lowest_cm_height_m"] < cmj["initial_cm_height_m"] - 0.05
    assert abs(cmj["energy_balance_residual_J"]) < 0.005 * cmj["propulsion_work_J"]
    # sensitivity by the times of each family
    assert set(c["sj"].sensitivity) == set(MUSCLE_NAMES)
    assert set(c["cmj"].sensitivity) == {f"{m}.{k}" for m in MUSCLE_NAMES for k in ("off", "on")}


def test_the_comparison_of_two_families(tiny_run, capsys):
    outcome, out = tiny_run
    (comparison,) = json.loads((out / "study.json").read_text())["comparisons"]
    (pair,) = comparison["pairs"]
    cmj, sj = (outcome.conditions[n].summary() for n in ("cmj", "sj"))
    apex = pair["values"]["apex_height_m"]
    assert apex["difference"] == pytest.approx(cmj["apex_height_m"] - sj["apex_height_m"])
    d = pair["decomposition_J"]
    # The split into from_work_J + from_efficacy_J adds up to the difference by its
    # definition (dW e_b + W_c de), so there is nothing to check in it. Its total, the
    # extra effective energy of the propulsion (energies at the lowest CM and at
    # take-off), is M g times the difference of the rises from the lowest CM to the apex
    # (the apex from the take-off state; the CM is at rest vertically at both ends, to
    # the sampling of the lowest point: 0.05 J a jump); and it is checked against the
    # work done (the energy flows) below.
    g = 9.81
    rises = [s["apex_height_m"] - s["lowest_cm_height_m"] for s in (cmj, sj)]
    assert d["effective_energy_difference_J"] == pytest.approx(
        cmj["total_mass_kg"] * g * (rises[0] - rises[1]), abs=0.1
    )
    # the energy flows add up to the extra effective energy (the energy balance)
    assert abs(pair["energy_flows_J"]["residual_J"]) < 0.005 * cmj["propulsion_work_J"]
    q = pair["values"]["active_state_at_start_of_shortening"]
    assert set(q["difference"]) == set(MUSCLE_NAMES)
    text = " ".join(findings(outcome))
    assert "come from the extra work" in text and "active state at the start of shortening" in text
    rows = list(csv.DictReader((out / "comparisons.csv").open()))
    assert {r["key"] for r in rows} == set(TINY["comparisons"][0]["keys"])
    assert len(rows) == 3 + 6
    for name in (
        "comparisons/effect.md",
        "comparisons/effect.png",
        "comparisons/effect_active_state_at_start_of_shortening.png",
        "comparisons/effect/5/index.md",
        "comparisons/effect/5/muscles.png",
        "conditions/cmj.json",
    ):
        assert (out / name).is_file(), name
    index = (out / "index.md").read_text()
    assert "## Comparisons" in index and "comparisons/effect.png" in index
    # a countermovement result file is re-run as a countermovement
    loaded = load_result(out / "conditions" / "cmj.json")
    assert loaded.result.control == outcome.conditions["cmj"].control


@pytest.mark.heavy
def test_study_command_prints_the_summary_and_writes_json(tmp_path, capsys):
    out = tmp_path / "results" / "given"
    out.parent.mkdir()  # a missing parent folder is refused, never made
    study = study_from_dict({"name": "given", "conditions": [TINY["conditions"][-1]]})
    outcome = study_command(
        study, out, workers=1, fast=True, progress=False, json=tmp_path / "s.json"
    )
    data = json.loads((tmp_path / "s.json").read_text())
    assert list(data) == list(outcome.conditions) == ["given"]
    assert SUMMARY_KEYS <= set(data["given"])
    text = capsys.readouterr().out
    assert text.startswith("| condition | status | apex (m)")
    assert f"study folder: {out}" in text
    study_command(study, out, workers=1, fast=True, progress=False, json="-")
    assert list(json.loads(capsys.readouterr().out)) == ["given"]  # JSON only
    with pytest.raises(InputError, match="either --workers or --scheduler"):
        study_command("strengthening", tmp_path / "x", workers=2, scheduler="tcp://x:1")
