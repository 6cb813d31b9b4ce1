"""Outputs against inputs and against what is already there: an output never overwrites
an input (nor a folder holding one), a study never replaces another study's folder, a
missing parent folder is refused by every command, and odd paths (symlink loops, long
names) are one line, exit status 2, with nothing touched or left behind."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

import drake_jump.cli.demo as cli_demo
import drake_jump.cli.export as cli_export
import drake_jump.cli.forceplate as cli_forceplate
import drake_jump.cli.optimize as cli_optimize
import drake_jump.cli.report as cli_report
import drake_jump.cli.scale as cli_scale
import drake_jump.cli.simulate as cli_simulate
import drake_jump.studies.runner as runner
import drake_jump.studies.sweep as sweep_module
import drake_jump.studies.sweep.run as sweep_run
from drake_jump.analysis.report import MANIFEST
from drake_jump.cli import main
from drake_jump.model.resources import model_directory
from drake_jump.studies.format import builtin_study_path
from drake_jump.studies.outcome import ConditionOutcome, StudyOutcome
from drake_jump.util.errors import InputError
from drake_jump.util.files import (
    atomic_write_text,
    build_folder,
    check_distinct,
    check_output_file,
    emit_json,
)

DATA = Path(__file__).parent / "data"


def one_line_exit_2(capsys, argv) -> str:
    """The one line of the error (a sweep's note of its size may come before it)."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("sweep ")]
    assert len(lines) == 1 and err.endswith("\n") and "Traceback" not in err, err
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a symlink's target, a folder."""
    out: dict[str, bytes | str] = {}
    for root, dirs, names in os.walk(folder):
        for name in dirs + names:
            path = Path(root) / name
            rel = str(path.relative_to(folder))
            if path.is_symlink():
                out[rel] = f"-> {os.readlink(path)}"
            elif path.is_dir():
                out[rel] = "folder"
            else:
                out[rel] = path.read_bytes()
    return out


def _work(*args, **kwargs):
    raise AssertionError("the work started before the outputs were checked")


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    """Every command fails loudly if its work starts (run in ``tmp_path``)."""
    monkeypatch.chdir(tmp_path)
    for module, name in (
        (cli_optimize, "jump_model"),
        (cli_simulate, "jump_model"),
        (cli_report, "load_result"),
        (cli_export, "load_result"),
        (cli_export, "to_opensim"),
        (cli_scale, "scale_parameters"),
        (cli_forceplate, "analyse_trial"),
        (cli_forceplate, "simulated_trial"),
        (cli_demo, "sweep"),
        (runner, "_Run"),
        (sweep_run, "_compute"),
    ):
        monkeypatch.setattr(module, name, _work)


@pytest.fixture
def inputs(tmp_path) -> Path:
    """A trial, a result file and a parameter set (with its skeleton beside it)."""
    shutil.copy(DATA / "subject_trial.csv", tmp_path / "T.csv")
    shutil.copy(DATA / "legacy_squat_result.json", tmp_path / "R.json")
    text = (model_directory() / "revised.yaml").read_text()
    skeleton = (model_directory() / "jumper_revised.sdf").read_text()
    (tmp_path / "X.sdf").write_text(skeleton)
    lines = [
        "skeleton: X.sdf" if line.startswith("skeleton:") else line for line in text.split("\n")
    ]
    (tmp_path / "X.yaml").write_text("\n".join(lines))
    return tmp_path


# ----------------------------------------------------------------------------- item 2

SAME_FILE = {
    "forceplate --json": ["forceplate", "T.csv", "--json", "{T.csv}"],
    "forceplate --export": ["forceplate", "R.json", "--export", "{R.json}"],
    "export opensim --jump": ["export", "opensim", "--jump", "R.json", "--out", "{R.json}"],
    "export opensim --model": ["export", "opensim", "--model", "X.yaml", "--out", "{X.yaml}"],
    "export opensim skeleton": ["export", "opensim", "--model", "X.yaml", "--out", "{X.sdf}"],
    "scale --model": ["scale", "--body-mass", "70", "--height", "1.8", "--model", "X.yaml"]
    + ["--out", "{X.yaml}"],
    "scale: the SDF beside --out is --model's skeleton": ["scale", "--body-mass", "70"]
    + ["--height", "1.8", "--model", "X.yaml", "--out", "{X.yml}"],
    "optimize --warm-start": ["optimize", "--control", "free", "--warm-start", "R.json"]
    + ["--no-progress", "--json", "{R.json}"],
    "optimize --warm-start --checkpoint": ["optimize", "--control", "free", "--warm-start"]
    + ["R.json", "--no-progress", "--checkpoint", "{R.json}"],
    "optimize --model": ["optimize", "--model", "X.yaml", "--no-progress", "--json", "{X.yaml}"],
    "simulate --model": ["simulate", "--model", "X.yaml", "--json", "{X.yaml}"],
    "simulate --initial-state": ["simulate", "--initial-state", "X.yaml", "--json", "{X.yaml}"],
}


def _link(tmp_path: Path, how: str, name: str) -> str:
    """``name`` itself, or a new hard link or symlink to it (in another folder)."""
    if how == "same":
        return name
    other = tmp_path / "elsewhere"
    other.mkdir(exist_ok=True)
    link = other / f"{how}-{name}"
    if how == "hardlink":
        os.link(tmp_path / name, link)
    else:
        link.symlink_to(tmp_path / name)
    return str(link)


@pytest.mark.parametrize("how", ["same", "hardlink", "symlink"])
@pytest.mark.parametrize("command", SAME_FILE)
def test_an_output_that_is_an_input_is_refused(command, how, inputs, no_work, capsys):
    argv = []
    for arg in SAME_FILE[command]:
        if arg.startswith("{"):
            name = arg[1:-1]
            if name == "X.yml":  # its SDF beside it is X.sdf, --model's skeleton
                argv.append(arg[1:-1] if how == "same" else _skip(how))
                continue
            arg = _link(inputs, how, name)
        argv.append(arg)
    before = snapshot(inputs)
    err = one_line_exit_2(capsys, argv)
    assert "input" in err or "same file" in err, err
    assert snapshot(inputs) == before


def _skip(how: str) -> str:
    pytest.skip(f"X.yml has no {how} (it does not exist; its SDF beside it is the input)")


def test_folder_outputs_holding_an_input_are_refused(inputs, no_work, capsys):
    # a report folder that holds one of the new report's result files
    report = inputs / "rep"
    report.mkdir()
    (report / MANIFEST).write_text("{}")
    shutil.copy(inputs / "R.json", report / "R.json")
    before = snapshot(inputs)
    err = one_line_exit_2(capsys, ["report", str(report / "R.json"), "--out", str(report)])
    assert "holding the input" in err
    one_line_exit_2(capsys, ["report", "R.json", "--out", "."])  # the current folder
    # a study (and a sweep) whose folder holds its own study file
    study = inputs / "st"
    fake_study_folder(study, "countermovement")  # the folder of the study it holds
    shutil.copy(builtin_study_path("countermovement"), study / "mine.yaml")
    sweep = inputs / "sw"
    sweep.mkdir()
    shutil.copy(sweep_module.builtin_sweep_path("sensitivity"), sweep / "mine.yaml")
    before = snapshot(inputs)
    for folder in (study, sweep):
        err = one_line_exit_2(
            capsys, ["study", str(folder / "mine.yaml"), "--fast", "--out", str(folder)]
        )
        assert "holding the input" in err, err
        err = one_line_exit_2(
            capsys,
            ["study", str(folder / "mine.yaml"), "--fast", "--json", str(folder / "mine.yaml")],
        )
        assert "input" in err, err
    assert snapshot(inputs) == before


def test_outputs_inside_one_another_are_refused(inputs, no_work, capsys):
    (inputs / "s").mkdir()
    err = one_line_exit_2(
        capsys, ["study", "countermovement", "--fast", "--out", "s", "--json", "s/summary.md"]
    )
    assert "inside" in err
    os.link(inputs / "R.json", inputs / "R2.json")
    err = one_line_exit_2(
        capsys, ["optimize", "--no-progress", "--checkpoint", "R.json", "--json", "R2.json"]
    )
    assert "same file" in err
    assert json.loads((inputs / "R.json").read_text())


def test_check_distinct(tmp_path):
    a = tmp_path / "a.json"
    a.write_text("{}")
    check_distinct([("--json", tmp_path / "b.json"), ("--out", tmp_path / "d")], [("A", a)])
    check_distinct([("--json", "-"), ("--json2", None), ("--null", os.devnull)], [("A", "-")])
    with pytest.raises(InputError, match="is the input"):
        check_distinct([("--json", tmp_path / "." / "a.json")], [("A", a)])
    with pytest.raises(InputError, match="holding the input"):
        check_distinct([("--out", tmp_path)], [("A", a)])


# ----------------------------------------------------------------------------- item 3


def fake_study_folder(folder: Path, name: str) -> None:
    folder.mkdir()
    (folder / "study.json").write_text(json.dumps({"study": name}))
    (folder / "summary.md").write_text(f"| the study {name} |\n")


def test_another_studys_folder_is_refused(tmp_path, no_work, capsys):
    fake_study_folder(tmp_path / "D", "strengthening")
    before = snapshot(tmp_path)
    err = one_line_exit_2(capsys, ["study", "countermovement", "--fast", "--out", "D"])
    assert "'strengthening'" in err and "D" in err
    # a marker that names no study is refused too
    (tmp_path / "D" / "study.json").write_text("[1, 2]")
    before = snapshot(tmp_path)
    one_line_exit_2(capsys, ["study", "countermovement", "--fast", "--out", "D"])
    assert snapshot(tmp_path) == before
    # the same study's folder is the one to replace
    shutil.rmtree(tmp_path / "D")
    fake_study_folder(tmp_path / "D", "countermovement")
    with pytest.raises(AssertionError, match="work started"):
        main(["study", "countermovement", "--fast", "--out", "D"])


def test_study_out_dot_inside_its_own_folder(tmp_path, monkeypatch, capsys):
    def run_study(study, out_dir, options=None):
        out = Path(out_dir).resolve()
        with build_folder(out) as tmp:
            (tmp / "study.json").write_text(json.dumps({"study": study.name}))
            (tmp / "summary.md").write_text("| the new summary |\n")
        new = ConditionOutcome("the_new_run", "invalid", error="the test's")
        return StudyOutcome(study, {"the_new_run": new}, out, 0.0)

    monkeypatch.setattr(runner, "run_study", run_study)
    monkeypatch.setattr(runner, "findings", lambda outcome: [])
    folder = tmp_path / "D"
    fake_study_folder(folder, "countermovement")
    monkeypatch.chdir(folder)
    assert main(["study", "countermovement", "--fast", "--no-progress", "--out", "."]) == 0
    assert "| the_new_run | invalid |" in capsys.readouterr().out  # the outcome's summary
    assert (folder / "summary.md").read_text() == "| the new summary |\n"


# ----------------------------------------------------------------------------- item 4


def test_json_on_a_symlink_loop_is_refused(tmp_path, no_work, capsys):
    loop = tmp_path / "loop.json"
    loop.symlink_to("loop.json")
    pair = tmp_path / "a.json"
    pair.symlink_to("b.json")
    (tmp_path / "b.json").symlink_to("a.json")
    for path in (loop, pair):
        err = one_line_exit_2(capsys, ["simulate", "--json", str(path)])
        assert "symlink loop" in err
        with pytest.raises(InputError, match="symlink loop"):
            emit_json({"a": 1}, path)
        err = one_line_exit_2(capsys, ["report", "R.json", "--out", str(path)])
        assert "symlink loop" in err
    assert loop.is_symlink() and os.readlink(loop) == "loop.json"
    assert pair.is_symlink() and os.readlink(pair) == "b.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json", "loop.json"]


