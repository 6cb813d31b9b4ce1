"""Sensitivity sweeps: the format, the store, resuming after SIGKILL, a real Dask cluster
(scheduler and workers as separate processes, one killed mid-sweep), equality with
``drake-jump optimize`` of the same manipulation, and bad input."""

from __future__ import annotations

import fcntl
import io
import itertools
import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

import drake_jump
from drake_jump.cli import main
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.sim.model import manipulated_model
from drake_jump.studies.format import load_study
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.sweep import (
    BUILTIN_SWEEPS,
    COLUMNS,
    LOCK_NAME,
    REFERENCE,
    STORE_NAME,
    Section,
    load_sweep,
    plan,
    read_store,
    sweep_command,
)
from drake_jump.studies.sweep import folder as sweep_folder
from drake_jump.util.errors import InputError
from drake_jump.util.tables import Column, Table

from .conftest import scheduler_address

VENV = Path(sys.executable).parent
CLI = str(VENV / "drake-jump")
DASK = str(VENV / "dask")
SMALL = {"max_evaluations": 16, "popsize": 8, "seed": 0}
TINY = {
    "name": "tiny",
    "model": "revised",
    "optimizer": SMALL,
    "fast": SMALL,
    "sweep": {
        "tornado": [{"property": "fmax", "muscles": ["VAS", "GAS"], "factors": [0.9, 1.1]}],
        "grids": [
            {
                "name": "g",
                "axes": [
                    {"property": "fmax", "muscles": "VAS", "factors": [0.9, 1.0]},
                    {"property": "se_strain", "muscles": "GAS", "factors": [1.0, 1.2]},
                ],
            }
        ],
    },
}
NUMBERS = (
    "apex_m",
    "apex_optimizer_m",
    "fixed_apex_m",
    "total_work_J",
    "efficacy",
    "evaluations",
    *(c for c in COLUMNS if c.startswith("switch_")),
)


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def _env() -> dict:
    env = dict(os.environ)
    env.pop("DRAKE_JUMP_FAST", None)
    return env


def _script(*args: str) -> subprocess.CompletedProcess:
    """The installed ``drake-jump`` script run with ``args`` in a new process."""
    return subprocess.run([CLI, *args], capture_output=True, text=True, env=_env(), timeout=120)


def _count(store: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=1.0)
        try:
            return db.execute("SELECT count(*) FROM points").fetchone()[0]
        finally:
            db.close()
    except sqlite3.Error:
        return 0


def _wait_for_rows(store: Path, n: int, proc: subprocess.Popen, timeout: float) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        count = _count(store)
        if count >= n:
            return count
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended (rc {proc.returncode}) before {n} rows")
        time.sleep(0.05)
    raise AssertionError(f"no {n} rows in {store} within {timeout} s")


def _files(folder: Path) -> dict:
    """Every file's bytes and mtime, but SQLite's -shm and -wal files (which any reader
    of a WAL database may update, or remove when it closes last), and the store's rows
    and meta table."""
    files = {
        p.name: (p.read_bytes(), p.stat().st_mtime_ns)
        for p in folder.iterdir()
        if p.is_file() and not p.name.endswith(("-shm", "-wal"))
    }
    db = sqlite3.connect(f"file:{folder / STORE_NAME}?mode=ro", uri=True)
    try:
        meta = db.execute("SELECT * FROM meta ORDER BY name").fetchall()
        runs = db.execute("SELECT * FROM runs ORDER BY run").fetchall()
    finally:
        db.close()
    return {"files": files, "rows": read_store(folder / STORE_NAME), "meta": meta, "runs": runs}


