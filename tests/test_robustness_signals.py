"""Signals to real ``drake-jump`` processes: Ctrl-C while the command is still importing,
SIGTERM (what ``timeout`` and batch schedulers send) and Ctrl-C pressed twice during an
optimisation, and Ctrl-C during a study after its optimisations.

Every wait is bounded; every process started here is killed in a ``finally`` block.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from drake_jump.ocp.checkpoint import read_checkpoint

from .conftest import wait_for_generations

SCRIPT = str(Path(sys.executable).with_name("drake-jump"))
"""The console script (entry point ``drake_jump.cli:main``)."""
MODULE = [sys.executable, "-m", "drake_jump.cli"]
ENDLESS = ["--tolfun-m", "0", "--stall-tol-m", "0", "--max-evaluations", "1000000", "--no-progress"]
"""An optimisation that goes on until it is stopped."""

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal (a background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(cmd: list[str], **kwargs) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "DRAKE_JUMP_FAST"}
    options = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "env": env, **kwargs}
    return subprocess.Popen(cmd, text=True, preexec_fn=_default_sigint, **options)


def finish(proc: subprocess.Popen, timeout: float = 120) -> tuple[str, str]:
    """The process's output once it has ended (killed after ``timeout`` s)."""
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler of its own for ``signum`` (/proc SigCgt)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(mask.split()[1], 16) >> (signum - 1) & 1)


# ----------------------------------------------------------------------------- the start


