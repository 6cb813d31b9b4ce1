"""Dask clusters that fail under a run: real ``dask scheduler`` and ``dask worker``
processes on 127.0.0.1 (free ports), killed with SIGKILL mid-``optimize``, and a
scheduler with no workers under a study and a sweep.

Each failure must be one line within a bounded time, the best result so far written.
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

from .conftest import scheduler_address

BIN = Path(sys.executable).parent
SCRIPT = str(BIN / "drake-jump")
DASK = str(BIN / "dask")
ENDLESS = ["--tolfun-m", "0", "--stall-tol-m", "0", "--max-evaluations", "1000000", "--no-progress"]
"""An optimisation that goes on until it is stopped."""


def _env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "DRAKE_JUMP_FAST"}


def _spawn(cmd: list[str], log) -> subprocess.Popen:
    return subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True
    )


def _kill(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            p.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path):
    """``start(workers)``: a scheduler on a free port of 127.0.0.1 and ``workers``
    single-threaded workers (registered), as (address, scheduler, [workers]); all
    SIGKILLed at the end."""
    procs: list[subprocess.Popen] = []
    log = open(tmp_path / "dask.log", "w")

    def start(workers: int) -> tuple[str, subprocess.Popen, list[subprocess.Popen]]:
        file = tmp_path / "scheduler.json"
        scheduler = _spawn(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(file)],
            log,
        )  # fmt: skip
        procs.append(scheduler)
        address = scheduler_address(file, scheduler, tmp_path / "dask.log", 60)
        started = [
            _spawn(
                [
                    DASK,
                    "worker",
                    "--scheduler-file",
                    str(file),
                    "--host",
                    "127.0.0.1",
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                ],
                log,
            )  # fmt: skip
            for _ in range(workers)
        ]
        procs.extend(started)
        if workers:
            from distributed import Client

            with Client(address, timeout=30, set_as_default=False) as client:
                client.wait_for_workers(workers, timeout=60)
        return address, scheduler, started

    try:
        yield start
    finally:
        _kill(procs)
        log.close()


def _optimize(address: str, tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    ckpt, out = tmp_path / "ck.json", tmp_path / "best.json"
    cmd = [SCRIPT, "optimize", "--scheduler", address, *ENDLESS]
    proc = subprocess.Popen(
        [*cmd, "--checkpoint", str(ckpt), "--json", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    deadline = time.monotonic() + 180
    while True:  # until a generation is finished on the cluster
        assert proc.poll() is None, proc.communicate(timeout=10)[1]
        assert time.monotonic() < deadline, "no generation within 180 s"
        try:
            if ckpt.exists() and read_checkpoint(ckpt).state.generations >= 1:
                return proc, ckpt, out
        except Exception:  # replaced while being read
            pass
        time.sleep(0.02)


def _ended(proc: subprocess.Popen, timeout: float) -> tuple[str, float]:
    """stderr of ``proc`` and the seconds it took to end (killed after ``timeout``)."""
    t0 = time.monotonic()
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    return err, time.monotonic() - t0


@pytest.mark.heavy
@pytest.mark.parametrize("victim", ["scheduler", "worker"])
def test_a_cluster_killed_mid_optimize_is_one_line_and_the_best_so_far(victim, cluster, tmp_path):
    """The scheduler SIGKILLed (the futures cancelled), or the only worker SIGKILLed
    (the tasks wait for a worker for ever): one line within the connect timeout (5 s)
    and a little, the best result so far written, the checkpoint resumable."""
    address, scheduler, workers = cluster(1)
    proc, ckpt, out = _optimize(address, tmp_path)
    try:
        (scheduler if victim == "scheduler" else workers[0]).send_signal(signal.SIGKILL)
        err, took = _ended(proc, 60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    reason = "lost the connection to" if victim == "scheduler" else "has had no workers for 5 s"
    assert f"error: the Dask scheduler {address}" in err or reason in err, err
    assert reason in err and "best result so far written" in err, err
    assert f"--resume --checkpoint {ckpt}" in err
    assert took < 30
    record = json.loads(out.read_text())
    optimization = record["optimization"]
    assert optimization["status"] == "interrupted"
    assert reason in optimization["stop_reason"]["cluster_lost"]
    assert record["evaluations"] >= 1 + 24
    assert read_checkpoint(ckpt).state.generations >= 1


SMALL = {"max_evaluations": 16, "popsize": 8, "seed": 0}
SWEEP = {
    "name": "tiny",
    "optimizer": SMALL,
    "fast": SMALL,
    "sweep": {"tornado": [{"property": "fmax", "muscles": "VAS", "factors": [0.9]}]},
}
STUDY = {
    "name": "one",
    "fast": SMALL,
    "conditions": [{"name": "reference", "control": "optimise"}],
}
"""A study whose one condition is optimised (on the cluster)."""


@pytest.mark.parametrize("kind", ["study", "sweep"])
def test_a_study_or_sweep_on_a_scheduler_without_workers_is_one_line(kind, cluster, tmp_path):
    """No worker ever comes: one line and exit 2 within the connect timeout (5 s), as
    ``optimize`` says it, instead of waiting silently."""
    address, _, _ = cluster(0)
    path = tmp_path / f"{kind}.yaml"
    path.write_text(yaml.safe_dump(SWEEP if kind == "sweep" else STUDY))
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = subprocess.run(
        [SCRIPT, "study", str(path), "--out", str(out), "--scheduler", address,
         "--fast", "--no-progress"],
        capture_output=True, text=True, env=_env(), timeout=90,
    )  # fmt: skip
    took = time.monotonic() - t0
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line]  # a sweep counts first
    assert len(errors) == 1 and errors[0] == proc.stderr.splitlines()[-1], proc.stderr
    assert f"drake-jump study: error: the Dask scheduler {address} has no workers" in errors[0]
    assert took < 30