def _by_id(rows):
    return {r["id"]: r for r in rows}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny sweep run in this process (the numbers every other run must give)."""
    folder = tmp_path_factory.mktemp("sweep")
    path = _write(folder / "tiny.yaml", TINY)
    out = folder / "inprocess"
    outcome = sweep_command(path, out, workers=1, fast=False, progress=False, stream=io.StringIO())
    return path, out, outcome


# ---------------------------------------------------------------- format, store, tables


@pytest.mark.heavy
def test_points_keys_and_store(tiny):
    path, out, outcome = tiny
    sweep = load_sweep(path)
    points = sweep.points()
    # reference + 2 muscles x 2 factors + 2 x 2 grid
    assert len(points) == 9 == len(outcome.rows)
    the_plan = plan(sweep, sweep.optimizer_settings())
    keys = the_plan.keys
    # factor 1 is the reference; a grid point that is a tornado point shares its key
    assert keys["grid/g/VAS fmax=1,GAS se_strain=1"] == keys[REFERENCE]
    assert keys["grid/g/VAS fmax=0.9,GAS se_strain=1"] == keys["tornado/VAS fmax/0.9"]
    assert len(the_plan.tasks) == 7
    rows = read_store(out / STORE_NAME)
    assert {r["id"] for r in rows} == {p.id for p in points}
    assert all(r["status"] == "ok" for r in rows)
    by = _by_id(rows)
    ref = by[REFERENCE]
    assert ref["fixed_apex_m"] == ref["apex_m"]
    for p in points:
        r = by[p.id]
        assert r["key"] == keys[p.id]
        assert json.loads(r["provenance"])["manipulations"] == list(p.manipulations)
        assert r["evaluations"] == 1 + 8  # the start, then one generation of 8 (budget 16)
        assert r["apex_m"] > 1.0 and 0.5 < r["efficacy"] < 1.0
    # the stronger VAS jumps higher re-optimised than with the reference's control
    vas = by["tornado/VAS fmax/1.1"]
    assert vas["apex_m"] >= vas["fixed_apex_m"]
    for f in (
        "index.md",
        "index.html",
        "points.csv",
        "tornado.md",
        "tornado.csv",
        "tornado.png",
        "switch_times.png",
        "grid_g.md",
        "grid_g.csv",
        "grid_g.png",
        "sweep.json",
    ):
        assert (out / f).is_file(), f
    assert "VAS fmax" in (out / "tornado.md").read_text()
    # a second run computes nothing and changes no row
    again = sweep_command(path, out, workers=1, fast=False, progress=False, stream=io.StringIO())
    assert again.computed == 0
    assert read_store(out / STORE_NAME) == rows


FIXED_APEX_TOL = 1e-9
"""m: a point's fixed apex against drake_jump.simulate of its model with the reference's
switch times. The sweep simulates that jump the same way (drake_jump.simulate, on the
Diagram) in this process, and the two agreed to the last bit at every point of the tiny
sweep; a nanometre leaves room only for a different order of floating-point sums. The
compiled engine differs from the Diagram by about 0.01 mm, and a point's own optimum
moves the apex by 2.6-17 mm at the tiny sweep's points, both far outside it."""
FIXED_REL_TOL = 1e-9
"""The fixed work and efficacy against the same simulation: as FIXED_APEX_TOL."""


@pytest.mark.heavy
def test_fixed_numbers_are_the_points_model_under_the_references_control(tiny):
    """Each point's "fixed" numbers (the reference's control on the point's model) are
    those of drake_jump.simulate of the point's manipulated model with the reference
    row's switch times, not of the point's own optimum."""
    path, out, _ = tiny
    sweep = load_sweep(path)
    by = _by_id(read_store(out / STORE_NAME))
    reference_times = [by[REFERENCE][f"switch_{m}_s"] for m in MUSCLE_NAMES]
    own_optimum_differs = []
    for pid, row in by.items():
        assert row["status"] == "ok", (pid, row["error"])
        manipulations = json.loads(row["manipulations"])
        model = manipulated_model(apply_manipulations(sweep.parameters, manipulations))
        fixed = drake_jump.simulate(model, switch_times=reference_times).summary
        assert row["fixed_apex_m"] == pytest.approx(
            fixed["apex_height_m"], rel=0, abs=FIXED_APEX_TOL
        ), pid
        assert row["fixed_total_work_J"] == pytest.approx(
            fixed["total_mtc_work_J"], rel=FIXED_REL_TOL
        ), pid
        assert row["fixed_efficacy"] == pytest.approx(fixed["efficacy_ratio"], rel=FIXED_REL_TOL), (
            pid
        )
        times = [row[f"switch_{m}_s"] for m in MUSCLE_NAMES]
        if times != reference_times:
            own_optimum_differs.append(pid)
            # the re-optimised jump is another jump than the fixed one
            assert abs(row["apex_m"] - row["fixed_apex_m"]) > 1e3 * FIXED_APEX_TOL, pid
    # the check can tell the two controls apart only where a point's optimum is not the
    # reference's (with 16 evaluations some points keep the reference's best candidate;
    # in the recorded run 5 of 8 did not, among them tornado/VAS fmax/1.1 at +17 mm)
    assert own_optimum_differs, "every point kept the reference's control: nothing checked"


