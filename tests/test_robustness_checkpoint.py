"""Hostile checkpoints: reading a checkpoint runs none of its content (drake_jump.ocp.checkpoint).

Each crafted payload is first shown to be live (an ordinary unpickler creates the marker
file), then handed to the checkpoint reader and to ``drake-jump optimize --checkpoint F
--resume``: the marker is never created, the reader raises one CheckpointError line
naming what the file asked for, the CLI exits 2 with one line, the file is unchanged. A
real checkpoint still resumes to the uninterrupted result, a run whose state the reader
would refuse fails at its first save, and a FIFO or ``/dev/null`` as the checkpoint is
named for what it is.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import drake_jump.ocp.checkpoint as ckpt
from drake_jump.cli import main
from drake_jump.ocp.checkpoint import CheckpointError, read_checkpoint
from drake_jump.ocp.optimizer import CmaesSettings, OptimizerSettings, optimize
from drake_jump.ocp.problem import OptimalControlProblem

SMALL = OptimizerSettings(seed=3, max_evaluations=40, cmaes=CmaesSettings(popsize=8))
"""Five generations of eight."""
READER = "not a readable drake_jump optimisation checkpoint"
START_AGAIN = "start the run again without --resume"


# ----------------------------------------------------------------------------- an assembler
#
# Payloads are written opcode by opcode (protocol 4, so that a dotted name such as
# ``os.system`` is looked up inside a module that imports ``os``).


class G:
    """A global reference (GLOBAL opcode)."""

    def __init__(self, module: str, name: str) -> None:
        self.module, self.name = module, name

    def ops(self) -> bytes:
        return b"c" + f"{self.module}\n{self.name}\n".encode()


class Call:
    """``module.name(*args)`` (REDUCE)."""

    def __init__(self, module: str, name: str, *args) -> None:
        self.func, self.args = G(module, name), args

    def ops(self) -> bytes:
        return self.func.ops() + b"(" + b"".join(op(a) for a in self.args) + b"tR"


class New:
    """An object of ``module.name`` made without arguments and given ``state`` (NEWOBJ, BUILD)."""

    def __init__(self, module: str, name: str, state: dict) -> None:
        self.cls, self.state = G(module, name), state

    def ops(self) -> bytes:
        return self.cls.ops() + b")\x81" + op(self.state) + b"b"


class Raw:
    def __init__(self, ops: bytes) -> None:
        self.raw = ops

    def ops(self) -> bytes:
        return self.raw


def op(value) -> bytes:
    """The opcodes that push ``value``."""
    if isinstance(value, (G, Call, New, Raw)):
        return value.ops()
    if value is None:
        return b"N"
    if value is True or value is False:
        return b"\x88" if value else b"\x89"
    if isinstance(value, int):
        return b"J" + struct.pack("<i", value)
    if isinstance(value, float):
        return b"G" + struct.pack(">d", value)
    if isinstance(value, str):
        text = value.encode()
        return b"X" + struct.pack("<I", len(text)) + text
    if isinstance(value, bytes):
        return b"B" + struct.pack("<I", len(value)) + value
    if isinstance(value, list):
        return b"(" + b"".join(op(v) for v in value) + b"l"
    if isinstance(value, dict):
        return b"(" + b"".join(op(k) + op(v) for k, v in value.items()) + b"d"
    raise TypeError(value)


def payload(value) -> bytes:
    return b"\x80\x04" + op(value) + b"."


class Reduce:
    """An object whose ``__reduce__`` is ``(func, args)``: what pickle.dumps makes of it."""

    def __init__(self, func, args) -> None:
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


# ----------------------------------------------------------------------------- the payloads


def write_code(marker: Path) -> str:
    return f"open({str(marker)!r}, 'w').close()"


def evil_npy(marker: Path) -> Path:
    """An .npy file of one Python object whose unpickling runs ``touch marker``."""
    path = marker.parent / "inner.npy"
    array = np.empty(1, dtype=object)
    array[0] = Reduce(os.system, (f"touch {marker}",))
    np.save(path, array, allow_pickle=True)
    return path


def formatted(marker: Path) -> bytes:
    """A checkpoint's own header around a payload (made by pickle.dumps of a mapping)."""
    from numpy.testing._private.utils import runstring

    data = {
        "format": ckpt.CHECKPOINT_FORMAT,
        "version": ckpt.CHECKPOINT_VERSION,
        "fingerprint": "0" * 64,
        "problem": {},
        "settings": {},
        "state": Reduce(runstring, (write_code(marker), {})),
    }
    return pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)