# ----------------------------------------------------------------------------- item 5

MISSING_PARENT = {
    "study --out": ["study", "countermovement", "--fast", "--out", "{}"],
    "sweep --out": ["study", "sensitivity", "--fast", "--out", "{}"],
    "report --out": ["report", "R.json", "--out", "{}"],
    "demo --out": ["demo", "efficacy", "--out", "{}"],
    "export opensim --out": ["export", "opensim", "--out", "{}.osim"],
    "export opensim --jump --out": ["export", "opensim", "--jump", "R.json", "--out", "{}.osim"],
    "scale --out": ["scale", "--body-mass", "70", "--height", "1.8", "--out", "{}.yaml"],
    "optimize --json": ["optimize", "--no-progress", "--json", "{}.json"],
    "optimize --checkpoint": ["optimize", "--no-progress", "--checkpoint", "{}.json"],
    "simulate --json": ["simulate", "--json", "{}.json"],
    "forceplate --json": ["forceplate", "T.csv", "--json", "{}.json"],
    "forceplate --export": ["forceplate", "R.json", "--export", "{}.csv"],
    "study --json": ["study", "countermovement", "--fast", "--out", "s", "--json", "{}.json"],
}


@pytest.mark.parametrize("command", MISSING_PARENT)
def test_a_missing_parent_folder_is_refused(command, inputs, no_work, capsys):
    before = snapshot(inputs)
    argv = [a.replace("{}", "nodir/out") for a in MISSING_PARENT[command]]
    err = one_line_exit_2(capsys, argv)
    assert "nodir: folder does not exist" in err, err
    assert snapshot(inputs) == before