def test_builtin_sweeps_load():
    sensitivity = load_sweep("sensitivity")
    assert len(sensitivity.points()) == 1 + 6 * 3 * 4
    grid = load_sweep("vas-gas-fmax")
    assert len(grid.points()) == 1 + 81
    assert BUILTIN_SWEEPS == ("sensitivity", "vas-gas-fmax")
    with pytest.raises(InputError, match="sweep"):
        load_study(Path(__file__).parents[1] / "sdf" / "study_sensitivity.yaml")


# ---------------------------------------------------------------- bad input

BAD = [
    (
        {"tornado": [{"property": "stiffness", "muscles": "VAS", "factors": [1.1]}]},
        "unknown property 'stiffness'",
    ),
    (
        {"tornado": [{"property": "fmax", "muscles": "QUAD", "factors": [1.1]}]},
        "unknown muscle 'QUAD'",
    ),
    ({"grids": [{"name": "g", "axes": []}]}, "empty grid"),
    (
        {
            "grids": [
                {
                    "name": "g",
                    "axes": [
                        {"property": "fmax", "muscles": "VAS", "factors": []},
                        {"property": "fmax", "muscles": "GAS", "factors": [1]},
                    ],
                }
            ]
        },
        "empty grid",
    ),
    (
        {"tornado": [{"property": "fmax", "muscles": "VAS", "factors": [0.0, 1.1]}]},
        "a factor must be > 0",
    ),
    (
        {"tornado": [{"property": "lce_opt", "muscles": "VAS", "factors": [-0.5]}]},
        "a factor must be > 0",
    ),
    (
        {"tornado": [{"property": "hatze_rate", "muscles": "VAS", "factors": [1.1]}]},
        "property of the whole model",
    ),
]


def _study_here(arguments: list[str], capsys, monkeypatch) -> tuple[int, str]:
    """``drake-jump study ARGUMENTS`` in this process (the command line's entry point, as
    the ``drake-jump`` script calls it, without a new interpreter's start-up): its exit
    status and standard error."""
    monkeypatch.delenv("DRAKE_JUMP_FAST", raising=False)
    capsys.readouterr()
    status = main(["study", *arguments])
    return status, capsys.readouterr().err


@pytest.mark.parametrize("section,message", BAD)
def test_bad_sweep_is_one_line_and_exit_2(tmp_path, section, message, capsys, monkeypatch):
    path = _write(tmp_path / "bad.yaml", {**TINY, "sweep": section})
    out = tmp_path / "out"
    status, err = _study_here([str(path), "--out", str(out), "--no-progress"], capsys, monkeypatch)
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert not out.exists()


def test_a_bad_sweep_from_the_drake_jump_script_is_one_line_and_exit_2(tmp_path):
    """The first of the bad sweeps above through the installed script, in a new process
    (nothing else on its standard error: no warning, no traceback)."""
    section, message = BAD[0]
    path = _write(tmp_path / "bad.yaml", {**TINY, "sweep": section})
    out = tmp_path / "out"
    proc = _script("study", str(path), "--out", str(out), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    "change",
    [
        {
            "sweep": {
                **TINY["sweep"],
                "tornado": [{"property": "fmax", "muscles": ["VAS"], "factors": [0.9, 1.1]}],
            }
        },
        {"optimizer": {**SMALL, "seed": 1}, "fast": {**SMALL, "seed": 1}},
    ],
)
def test_store_of_another_definition_is_refused(tiny, tmp_path, change, capsys, monkeypatch):
    _, out, _ = tiny
    before = _files(out)
    path = _write(tmp_path / "other.yaml", {**TINY, **change})
    status, err = _study_here([str(path), "--out", str(out), "--no-progress"], capsys, monkeypatch)
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "different sweep definition" in lines[0], err
    after = _files(out)
    assert after == before