PAYLOADS = {
    # the issue's: exec of a string, then "not a drake_jump optimisation checkpoint"
    "numpy.testing runstring": (
        lambda m: payload(Call("numpy.testing._private.utils", "runstring", write_code(m), {})),
        "numpy.testing._private.utils.runstring",
    ),
    "builtins.eval": (
        lambda m: payload(Call("builtins", "eval", write_code(m))),
        "builtins.eval",
    ),
    "builtins.eval found in a numpy module": (
        lambda m: payload(Call("numpy._core.numeric", "builtins.eval", write_code(m))),
        "numpy._core.numeric.builtins.eval",
    ),
    "os.system found in numpy.f2py": (
        lambda m: payload(Call("numpy.f2py", "os.system", f"touch {m}")),
        "numpy.f2py.os.system",
    ),
    "subprocess found in numpy.f2py": (
        lambda m: payload(Call("numpy.f2py", "subprocess.getoutput", f"touch {m}")),
        "numpy.f2py.subprocess.getoutput",
    ),
    "os.system found in a cma module": (
        lambda m: payload(Call("cma.utilities.utils", "os.system", f"touch {m}")),
        "cma.utilities.utils.os.system",
    ),
    "a cma function that calls os.system": (
        # ShowInFolder.open_path runs os.system('open ' + self.path)
        lambda m: payload(
            Call(
                "cma.utilities.utils",
                "ShowInFolder.open_path",
                New("cma.utilities.utils", "ShowInFolder", {"path": f"/nonexistent; touch {m}"}),
            )
        ),
        "cma.utilities.utils.ShowInFolder.open_path",
    ),
    "numpy.load of a pickled .npy": (
        lambda m: payload(Call("numpy", "load", str(evil_npy(m)), None, True)),
        "numpy.load",
    ),
    "copyreg._reconstructor calls a class's __init__": (
        # _reconstructor(cls, base, state) runs base.__init__(obj, state): Popen(["touch", m])
        lambda m: payload(
            Call(
                "numpy._core._internal",
                "re.copyreg._reconstructor",
                G("numpy.f2py", "subprocess.Popen"),
                G("numpy.f2py", "subprocess.Popen"),
                ["touch", str(m)],
            )
        ),
        "numpy._core._internal.re.copyreg._reconstructor",
    ),
    "copyreg._reconstructor": (
        lambda m: payload(
            Call(
                "copyreg",
                "_reconstructor",
                G("subprocess", "Popen"),
                G("subprocess", "Popen"),
                ["touch", str(m)],
            )
        ),
        "copyreg._reconstructor",
    ),
    "pickle.loads found in numpy, of an ordinary pickle": (
        lambda m: payload(
            Call(
                "numpy.lib._npyio_impl",
                "pickle.loads",
                pickle.dumps(Reduce(os.system, (f"touch {m}",))),
            )
        ),
        "numpy.lib._npyio_impl.pickle.loads",
    ),
    "INST opcode calls a class": (
        lambda m: b"\x80\x04(" + op(["touch", str(m)]) + b"inumpy.f2py\nsubprocess.Popen\n.",
        "pickle opcode b'i'",  # refused before its global is looked up
    ),
    "__reduce__ inside a checkpoint's own header": (
        formatted,
        "numpy.testing._private.utils.runstring",
    ),
}