def test_the_default_results_folder_is_made(tmp_path, no_work):
    with pytest.raises(AssertionError, match="work started"):
        main(["study", "countermovement", "--fast"])
    assert (tmp_path / "results").is_dir()


# ----------------------------------------------------------------------------- item 13


def wal_database(path: Path) -> None:
    db = sqlite3.connect(path)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("CREATE TABLE t (x)")
    db.commit()
    db.close()


def test_a_foreign_or_corrupt_store_is_left_untouched(tmp_path, no_work, capsys):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    wal_database(foreign / "sweep.sqlite")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "sweep.sqlite").write_bytes(b"not a database " * 100)
    other = tmp_path / "other"  # another sweep's store, in WAL mode
    other.mkdir()
    wal_database(other / "sweep.sqlite")
    db = sqlite3.connect(other / "sweep.sqlite")
    db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT)")
    db.execute("INSERT INTO meta VALUES ('definition_hash', 'another')")
    db.commit()
    db.close()
    before = snapshot(tmp_path)
    plan = SimpleNamespace(definition_hash="ours")
    for folder in (foreign, corrupt, other):
        with pytest.raises(InputError):
            sweep_module.Store.open(folder / "sweep.sqlite", plan, {})
        err = one_line_exit_2(capsys, ["study", "sensitivity", "--fast", "--out", str(folder)])
        assert "sweep.sqlite" in err
    assert snapshot(tmp_path) == before