@pytest.mark.parametrize(
    ("entry", "command"),
    [
        ([SCRIPT], ["optimize", "--no-progress"]),
        ([SCRIPT], ["simulate"]),
        (MODULE, ["optimize", "--no-progress"]),
    ],
    ids=["script-optimize", "script-simulate", "module-optimize"],
)
def test_ctrl_c_during_the_imports_is_one_line(entry, command):
    """Ctrl-C as soon as ``main`` runs (its handler is in place: SIGTERM is caught, which
    Python alone does not), while pydrake, numba and the model are still being imported
    (seconds): one line and exit 130, no traceback or ImportError."""
    proc = start([*entry, *command])
    try:
        deadline = time.monotonic() + 1.0  # without the handler: 1 s in, still importing
        while not catches(proc.pid, signal.SIGTERM) and time.monotonic() < deadline:
            assert proc.poll() is None
            time.sleep(0.001)
        assert "pydrake" not in Path(f"/proc/{proc.pid}/maps").read_text()  # still importing
        proc.send_signal(signal.SIGINT)
        _, err = finish(proc, 60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err == f"drake-jump {command[0]}: interrupted\n"


# ----------------------------------------------------------------------------- optimize


def test_sigterm_during_optimize_writes_the_best_result(tmp_path):
    """SIGTERM is Ctrl-C: the best result so far written, the checkpoint kept, exit 143."""
    ckpt, out = tmp_path / "ck.json", tmp_path / "best.json"
    proc = start([SCRIPT, "optimize", *ENDLESS, "--checkpoint", str(ckpt), "--json", str(out)])
    try:
        wait_for_generations(proc, ckpt, 2)
        proc.send_signal(signal.SIGTERM)
        _, err = finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    assert (
        err.strip()
        .splitlines()[-1]
        .endswith(
            f"interrupted; best result so far written, resume with --resume --checkpoint {ckpt}"
        )
    )
    record = json.loads(out.read_text())
    assert record["optimization"]["status"] == "interrupted"
    assert record["evaluations"] >= 2 * 24
    assert read_checkpoint(ckpt).state.generations >= 2


@pytest.mark.parametrize("gap_s", [0.05, 0.3], ids=["50ms", "300ms"])
def test_ctrl_c_twice_still_writes_the_best_result(gap_s, tmp_path):
    """A second (and a third) Ctrl-C while the first one's result is being written (the
    optimum re-simulated on the Diagram, the JSON written) waits: the JSON is written."""
    ckpt, out = tmp_path / "ck.json", tmp_path / "best.json"
    proc = start([SCRIPT, "optimize", *ENDLESS, "--checkpoint", str(ckpt), "--json", str(out)])
    try:
        wait_for_generations(proc, ckpt, 1)
        proc.send_signal(signal.SIGINT)
        for _ in range(2):
            time.sleep(gap_s)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        _, err = finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "best result so far written" in err
    assert json.loads(out.read_text())["optimization"]["status"] == "interrupted"


# ----------------------------------------------------------------------------- study

GIVEN = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
STUDY = {
    "name": "small",
    "fast": {"max_evaluations": 16, "popsize": 8},
    "conditions": [
        {"name": "reference", "control": "optimise"},
        {
            "name": "stronger",
            "manipulations": ["strengthen:VAS,RF:1.2"],
            "control": {"reuse": "reference"},
        },
        {"name": "given", "control": {"switch_times": GIVEN}},
    ],
}
"""An optimised condition, one that reuses its control and one given: seconds in fast mode."""


def _building(parent: Path, out: Path) -> bool:
    """Whether the study folder is being written (its temporary beside ``out``)."""
    return any(p != out and (p / "conditions").is_dir() for p in parent.iterdir())


def test_ctrl_c_while_a_study_is_written_keeps_its_conditions(tmp_path):
    """SIGINT after the optimisations, while the folder is written: the finished
    conditions are written, the index says the study was interrupted, exit 130."""
    path, out = tmp_path / "small.yaml", tmp_path / "results" / "small"
    path.write_text(yaml.safe_dump(STUDY))
    out.parent.mkdir()
    proc = start([SCRIPT, "study", str(path), "--out", str(out), "--fast", "--no-progress"])
    try:
        deadline = time.monotonic() + 180
        while not _building(out.parent, out):
            assert proc.poll() is None, proc.communicate(timeout=10)[1]
            assert time.monotonic() < deadline, "the study folder not begun within 180 s"
            time.sleep(0.005)
        proc.send_signal(signal.SIGINT)
        _, err = finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err == f"drake-jump study: interrupted; the finished conditions written to {out}\n"
    names = sorted(p.stem for p in (out / "conditions").glob("*.json"))
    assert names == ["given", "reference", "stronger"]
    assert "The study was interrupted" in (out / "index.md").read_text()
    assert json.loads((out / "study.json").read_text())["interrupted"] is True
    assert [p for p in out.parent.iterdir() if p != out] == []  # no temporary left


def test_a_study_interrupted_between_conditions_writes_those_finished(tmp_path, monkeypatch):
    """Ctrl-C while the second of three conditions is simulated: the first is written,
    the two others are marked interrupted (in-process: the KeyboardInterrupt itself)."""
    from drake_jump.studies import runner
    from drake_jump.studies.format import study_from_dict

    study = study_from_dict(
        {
            "name": "given",
            "conditions": [
                {"name": n, "control": {"switch_times": GIVEN}} for n in ("a", "b", "c")
            ],
        }
    )
    calls = []
    real = runner.simulate

    def simulate(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "simulate", simulate)
    out = tmp_path / "given"
    options = runner.StudyOptions.fast(workers=1, progress=False, command="test")
    try:
        outcome = runner.run_study(study, out, options)
    except KeyboardInterrupt:  # not pytest's own Ctrl-C: it would end the session
        pytest.fail("the interrupted study raised KeyboardInterrupt and wrote nothing")
    assert outcome.interrupted
    assert {n: c.status for n, c in outcome.conditions.items()} == {
        "a": "ok",
        "b": "interrupted",
        "c": "interrupted",
    }
    assert sorted(p.name for p in (out / "conditions").iterdir()) == ["a.json"]
    assert "1 of 3 conditions finished" in (out / "index.md").read_text()
    summary = (out / "summary.md").read_text()
    assert "interrupted" in summary