def make(name: str, tmp_path: Path) -> tuple[bytes, Path, str]:
    """(payload, its marker file, the global the reader must name)."""
    build, named = PAYLOADS[name]
    marker = tmp_path / "marker"
    return build(marker), marker, named


def marker_appears(marker: Path, wait_s: float) -> bool:
    """Whether ``marker`` exists within ``wait_s`` (a started process may take a moment)."""
    deadline = time.monotonic() + wait_s
    while not marker.exists():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.mark.parametrize("name", PAYLOADS)
def test_payload_is_live(name, tmp_path):
    """An ordinary unpickler runs each payload: the marker appears."""
    data, marker, _ = make(name, tmp_path)
    with contextlib.suppress(Exception):
        pickle.loads(data)
    assert marker_appears(marker, 10.0)


@pytest.mark.parametrize("name", PAYLOADS)
def test_reader_runs_no_payload(name, tmp_path):
    data, marker, named = make(name, tmp_path)
    path = tmp_path / "run.ckpt"
    path.write_bytes(data)
    with pytest.raises(CheckpointError) as caught:
        read_checkpoint(path)
    assert not marker_appears(marker, 0.3), "the payload ran"
    message = str(caught.value)
    assert len(message.splitlines()) == 1
    assert message.startswith(f"{path}: {READER} (it asks for {named}, ")
    assert message.endswith(START_AGAIN + " (with another --checkpoint file)")
    assert path.read_bytes() == data