def test_a_killed_scale_leaves_nothing_the_next_run_keeps(tmp_path, monkeypatch, capsys):
    script = (
        "import os, sys\n"
        "import drake_jump.cli.scale as s\n"
        "from drake_jump.cli import main\n"
        "def killed(*a, **k):\n"
        "    os._exit(9)\n"
        "s.Model = killed\n"
        "main(['scale', '--body-mass', '70', '--height', '1.8', '--out', 'S.yaml'])\n"
    )
    here = str(Path(cli_scale.__file__).parents[2])  # this drake_jump, not another one
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, env=env
    )
    assert done.returncode == 9, done.stderr.decode()
    (left,) = [p.name for p in tmp_path.iterdir()]
    assert left.startswith(".S.yaml.tmp-")
    monkeypatch.chdir(tmp_path)
    assert main(["scale", "--body-mass", "70", "--height", "1.8", "--out", "S.yaml"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["S.sdf", "S.yaml"]


def long_name(n: int, suffix: str = ".json") -> str:
    return "n" * (n - len(suffix)) + suffix


@pytest.mark.parametrize("n", [240, 245, 250, 255])
def test_long_legal_names_are_written(n, tmp_path):
    path = tmp_path / long_name(n)
    check_output_file(path, "--json")
    emit_json({"a": 1}, path)
    atomic_write_text(path, "x")
    folder = tmp_path / long_name(n, "")
    with build_folder(folder) as tmp:
        (tmp / "f").write_text("1")
    with build_folder(folder) as tmp:  # a swap over an old one
        (tmp / "f").write_text("2")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([path.name, folder.name])
    assert (folder / "f").read_text() == "2"


def test_long_names_temporaries_are_found_stale(tmp_path, monkeypatch):
    child = subprocess.Popen(["true"])
    child.wait()
    dead = child.pid
    path = tmp_path / long_name(250)
    real = os.replace
    seen = []

    def replace(a, b):
        seen.append(Path(a).name)
        return real(a, b)

    monkeypatch.setattr(os, "replace", replace)
    atomic_write_text(path, "x")
    monkeypatch.setattr(os, "replace", real)
    stale = tmp_path / seen[0].replace(f".{os.getpid()}.", f".{dead}.")
    stale.write_text("half")
    old = time.time() - 10
    os.utime(stale, (old, old))
    emit_json({"a": 1}, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_long_names_through_the_command_line(inputs, monkeypatch, capsys):
    monkeypatch.chdir(inputs)
    name = long_name(248)
    assert main(["forceplate", "T.csv", "--json", name]) == 0
    assert json.loads((inputs / name).read_text())["body_weight_n"] > 0
    yaml_name = long_name(250, ".yaml")
    assert main(["scale", "--body-mass", "70", "--height", "1.8", "--out", yaml_name]) == 0
    assert (inputs / yaml_name).is_file()
    assert (inputs / yaml_name).with_suffix(".sdf").is_file()
    assert not [p for p in inputs.iterdir() if p.name.startswith(".")]


# ----------------------------------------------------------------------------- item 11

TOO_LONG = {
    "study --out, a 300-byte name": ["study", "countermovement", "--fast", "--out", "n" * 300],
    "sweep --out, a 300-byte name": ["study", "sensitivity", "--fast", "--out", "n" * 300],
    "report --out, a 300-byte name": ["report", "R.json", "--out", "n" * 300],
    "demo --out, a 300-byte name": ["demo", "efficacy", "--out", "n" * 300],
    "simulate --json, a 300-byte name": ["simulate", "--json", "n" * 300],
    "simulate --json, a 5000-byte path": ["simulate", "--json", "a/" * 2500 + "x.json"],
    "study --json, a 5000-byte path": ["study", "countermovement", "--fast", "--json"]
    + ["a/" * 2500 + "x.json"],
    "optimize --checkpoint, a 5000-byte path": ["optimize", "--checkpoint", "a/" * 2500 + "x"],
    "scale --out, a 300-byte name": ["scale", "--body-mass", "70", "--height", "1.8"]
    + ["--out", "n" * 300 + ".yaml"],
}


@pytest.mark.parametrize("command", TOO_LONG)
def test_too_long_names_are_one_line(command, tmp_path, no_work, capsys):
    err = one_line_exit_2(capsys, TOO_LONG[command])
    assert "too long" in err and len(err) < 400, err
    assert list(tmp_path.iterdir()) == []
