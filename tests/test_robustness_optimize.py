"""An optimisation that never loses a result or hangs: Ctrl-C inside a compiled jump,
bad Dask endpoints, bad optimiser names, pool workers that outlive a killed parent, and
two runs on one checkpoint.

The runs are real command-line processes where the behaviour is about processes
(signals, children, locks); small socket servers in threads stand in for bad clusters.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_jump.cli.main import main
from drake_jump.ocp.checkpoint import read_checkpoint
from drake_jump.ocp.optimizer import NloptSettings, OptimizerSettings
from drake_jump.util.errors import InputError

CLI = [sys.executable, "-m", "drake_jump.cli"]
ENDLESS = ["--tolfun", "0", "--max-evaluations", "1000000", "--no-progress"]
"""A run that goes on until it is stopped."""


def _default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal (a background job inherits it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(args: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
        **kwargs,
    )


def wait_for_generations(proc: subprocess.Popen, checkpoint: Path, generations: int) -> None:
    """Until the run's checkpoint holds ``generations`` finished generations."""
    deadline = time.monotonic() + 180
    while True:
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "no checkpoint within 180 s"
        if checkpoint.exists():
            try:
                if read_checkpoint(checkpoint).state.generations >= generations:
                    return
            except Exception:  # replaced while being read: try again
                pass
        time.sleep(0.005)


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