@pytest.mark.parametrize("name", PAYLOADS)
def test_cli_resume_runs_no_payload(name, tmp_path, capsys):
    data, marker, named = make(name, tmp_path)
    path, out = tmp_path / "run.ckpt", tmp_path / "result.json"
    path.write_bytes(data)
    args = ["optimize", "--no-progress", "--checkpoint", str(path), "--resume"]
    status = main([*args, "--json", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert not marker_appears(marker, 0.3), "the payload ran"
    assert status == 2
    assert len(lines) == 1 and lines[0].startswith("drake-jump optimize: error:")
    assert f"{READER} (it asks for {named}, " in lines[0] and START_AGAIN in lines[0]
    assert path.read_bytes() == data and not out.exists()


@pytest.mark.heavy
def test_drake_jump_command_runs_no_payload(tmp_path):
    """The issue's case through the installed command's module, in a process of its own."""
    data, marker, named = make("numpy.testing runstring", tmp_path)
    path = tmp_path / "run.ckpt"
    path.write_bytes(data)
    cmd = [sys.executable, "-m", "drake_jump.cli", "optimize", "--no-progress"]
    done = subprocess.run(
        [*cmd, "--checkpoint", str(path), "--resume"], capture_output=True, text=True, timeout=300
    )
    assert not marker.exists(), "the payload ran"
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"it asks for {named}" in lines[0] and done.stdout == ""


@pytest.mark.parametrize(
    "value, asked",
    [
        # a class the reader may make, but never call (pycma's __init__ evaluates options)
        (
            Call("cma.evolution_strategy", "CMAEvolutionStrategy", [0.5, 0.5], 0.3),
            "a call of cma.evolution_strategy.CMAEvolutionStrategy",
        ),
        # a function pycma's options hold: a reference, never called
        (Call("cma.evolution_strategy", "_pass"), "a call of cma.evolution_strategy._pass"),
        (Call("numpy", "dtype", G("numpy", "ndarray")), "a call of numpy.dtype with other"),
        (
            New("cma.evolution_strategy", "CMAEvolutionStrategy", {1: 2}),
            "a state of cma.evolution_strategy.CMAEvolutionStrategy other than attributes",
        ),
        (Raw(G("numpy", "ndarray").ops() + b")\x81"), "an object of numpy.ndarray"),
    ],
)
def test_allowed_names_are_not_called(value, asked, tmp_path):
    """Names on the allow-list are no way around it: only numpy's reconstructors are
    called, with their usual arguments; the listed classes are made without a call."""
    path = tmp_path / "run.ckpt"
    path.write_bytes(payload(value))
    with pytest.raises(CheckpointError, match=f"it asks for {asked}"):
        read_checkpoint(path)


# ----------------------------------------------------------------------------- real checkpoints


@pytest.fixture(scope="module")
def problem(model) -> OptimalControlProblem:
    return OptimalControlProblem.create(model)


@pytest.mark.heavy
def test_real_checkpoint_resumes_to_the_uninterrupted_result(problem, tmp_path):
    """A checkpoint as every version writes it (the writer is pickle.dumps of the same
    mapping) is read by the restricted reader and resumes to the uninterrupted run."""
    whole = optimize(problem, SMALL)
    path = tmp_path / "run.ckpt"

    def interrupt(entry):
        if entry["generation"] == 2:
            raise KeyboardInterrupt

    cut = optimize(problem, SMALL, checkpoint=path, callback=interrupt)
    assert cut.status == "interrupted" and cut.evaluations < whole.evaluations
    state = ckpt._loads(path.read_bytes())["state"]  # the restricted reader, directly
    assert type(state.es).__name__ == "CMAEvolutionStrategy" and state.generations == 2
    resumed = optimize(problem, SMALL, checkpoint=path, resume=True)
    assert resumed.resumed
    assert np.array_equal(resumed.switch_times_s, whole.switch_times_s)
    assert resumed.apex_height_m == whole.apex_height_m and math.isfinite(whole.apex_height_m)
    assert (resumed.evaluations, resumed.generations) == (whole.evaluations, whole.generations)
    for key in ("best_apex_m", "generation_best_apex_m", "evaluations"):
        assert [h[key] for h in resumed.history] == [h[key] for h in whole.history]


def test_a_state_the_reader_refuses_fails_at_the_first_save(problem, tmp_path, monkeypatch):
    """A run never writes a checkpoint it could not resume (another pycma's classes):
    the first save is read back and fails at once, naming what the reader refuses."""
    from fractions import Fraction

    original = ckpt.write_checkpoint

    def with_a_foreign_object(path, checkpoint):
        checkpoint.state.stop_reason["foreign"] = Fraction(1, 3)
        original(path, checkpoint)

    monkeypatch.setattr("drake_jump.ocp.optimizer.write_checkpoint", with_a_foreign_object)
    path = tmp_path / "run.ckpt"
    with pytest.raises(CheckpointError, match="holds fractions.Fraction, which a checkpoint"):
        optimize(problem, SMALL, checkpoint=path)
    assert not path.exists()


# ----------------------------------------------------------------------------- not a file


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "run.fifo"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("resume", [False, True])
@pytest.mark.parametrize("where, what", [("null", "the null device"), ("fifo", "a FIFO")])
def test_cli_special_file_as_checkpoint(where, what, resume, fifo, tmp_path, capsys):
    path = Path(os.devnull) if where == "null" else fifo
    out = tmp_path / "result.json"
    args = ["optimize", "--no-progress", "--checkpoint", str(path), "--json", str(out)]
    status = main(args + ["--resume"] * resume)
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert lines == [
        f"drake-jump optimize: error: {path}: is {what}, not a regular file; "
        "a checkpoint needs a regular file path"
    ]
    assert not path.with_name(f".{path.name}.lock").exists() and not out.exists()


@pytest.mark.parametrize("where, what", [("null", "the null device"), ("fifo", "a FIFO")])
def test_api_special_file_as_checkpoint(where, what, fifo, problem):
    path = Path(os.devnull) if where == "null" else fifo
    with pytest.raises(CheckpointError, match=f"is {what}, not a regular file"):
        optimize(problem, SMALL, checkpoint=path)
    with pytest.raises(CheckpointError, match=f"is {what}, not a regular file"):
        read_checkpoint(path)
    assert not path.with_name(f".{path.name}.lock").exists()
