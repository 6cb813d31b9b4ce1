"""Running studies: the strengthening experiment, the study folder, invalid conditions."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from drake_jump.analysis.report import load_result
from drake_jump.cli import main
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.format import builtin_study, study_from_dict
from drake_jump.studies.runner import StudyOptions, run_study, timing_change

from .test_simulate_api import SUMMARY_KEYS

CONDITIONS = ("reference", "stronger_not_reoptimised", "stronger_reoptimised")


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "strengthening"
    outcome = run_study(
        builtin_study("strengthening"),
        out,
        StudyOptions.fast(workers=2, progress=False, command="test"),
    )
    return outcome, out


@pytest.fixture(scope="module")
def full_run():
    """The strengthening study at the default optimiser settings (no folder)."""
    return run_study(
        builtin_study("strengthening"),
        None,
        StudyOptions(workers=2, progress=False, animation=False, replay=False),
    )


def test_strengthening_reproduces_the_seed_pattern(full_run):
    """Bobbert (2009): with the old control the stronger model jumps lower, with less
    work and a lower efficacy; with re-optimised control it jumps higher."""
    s = {name: full_run.conditions[name].result.summary for name in CONDITIONS}
    ref, old, new = (s[n] for n in CONDITIONS)
    assert old["apex_height_m"] < ref["apex_height_m"]
    assert old["total_mtc_work_J"] < ref["total_mtc_work_J"]
    assert old["efficacy_ratio"] < ref["efficacy_ratio"]
    assert new["apex_height_m"] > ref["apex_height_m"]
    # the reference optimum beats the published run A (1.4330 m; issue 3)
    assert ref["apex_height_m"] > 1.4330
    # and its total work and efficacy are within a few % of Table 1 (659 J, 0.87)
    assert ref["total_mtc_work_J"] == pytest.approx(659, rel=0.03)
    assert ref["efficacy_ratio"] == pytest.approx(0.87, abs=0.01)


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


def test_study_json_and_summary_table_hold_the_results(fast_run):
    outcome, out = fast_run
    data = json.loads((out / "study.json").read_text())
    assert list(data["conditions"]) == list(CONDITIONS)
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


def test_cli_study_json(capsys, tmp_path):
    out = tmp_path / "results" / "s"  # the parent folder is made as needed
    assert (
        main(
            [
                "study",
                "strengthening",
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
    assert list(data) == list(CONDITIONS)
    for entry in data.values():
        assert SUMMARY_KEYS <= set(entry) and "switch_times_s" in entry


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
