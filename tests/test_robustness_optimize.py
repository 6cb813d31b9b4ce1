"""An optimisation that never loses a result or hangs: Ctrl-C inside a compiled jump,
bad Dask endpoints, bad optimiser names, pool workers that outlive a killed parent, and
two runs on one checkpoint.

The runs are real command-line processes where the behaviour is about processes
(signals, children, locks); small socket servers in threads stand in for bad clusters.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from drake_jump.cli.main import main
from drake_jump.ocp.checkpoint import CheckpointError, checkpoint_lock
from drake_jump.ocp.optimizer import NloptSettings, OptimizerSettings
from drake_jump.util.errors import InputError

from .conftest import wait_for_generations

CLI = [sys.executable, "-m", "drake_jump.cli"]
ENDLESS = ["--tolfun-m", "0", "--stall-tol-m", "0", "--max-evaluations", "1000000", "--no-progress"]
"""A run that goes on until it is stopped."""


def _default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal (a background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[str], **kwargs) -> subprocess.Popen:
    options = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, **kwargs}
    return subprocess.Popen([*CLI, *args], text=True, preexec_fn=_default_sigint, **options)


# ----------------------------------------------------------------------------- Ctrl-C


@pytest.mark.parametrize(
    "family", [[], ["--control", "countermovement"]], ids=["switch_time", "countermovement"]
)
def test_ctrl_c_on_the_compiled_engine_writes_the_best_result(family, tmp_path):
    """SIGINT lands in a compiled (numba) jump almost always: it must end as the best
    result so far (exit 130, the JSON written), not as numba's SystemError."""
    ckpt, out = tmp_path / "ck.json", tmp_path / "int.json"
    proc = start(["optimize", *family, *ENDLESS, "--checkpoint", str(ckpt), "--json", str(out)])
    try:
        wait_for_generations(proc, ckpt, 2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "SystemError" not in err, err
    record = json.loads(out.read_text())
    assert record["optimization"]["status"] == "interrupted"
    assert record["evaluations"] >= 2 * 24
    assert "best result so far written" in err


# ----------------------------------------------------------------------------- NLopt


def test_unknown_nlopt_algorithm_is_one_line_before_the_work(capsys):
    t0 = time.monotonic()
    status = main(["optimize", "--optimizer", "nlopt", "--nlopt-algorithm", "LN_BOGUS"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "drake-jump optimize: error:" in err, err
    assert "LN_BOGUS" in err and "LN_BOBYQA" in err
    assert time.monotonic() - t0 < 5
    with pytest.raises(InputError, match="unknown NLopt algorithm 'GN_NOPE'"):
        OptimizerSettings(method="cmaes+nlopt", nlopt=NloptSettings(algorithm="GN_NOPE"))
    for name in ("LN_BOBYQA", "LN_COBYLA", "LN_SBPLX", "GN_ISRES"):
        assert OptimizerSettings(method="nlopt", nlopt=NloptSettings(algorithm=name))


# ----------------------------------------------------------------------------- pool workers


def children(pid: int) -> set[int]:
    """Pids of the live child processes of ``pid`` (Linux /proc)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.add(int(stat.parent.name))
    return out


def alive(pids: set[int]) -> set[int]:
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_a_killed_optimisation(tmp_path):
    ckpt = tmp_path / "ck.json"
    # no pipes: orphaned workers would hold them open
    log = (tmp_path / "err.txt").open("w")
    proc = start(
        ["optimize", "--workers", "2", *ENDLESS, "--checkpoint", str(ckpt)],
        stdout=subprocess.DEVNULL,
        stderr=log,
    )
    try:
        wait_for_generations(proc, ckpt, 1)
        workers = children(proc.pid)
        assert len(workers) >= 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while alive(workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = alive(workers)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    for pid in left:  # do not leave them behind when the test fails
        subprocess.run(["kill", "-9", str(pid)], check=False)
    assert not left, f"pool workers {sorted(left)} outlived their killed parent"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_a_killed_study(tmp_path):
    log = (tmp_path / "err.txt").open("w")
    out = tmp_path / "study"
    proc = start(
        ["study", "strengthening", "--workers", "2", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=log,
    )
    try:
        deadline = time.monotonic() + 120
        while len(children(proc.pid)) < 3:  # two workers and multiprocessing's tracker
            assert proc.poll() is None, (tmp_path / "err.txt").read_text()
            assert time.monotonic() < deadline, "no pool within 120 s"
            time.sleep(0.05)
        time.sleep(2)  # the workers are up (and in their initializer)
        workers = children(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while alive(workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = alive(workers)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    for pid in left:
        subprocess.run(["kill", "-9", str(pid)], check=False)
    assert not left, f"pool workers {sorted(left)} outlived their killed parent"


# ----------------------------------------------------------------------------- checkpoints


def test_a_checkpoint_in_use_is_refused_at_once(tmp_path, capsys):
    ckpt = tmp_path / "ck.json"
    with checkpoint_lock(ckpt):
        t0 = time.monotonic()
        status = main(["optimize", "--no-progress", "--checkpoint", str(ckpt)])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1, err
        assert "in use by another run" in err
        assert time.monotonic() - t0 < 5
        with pytest.raises(CheckpointError, match="in use"):
            with checkpoint_lock(ckpt):
                pass
    with checkpoint_lock(ckpt):  # released, and free again
        pass
    assert not ckpt.exists() and list(tmp_path.iterdir()) == []


def test_checkpoint_and_json_on_one_path_are_refused(tmp_path, capsys):
    same = tmp_path / "x.json"
    status = main(["optimize", "--no-progress", "--checkpoint", str(same), "--json", str(same)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1, err
    assert "the same file" in err
    assert not same.exists()


# ----------------------------------------------------------------------------- Dask


def serve(answer: bytes | None) -> tuple[str, socket.socket]:
    """A listener in a thread that accepts and sends ``answer`` (None: never answers)."""
    server = socket.create_server(("127.0.0.1", 0))
    kept = []

    def loop() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            kept.append(conn)
            if answer is not None:
                conn.sendall(answer)

    threading.Thread(target=loop, daemon=True).start()
    return f"tcp://127.0.0.1:{server.getsockname()[1]}", server


@pytest.mark.parametrize(
    "answer",
    [None, b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello" * 10],
    ids=["silent", "junk"],
)
def test_a_listener_that_is_not_dask_is_one_line_within_the_timeout(answer, capsys):
    address, server = serve(answer)
    try:
        t0 = time.monotonic()
        status = main(["optimize", "--scheduler", address, "--connect-timeout", "2"])
        took = time.monotonic() - t0
    finally:
        server.close()
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1, err
    assert "Dask scheduler" in err and "EiB" not in err
    assert took < 8


@pytest.mark.parametrize("address", ["garbage", "http://127.0.0.1:8786"])
def test_a_malformed_scheduler_address_is_one_line(address):
    proc = subprocess.run(
        [*CLI, "optimize", "--scheduler", address, "--connect-timeout", "2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf", "soon"])
def test_a_bad_connect_timeout_is_one_line(value, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["optimize", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--connect-timeout" in err, err


@pytest.mark.heavy
def test_more_workers_than_candidates_start_and_record_one_process_per_candidate():
    """``--workers 100000`` started as many processes as a population has candidates but
    recorded 100000: the pool is no larger than the population, and says so."""
    from drake_jump.ocp.optimizer import CmaesSettings, optimize
    from drake_jump.ocp.problem import OptimalControlProblem
    from drake_jump.sim.model import load_model

    problem = OptimalControlProblem.create(load_model("revised"))
    settings = OptimizerSettings(seed=0, max_evaluations=3, cmaes=CmaesSettings(popsize=2))
    result = optimize(problem, settings, workers=100_000)
    assert result.backend == "process pool (2 workers)"
    assert result.evaluations == 3  # the start, then one generation of 2
