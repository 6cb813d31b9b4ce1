"""Figures, the report folder, result files and the ``drake-jump report`` command.

Two conditions (run A and a jump from the revised set's own equilibrium with a STIM
ramp of 20/s) are simulated once; one full report (every figure, the animation and
the replays) is written once and inspected by several tests. Cheaper reports (PNG
only, no animation or replay) serve the tests of replacing, failing and the CLI.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from PIL import Image

import drake_jump
from drake_jump.analysis import bookkeeping as analysis
from drake_jump.analysis import figures, report, results
from drake_jump.cli import main as cli_main
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES
from drake_jump.util.errors import DrakeJumpError, InputError, ParameterError
from drake_jump.util.tables import Column, Table

ROOT = Path(__file__).resolve().parents[1]
RUN_A_STATE = ROOT / "sdf" / "run_a_initial_state.yaml"
CHEAP = {"formats": ("png",), "animation": False, "replay": False, "figure_names": ("work",)}
"""A quick report (one small figure) for the tests of replacing, failing and the CLI."""


@pytest.fixture(scope="module")
def ramp(model, run_a_switch_times):
    return drake_jump.simulate(model, run_a_switch_times, ramp_rate=20.0)


@pytest.fixture(scope="module")
def conditions(run_a, ramp):
    return {"run A": run_a, "ramp 20/s": ramp}


@pytest.fixture(scope="module")
def full_report(conditions, model, tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "report"
    written = report.write_report(
        conditions, out, models={name: model for name in conditions}, title="test report"
    )
    return written


@pytest.fixture(scope="module")
def run_a_json(tmp_path_factory) -> Path:
    """Run A written by ``drake-jump simulate --json`` (no time series)."""
    path = tmp_path_factory.mktemp("files") / "run_a.json"
    status = cli_main(["simulate", "--initial-state", str(RUN_A_STATE), "--json", str(path)])
    assert status == 0
    return path


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _lines_of_color(ax, color) -> int:
    return sum(1 for line in ax.get_lines() if to_rgba(line.get_color()) == to_rgba(color))


# ----------------------------------------------------------------------------- figures


def test_figures_have_the_expected_panels_and_conditions(conditions):
    colors = figures.condition_colors(list(conditions))
    expected_axes = {
        figures.stick_figure: len(conditions),
        figures.muscle_figure: len(figures.MUSCLE_ROWS) * len(MUSCLE_NAMES),
        figures.time_series_figure: 3 * len(MUSCLE_NAMES) + len(JOINT_NAMES) + 2,
        figures.work_figure: 2,
        figures.energy_figure: len(conditions),
    }
    made = {}
    for make, count in expected_axes.items():
        fig = make(conditions)
        assert len(fig.axes) == count, make.__name__
        made[make] = fig
    # one panel per condition, each with one stick per interval in its colour
    for ax, (name, r) in zip(made[figures.stick_figure].axes, conditions.items(), strict=True):
        sticks = int(np.floor(r.time[-1] / figures.STICK_INTERVAL + 1e-9)) + 1
        assert _lines_of_color(ax, colors[name]) == sticks
        assert name in ax.get_title()
        arrows = [p for p in ax.patches if p.__class__.__name__ == "FancyArrowPatch"]
        assert len(arrows) == 2 * sticks  # ground reaction force and gravity per stick
    # every condition in every overlaid panel, and in the legend
    for make in (figures.muscle_figure, figures.time_series_figure):
        fig = made[make]
        for ax in fig.axes:
            for name in conditions:
                assert _lines_of_color(ax, colors[name]) >= 1, (make.__name__, name)
        labels = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
        assert all(name in labels for name in conditions)
    # the CE-force panels carry each condition's force-length parabola (dashed)
    force_row = figures.MUSCLE_ROWS.index("ce_force")
    for i, ax in enumerate(made[figures.muscle_figure].axes):
        dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
        assert len(dashed) == (len(conditions) if i // len(MUSCLE_NAMES) == force_row else 0)
    # a single result is one condition
    assert len(figures.stick_figure(conditions["run A"]).axes) == 1


def test_the_isometric_parabola_is_fmax_times_force_length(run_a, model):
    fig = figures.muscle_figure({"a": run_a})
    row = figures.MUSCLE_ROWS.index("ce_force")
    for i, name in enumerate(MUSCLE_NAMES):
        ax = fig.axes[row * len(MUSCLE_NAMES) + i]
        (dashed,) = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
        x, y = dashed.get_data()
        m = model.parameters.muscle(name)
        peak = np.max(y)
        assert peak <= m.max_isometric_force * (1 + 1e-12)
        rel = 1 - ((x / m.optimal_ce_length - 1) / m.force_length_width) ** 2
        np.testing.assert_allclose(y, np.maximum(rel, 1e-5) * m.max_isometric_force, rtol=1e-12)
        # the CE force stays below the parabola at maximal activation when shortening
        shortening = run_a.ce_velocity[:, i] < 0
        bound = np.interp(run_a.ce_length[shortening, i], x, y)
        assert np.all(run_a.ce_force[shortening, i] <= bound * (1 + 1e-6))


def test_figures_render_headless_to_files(conditions, tmp_path):
    paths = figures.save_figure(figures.work_figure(conditions), tmp_path / "work")
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<svg" in paths[1].read_text()[:2000]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_figures_reject_bad_conditions(run_a):
    with pytest.raises(InputError, match="at least one condition"):
        figures.stick_figure({})
    with pytest.raises(InputError, match="expected a SimulationResult"):
        figures.muscle_figure({"a": 1})
    with pytest.raises(InputError, match="interval"):
        figures.stick_figure(run_a, interval=0.0)


# ----------------------------------------------------------------------------- the report


@pytest.mark.heavy
def test_report_contains_every_promised_file(full_report, conditions):
    folder = full_report.folder
    replays = [report.replay_file_name(n) for n in conditions]
    present = sorted(p.name for p in folder.iterdir())
    assert set(report.REPORT_FILES) | set(replays) == set(present)
    assert sorted(full_report.files) == present
    assert all((folder / name).stat().st_size > 500 for name in present)
    # no temporary or backup folder is left beside it
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]
    assert full_report.conditions == tuple(conditions)


def test_report_files_are_what_they_claim(full_report, conditions):
    folder = full_report.folder
    for stem in report.FIGURES:
        assert (folder / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (folder / f"{stem}.svg").read_text()[:2000]
    with Image.open(folder / report.ANIMATION) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == int(np.ceil(max(r.time[-1] for r in conditions.values()) / 0.01)) + 1
    for name in conditions:
        page = (folder / report.replay_file_name(name)).read_text()
        assert page.lstrip().lower().startswith("<!doctype html") or "<html" in page[:500]
        # self-contained: no script or style fetched from elsewhere
        assert not re.search(r"<script[^>]+src=", page)
        assert "meshcat" in page.lower()


def test_work_table_values_equal_the_results(full_report, conditions, model):
    folder = full_report.folder
    rows = _csv_rows(folder / "work.csv")
    assert len(rows) == len(conditions) * len(report.WORK_QUANTITIES)
    keyed = {(row["condition"], row["quantity"]): row for row in rows}
    for name, r in conditions.items():
        work = analysis.work_bookkeeping(r, model)
        expected = {
            "mtc_work": r.summary["mtc_work_J"],
            "ce_work": r.summary["ce_work_J"],
            "se_work": r.summary["se_work_J"],
            "mtc_positive": work.mtc.at_takeoff("positive"),
            "ce_negative": work.ce.at_takeoff("negative"),
        }
        for quantity, values in expected.items():
            row = keyed[name, quantity]
            for m in MUSCLE_NAMES:
                assert float(row[m]) == pytest.approx(values[m], rel=1e-12, abs=1e-12)
            assert float(row["total"]) == pytest.approx(sum(values.values()), rel=1e-12)
        assert float(keyed[name, "mtc_work"]["total"]) == pytest.approx(
            r.summary["total_mtc_work_J"], rel=1e-12
        )
        # the Markdown table shows the same numbers, rounded
        md = (folder / "work.md").read_text()
        line = next(t for t in md.splitlines() if t.startswith(f"| {name} | mtc_work |"))
        cells = [c.strip() for c in line.strip("|").split("|")][2:]
        assert cells == [f"{r.summary['mtc_work_J'][m]:.1f}" for m in MUSCLE_NAMES] + [
            f"{r.summary['total_mtc_work_J']:.1f}"
        ]
    joint = {
        (row["condition"], row["quantity"]): row for row in _csv_rows(folder / "joint_work.csv")
    }
    for name, r in conditions.items():
        values = analysis.work_bookkeeping(r, model).joint.at_takeoff()
        for j in JOINT_NAMES:
            assert float(joint[name, "joint_work"][j]) == pytest.approx(values[j], rel=1e-12)


def test_energy_table_values_equal_the_results(full_report, conditions, model):
    rows = {row["condition"]: row for row in _csv_rows(full_report.folder / "energy.csv")}
    assert list(rows) == list(conditions)
    for name, r in conditions.items():
        e = analysis.energy_bookkeeping(r, model).at_takeoff()
        row = rows[name]
        assert float(row["apex_height_m"]) == pytest.approx(r.summary["apex_height_m"], rel=1e-12)
        assert float(row["efficacy_ratio"]) == pytest.approx(r.summary["efficacy_ratio"], rel=1e-9)
        for key in (
            "rotational_energy_J",
            "relative_motion_energy_J",
            "cm_horizontal_kinetic_energy_J",
            "energy_balance_residual_J",
        ):
            assert float(row[key]) == pytest.approx(e[key], rel=1e-12, abs=1e-15)
    manifest = json.loads((full_report.folder / report.MANIFEST).read_text())
    assert manifest["files"] == sorted(full_report.files)
    for name, r in conditions.items():
        takeoff = manifest["conditions"][name]["takeoff"]
        assert takeoff["efficacy_ratio"] == pytest.approx(r.summary["efficacy_ratio"], rel=1e-9)
        assert takeoff["mtc_work_total_J"] == pytest.approx(r.summary["mtc_work_J"], rel=1e-12)


def test_index_pages_show_every_figure_and_link_only_existing_files(full_report, conditions):
    folder = full_report.folder
    page = (folder / "index.html").read_text()
    md = (folder / "index.md").read_text()
    for stem in report.FIGURES:
        assert f'<img src="{stem}.png"' in page
        assert f"![{stem}]({stem}.png)" in md
    assert f'<img src="{report.ANIMATION}"' in page
    for name in conditions:
        assert report.replay_file_name(name) in page and name in page
    linked = set(re.findall(r'(?:src|href)="([^"#:]+)"', page))
    linked |= set(re.findall(r"\]\(([^)#:]+)\)", md))
    assert linked and all((folder / target).is_file() for target in linked), linked
    # the energies and Table-1 style work appear on the page itself
    r = conditions["run A"]
    assert f"{r.summary['total_mtc_work_J']:.1f}" in page
    assert f"{r.summary['efficacy_ratio']:.4f}" in page


def test_existing_report_is_replaced_and_a_foreign_folder_refused(conditions, tmp_path):
    out = tmp_path / "out"
    first = report.write_report(
        {"a": conditions["run A"]}, out, **dict(CHEAP, formats=("png", "svg"))
    )
    assert (out / "work.svg").is_file()
    second = report.write_report({"a": conditions["run A"]}, out, **CHEAP)
    assert not (out / "work.svg").exists()  # the old report is gone, not merged
    assert sorted(p.name for p in out.iterdir()) == sorted(second.files)
    assert len(first.files) > len(second.files)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not a drake_jump report"):
        report.write_report({"a": conditions["run A"]}, foreign, **CHEAP)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "out"]


def test_a_table_added_to_the_report_is_written_and_shown(conditions, tmp_path, monkeypatch):
    """A table builder added in one place (TABLE_BUILDERS) is written as NAME.md and
    NAME.csv, listed in report.json and Report.files, and shown and linked on the index
    pages; a report without it has none of these."""

    def apexes(analyses):
        columns = (Column("condition"), Column("apex", "m", ".3f"))
        rows = [(name, a.result.summary["apex_height_m"]) for name, a in analyses.items()]
        return Table("apexes", "Apex height per condition.", columns, rows)

    monkeypatch.setattr(report, "TABLE_BUILDERS", (*report.TABLE_BUILDERS, apexes))
    written = report.write_report(conditions, tmp_path / "with", **CHEAP)
    folder = written.folder
    assert {"apexes.md", "apexes.csv"} <= set(written.files)
    assert sorted(written.files) == sorted(p.name for p in folder.iterdir())
    assert json.loads((folder / report.MANIFEST).read_text())["files"] == sorted(written.files)
    rows = _csv_rows(folder / "apexes.csv")
    assert [(row["condition"], float(row["apex (m)"])) for row in rows] == [
        (name, r.summary["apex_height_m"]) for name, r in conditions.items()
    ]
    md, page = (folder / "index.md").read_text(), (folder / "index.html").read_text()
    assert "Apex height per condition." in md and "[apexes.csv](apexes.csv)" in md
    assert '<a href="apexes.csv">' in page
    for name, r in conditions.items():
        line = f"| {name} | {r.summary['apex_height_m']:.3f} |"
        assert line in md and line in (folder / "apexes.md").read_text()
    monkeypatch.undo()
    plain = report.write_report(conditions, tmp_path / "without", **CHEAP)
    assert not [f for f in plain.files if f.startswith("apexes")]
    assert "apexes" not in (plain.folder / "index.md").read_text()


def test_a_failing_report_leaves_nothing_half_written(conditions, tmp_path, monkeypatch):
    out = tmp_path / "out"
    report.write_report({"a": conditions["run A"]}, out, **CHEAP)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    # late, when the figures are written: the old report stays as it was
    monkeypatch.setattr(report, "TABLE_BUILDERS", (*report.TABLE_BUILDERS, broken))
    with pytest.raises(RuntimeError, match="disk full"):
        report.write_report({"b": conditions["ramp 20/s"]}, out, **CHEAP)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # early, in a new folder: no folder at all
    monkeypatch.setattr(report, "work_figure", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        report.write_report({"b": conditions["ramp 20/s"]}, tmp_path / "new", **CHEAP)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# ----------------------------------------------------------------------------- result files


def test_simulate_json_is_re_run_to_the_same_jump(run_a_json, run_a):
    loaded = results.load_result(run_a_json)
    assert loaded.rerun
    assert loaded.apex_difference_m == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(loaded.result.mtc_work, run_a.mtc_work, rtol=0, atol=1e-9)
    assert loaded.result.summary["efficacy_ratio"] == pytest.approx(
        run_a.summary["efficacy_ratio"], rel=1e-9
    )


def test_stored_time_series_are_used_as_they_are(run_a, tmp_path):
    path = results.save_result(run_a, tmp_path / "a.json")
    loaded = results.load_result(path)
    assert not loaded.rerun
    for name in results.TIME_SERIES_FIELDS:
        np.testing.assert_array_equal(getattr(loaded.result, name), getattr(run_a, name))
    assert loaded.result.summary["apex_height_m"] == run_a.summary["apex_height_m"]
    assert loaded.result.initial_state == run_a.initial_state
    assert {"time", "q", "se_force", "mtc_work"} <= set(results.TIME_SERIES_FIELDS)


def test_optimizer_style_records_are_accepted(run_a_json):
    record = json.loads(run_a_json.read_text())
    record.update(evaluations=1234, wall_time_s=5.6)
    # a file without "control" (written before controls were recorded), its switch
    # times as a list
    as_list = {k: v for k, v in record.items() if k != "control"}
    as_list["switch_times_s"] = [record["switch_times_s"][m] for m in MUSCLE_NAMES]
    for variant in (record, as_list):
        loaded = results.result_from_record(variant, where="optimize.json")
        assert loaded.rerun and loaded.stored["evaluations"] == 1234
        assert loaded.apex_difference_m == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("name", ["squat", "countermovement"])
def test_result_files_of_the_earlier_format_re_run_to_the_same_jump(name):
    """Files written before controls carried their family (tests/data, by ``drake-jump
    simulate --json`` and ``drake-jump countermovement simulate --rate 10 --json``): a
    squat jump's ``switch_times_s`` and ``ramp_rate_per_s``, a countermovement control
    without ``family``. Both re-run on their own model to the apex they store."""
    path = ROOT / "tests" / "data" / f"legacy_{name}_result.json"
    record = json.loads(path.read_text())
    assert "family" not in record.get("control", {})
    loaded = results.load_result(path)
    assert loaded.rerun
    assert loaded.apex_difference_m == pytest.approx(0.0, abs=1e-9)
    assert loaded.result.control.to_dict()["family"] == (
        "countermovement" if name == "countermovement" else "switch_time"
    )
    assert (loaded.result.heel_force is not None) == (name == "countermovement")
    for key in ("takeoff_time_s", "total_mtc_work_J", "efficacy_ratio"):
        assert loaded.result.summary[key] == pytest.approx(record[key], rel=1e-9), key


def test_a_countermovement_result_with_time_series_round_trips(tmp_path):
    """One result format for every family: a countermovement jump's file keeps its
    control and heel contact series, and is used as it is."""
    model = drake_jump.load_countermovement_model()
    control = drake_jump.CountermovementControl.create([0.0] * 6, [0.25] * 6, drop_rate=10.0)
    jump = drake_jump.simulate(model, control)
    loaded = results.load_result(results.save_result(jump, tmp_path / "cmj.json"))
    assert not loaded.rerun
    assert loaded.result.control == control
    np.testing.assert_array_equal(loaded.result.heel_force, jump.heel_force)
    np.testing.assert_array_equal(loaded.result.heel_work, jump.heel_work)
    assert loaded.result.summary["apex_height_m"] == jump.summary["apex_height_m"]
    written = report.write_report({"cmj": loaded}, tmp_path / "report", **CHEAP)
    manifest = json.loads((written.folder / report.MANIFEST).read_text())
    assert manifest["conditions"]["cmj"]["control"] == control.to_dict()


def _write(path: Path, data) -> Path:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.mark.parametrize(
    "case, error, message",
    [
        ("missing", InputError, "does not exist"),
        ("truncated", InputError, "not valid JSON"),
        ("not an object", InputError, "not a drake_jump result"),
        ("foreign", InputError, "not a drake_jump result"),
        ("future version", InputError, "incompatible"),
        ("missing key", InputError, "missing 'initial_state'"),
        ("bad parameters", ParameterError, "parameters"),
        ("bad switch times", InputError, "switch"),
        ("bad switch times, no control", InputError, "switch"),
        ("missing control", InputError, "missing 'switch_times_s'"),
        ("unknown control family", InputError, "unknown control family 'twitch'"),
    ],
)
def test_bad_result_files_give_one_line_errors(run_a_json, tmp_path, case, error, message):
    good = json.loads(run_a_json.read_text())
    path = tmp_path / "bad.json"
    if case == "truncated":
        text = run_a_json.read_text()
        _write(path, text[: len(text) // 2])
    elif case == "not an object":
        _write(path, [1, 2, 3])
    elif case == "foreign":
        _write(path, dict(good, provenance={"package": "other"}))
    elif case == "future version":
        _write(path, dict(good, provenance=dict(good["provenance"], version="99.0.0")))
    elif case == "missing key":
        _write(path, {k: v for k, v in good.items() if k != "initial_state"})
    elif case == "bad parameters":
        params = dict(good["parameters"])
        del params["muscles"]
        _write(path, dict(good, parameters=params))
    elif case == "bad switch times":
        _write(path, dict(good, control=dict(good["control"], switch_times_s={"SOL": 0.1})))
    elif case == "bad switch times, no control":
        old = {k: v for k, v in good.items() if k != "control"}
        _write(path, dict(old, switch_times_s={"SOL": 0.1}))
    elif case == "missing control":
        _write(path, {k: v for k, v in good.items() if k not in ("control", "switch_times_s")})
    elif case == "unknown control family":
        _write(path, dict(good, control=dict(good["control"], family="twitch")))
    with pytest.raises(error, match=message) as info:
        results.load_result(path)
    assert isinstance(info.value, DrakeJumpError)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_cli_report_writes_the_folder(run_a_json, tmp_path, capsys):
    out = tmp_path / "cli"
    status = cli_main(
        [
            "report",
            f"reference={run_a_json}",
            str(run_a_json),
            "--out",
            str(out),
            "--formats",
            "png",
            "--figures",
            "stick,work",
            "--no-animation",
            "--no-replay",
            "--title",
            "CLI",
        ]
    )
    assert status == 0
    printed = capsys.readouterr().out
    assert "re-simulated" in printed and str(out / "index.html") in printed
    manifest = json.loads((out / report.MANIFEST).read_text())
    assert list(manifest["conditions"]) == ["reference", "run_a"]
    assert manifest["conditions"]["reference"]["source"]["rerun"] is True
    assert (out / "stick.png").is_file() and not (out / "stick.svg").exists()
    assert not (out / "muscles.png").exists() and not (out / report.ANIMATION).exists()
    assert manifest["figures"] == ["stick", "work"]
    assert 'src="muscles.png"' not in (out / "index.html").read_text()
    assert "<title>CLI</title>" in (out / "index.html").read_text()


@pytest.mark.parametrize(
    "case", ["missing", "truncated", "bad interval", "bad format", "bad figure"]
)
def test_cli_report_bad_input_exits_2_with_one_line(run_a_json, tmp_path, capsys, case):
    out = tmp_path / "never"
    args = [str(run_a_json)]
    extra: list[str] = []
    if case == "missing":
        args = [str(tmp_path / "nope.json")]
    elif case == "truncated":
        args = [str(_write(tmp_path / "cut.json", run_a_json.read_text()[:100]))]
    elif case == "bad interval":
        extra = ["--interval", "-1"]
    elif case == "bad format":
        extra = ["--formats", "bmp"]
    elif case == "bad figure":
        extra = ["--figures", "stick,pie"]
    status = cli_main(["report", *args, "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("drake-jump report: error:")
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".never")]