def test_a_second_run_on_the_same_folder_is_refused_while_one_computes(tiny):
    _, out, _ = tiny
    before = _files(out)
    with open(out / LOCK_NAME, "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        proc = _script("study", str(out.parent / "tiny.yaml"), "--out", str(out), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "another run is computing this sweep" in lines[0], proc.stderr
    assert _files(out) == before


# ---------------------------------------------------------------- killed and resumed


@pytest.mark.heavy
def test_sigkilled_sweep_resumes_without_losing_or_repeating_a_point(
    tiny, tmp_path, capsys, monkeypatch
):
    """A sweep SIGKILLed in its process mid-way, then resumed (by the command line's
    entry point in the test's process)."""
    path, _, reference = tiny
    out = tmp_path / "killed"
    store = out / STORE_NAME
    cmd = [CLI, "study", str(path), "--out", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_rows(store, 3, proc, timeout=90)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    first = read_store(store)
    total = len(reference.rows)
    assert 3 <= len(first) < total  # killed mid-sweep
    assert {r["run"] for r in first} == {1}
    status, err = _study_here(cmd[2:], capsys, monkeypatch)
    assert status == 0, err
    rows = read_store(store)
    assert len(rows) == total == len({r["id"] for r in rows})
    by = _by_id(rows)
    for r in first:  # the rows of the killed run stay as they were
        assert by[r["id"]] == r
    assert sum(r["run"] == 2 for r in rows) == total - len(first)
    db = sqlite3.connect(store)
    runs = db.execute("SELECT run, missing, computed, wall_time_s FROM runs ORDER BY run")
    runs = runs.fetchall()
    db.close()
    assert runs[0][:3] == (1, total, len(first)) and runs[0][3] is None  # the killed run
    assert runs[1][:3] == (2, total - len(first), total - len(first)) and runs[1][3] > 0
    expected = _by_id(reference.rows)
    for pid, r in by.items():
        for c in NUMBERS:
            assert r[c] == expected[pid][c], (pid, c)


# ---------------------------------------------------------------- a real Dask cluster


def _start(cmd, log):
    return subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True
    )


@pytest.mark.heavy
def test_real_dask_cluster_survives_a_sigkilled_worker(tiny, tmp_path):
    path, _, reference = tiny
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(
            _start(
                [
                    DASK,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(scheduler_file),
                ],
                log,
            )
        )
        address = scheduler_address(scheduler_file, procs[0], tmp_path / "dask.log", 30)
        workers = [
            _start(
                [
                    DASK,
                    "worker",
                    "--scheduler-file",
                    str(scheduler_file),
                    "--host",
                    "127.0.0.1",
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                ],
                log,
            )
            for _ in range(2)
        ]
        procs += workers
        from distributed import Client

        with Client(address, timeout=20) as client:
            client.wait_for_workers(2, timeout=40)
        out = tmp_path / "cluster"
        proc = subprocess.Popen(
            [CLI, "study", str(path), "--out", str(out), "--scheduler", address, "--no-progress"],
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(proc)
        _wait_for_rows(out / STORE_NAME, 1, proc, timeout=60)
        time.sleep(0.5)  # the other points are handed out to both workers
        workers[0].send_signal(signal.SIGKILL)
        workers[0].wait(timeout=10)
        assert _count(out / STORE_NAME) < len(reference.rows)  # killed mid-sweep
        _, err = proc.communicate(timeout=90)
        assert proc.returncode == 0, err
        rows = read_store(out / STORE_NAME)
        assert len(rows) == len(reference.rows) == len({r["id"] for r in rows})
        survivor = f":{workers[1].pid}"
        assert any(r["worker"].endswith(survivor) for r in rows)
        expected = _by_id(reference.rows)
        for r in rows:
            for c in NUMBERS:
                assert r[c] == expected[r["id"]][c], (r["id"], c)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
                p.wait(timeout=10)
        log.close()


# ---------------------------------------------------------------- one point alone


def test_a_point_equals_the_same_manipulation_optimised_alone(tiny, tmp_path, monkeypatch):
    """A point's numbers are those of ``drake-jump optimize`` with its manipulation (the
    command line's entry point in the test's process)."""
    _, out, _ = tiny
    row = _by_id(read_store(out / STORE_NAME))["tornado/VAS fmax/1.1"]
    assert json.loads(row["manipulations"]) == ["strengthen:VAS:1.1"]
    result = tmp_path / "alone.json"
    monkeypatch.delenv("DRAKE_JUMP_FAST", raising=False)
    arguments = ["--manipulation", "strengthen:VAS:1.1", "--seed", "0"]
    arguments += ["--max-evaluations", "16", "--popsize", "8", "--workers", "1"]
    assert main(["optimize", *arguments, "--no-progress", "--json", str(result)]) == 0
    alone = json.loads(result.read_text())
    assert alone["apex_height_m"] == row["apex_m"]
    assert alone["evaluations"] == row["evaluations"]
    assert alone["efficacy_ratio"] == row["efficacy"]
    assert alone["total_mtc_work_J"] == row["total_work_J"]
    times = alone["switch_times_s"]
    times = (
        [times[m] for m in ("SOL", "GAS", "VAS", "RF", "GLU", "HAM")]
        if isinstance(times, dict)
        else times
    )
    assert times == [row[f"switch_{m}_s"] for m in ("SOL", "GAS", "VAS", "RF", "GLU", "HAM")]


@pytest.mark.heavy
def test_a_grid_of_three_properties_writes_its_slices(tmp_path):
    one = {"max_evaluations": 8, "popsize": 8, "seed": 0}
    axes = [
        {"property": "fmax", "muscles": "VAS", "factors": [0.9, 1.1]},
        {"property": "hatze_rate", "factors": [1.0, 1.2]},
        {"property": "mass", "segments": "hat", "factors": [0.95, 1.05]},
    ]
    data = {"optimizer": one, "fast": one, "sweep": {"grids": [{"name": "three", "axes": axes}]}}
    path = _write(tmp_path / "three.yaml", data)
    outcome = sweep_command(
        path, tmp_path / "out", workers=1, fast=False, progress=False, stream=io.StringIO()
    )
    assert len(outcome.rows) == 1 + 8
    assert all(r["status"] == "ok" for r in outcome.rows)
    manipulations = json.loads(
        _by_id(outcome.rows)["grid/three/VAS fmax=1.1,hatze_rate=1.2,hat mass=0.95"][
            "manipulations"
        ]
    )
    assert manipulations == [
        "strengthen:VAS:1.1",
        "scale:activation.rate_constant=1.2",
        "scale:segments.hat.mass=0.95",
    ]
    table = (tmp_path / "out" / "grid_three.md").read_text()
    # one row per point, with its factor of each of the three axes
    header = "| VAS fmax | hatze_rate | hat mass | re-optimised (mm) | reference's control (mm) |"
    assert header in table.splitlines()
    lines = table.splitlines()
    for combo in itertools.product(("0.9", "1.1"), ("1", "1.2"), ("0.95", "1.05")):
        start = "| " + " | ".join(combo) + " | "
        assert sum(line.startswith(start) for line in lines) == 1, (combo, table)
    assert (tmp_path / "out" / "grid_three.png").is_file()


# ---------------------------------------------------------------- the folder's tables


def test_a_table_of_the_sweep_folder_is_written_and_shown_on_its_index(tiny, tmp_path, monkeypatch):
    """The sweep folder's tables come from one tuple (``folder.SECTIONS``): a table added
    there is written as NAME.md and NAME.csv and shown on the index page, whose list of
    files is every file the folder writer made and nothing else."""
    _, _, outcome = tiny

    def kinds(outcome):
        counts = Counter(r["kind"] for r in outcome.rows)
        columns = (Column("kind"), Column("points"))
        return [Section(Table("kinds", "Points of each kind.", columns, sorted(counts.items())))]

    monkeypatch.setattr(sweep_folder, "SECTIONS", (*sweep_folder.SECTIONS, kinds))
    folder = tmp_path / "folder"
    folder.mkdir()
    sweep_folder.write_sweep_folder(replace(outcome, out_dir=folder), StudyOptions.fast())
    # reference + 2 muscles x 2 factors + 2 x 2 grid
    assert (folder / "kinds.csv").read_text() == "kind,points\ngrid,4\nreference,1\ntornado,4\n"
    assert "| tornado | 4 |" in (folder / "kinds.md").read_text()
    index = (folder / "index.md").read_text()
    assert "Points of each kind.\n\n| kind | points |" in index and "| grid | 4 |" in index
    assert "<td>reference</td>" in (folder / "index.html").read_text()
    listed = re.findall(r"^- `([^`]+)`$", index, flags=re.M)
    assert "kinds.md" in listed and "kinds.csv" in listed
    assert set(listed) | {"index.md", "index.html"} == {p.name for p in folder.iterdir()}
    assert len(listed) == len(set(listed))
