"""Outputs: checked before any work, recovered when a write fails at the end, written
through symlinks and special files, and no stale temporaries left by killed runs."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import threading
import time
from pathlib import Path

import pytest

import drake_jump.cli.fit as cli_fit
import drake_jump.cli.optimize as cli_optimize
import drake_jump.cli.report as cli_report
import drake_jump.cli.simulate as cli_simulate
import drake_jump.studies.runner as runner
from drake_jump.cli import main
from drake_jump.util import files
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.files import (
    atomic_write_text,
    build_folder,
    check_folder_destination,
    check_output_file,
    emit_json,
)

ROOT = os.geteuid() == 0


class Locked:
    """A folder that can be made unwritable: a tmpfs remounted read-only as root (chmod
    does not stop root), else chmod 0o555."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.mkdir()
        self.mounted = False
        if ROOT:
            done = subprocess.run(["mount", "-t", "tmpfs", "tmpfs", str(path)], capture_output=True)
            if done.returncode != 0:
                pytest.skip(f"running as root and cannot mount a tmpfs: {done.stderr.decode()}")
            self.mounted = True

    def lock(self) -> None:
        if self.mounted:
            subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True)
        else:
            self.path.chmod(0o555)

    def close(self) -> None:
        if self.mounted:
            subprocess.run(["umount", "-l", str(self.path)], check=False)
        else:
            self.path.chmod(0o755)


@pytest.fixture
def folder(tmp_path):
    """A Locked folder, still writable (call .lock())."""
    f = Locked(tmp_path / "locked")
    yield f
    f.close()


@pytest.fixture
def readonly(folder) -> Path:
    folder.lock()
    return folder.path


def dead_pid() -> int:
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


def one_line_exit_2(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    """Every command fails loudly if its work starts (run in ``tmp_path``)."""
    monkeypatch.chdir(tmp_path)

    def work(*args, **kwargs):
        raise AssertionError("the work started before the outputs were checked")

    monkeypatch.setattr(cli_optimize, "jump_model", work)
    monkeypatch.setattr(cli_simulate, "jump_model", work)
    monkeypatch.setattr(cli_report, "load_result", work)
    monkeypatch.setattr(runner, "_Run", work)
    monkeypatch.setattr(cli_fit, "fit_athlete", work)


# ----------------------------------------------------------------------------- item 2


def bad_locations(tmp_path: Path, readonly: Path) -> dict[str, Path]:
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    return {
        "missing parent": tmp_path / "nodir" / "o.json",
        "read-only folder": readonly / "o.json",
        "a folder": tmp_path / "adir",
        "parent is a file": tmp_path / "afile" / "o.json",
    }


def test_check_output_file(tmp_path, readonly):
    for what, path in bad_locations(tmp_path, readonly).items():
        with pytest.raises(InputError) as info:
            check_output_file(path, "--json")
        assert "\n" not in str(info.value), what
    check_output_file("-", "--json")
    check_output_file(tmp_path / "fine.json", "--json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile", "locked"]


def test_check_folder_destination_probes_the_parent(tmp_path, readonly):
    with pytest.raises(InputError, match="cannot write"):
        check_folder_destination(readonly / "s3", "study.json", "study folder")
    with pytest.raises(InputError):
        check_folder_destination(readonly, "study.json", "study folder")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError):
        check_folder_destination(tmp_path / "afile" / "s3", "study.json", "study folder")


def test_an_immutable_folder_is_refused(tmp_path, no_work, capsys):
    imm = tmp_path / "imm"
    imm.mkdir()
    done = subprocess.run(["chattr", "+i", str(imm)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot make a folder immutable here: {done.stderr.decode().strip()}")
    try:
        one_line_exit_2(capsys, ["simulate", "--json", str(imm / "o.json")])
        one_line_exit_2(capsys, ["report", "r.json", "--out", str(imm)])
        one_line_exit_2(capsys, ["report", "r.json", "--out", str(imm / "r")])
    finally:
        subprocess.run(["chattr", "-i", str(imm)], check=True)


FILE_COMMANDS = {
    "simulate --json": ["simulate", "--json", "{}"],
    "optimize --json": ["optimize", "--no-progress", "--json", "{}"],
    "optimize --checkpoint": ["optimize", "--no-progress", "--checkpoint", "{}"],
    "countermovement optimize --json": ["countermovement", "optimize", "--json", "{}"],
    "countermovement simulate --json": ["countermovement", "simulate", "--json", "{}"],
    "study --json": ["study", "countermovement", "--fast", "--out", "OUT", "--json", "{}"],
    "countermovement study --json": ["countermovement", "study", "--fast", "--json", "{}"],
    "fit --json": ["fit", "t.csv", "--out", "OUT", "--json", "{}"],
}
FOLDER_COMMANDS = {
    "report --out": ["report", "r.json", "--out", "{}"],
    "study --out": ["study", "countermovement", "--fast", "--out", "{}"],
    "countermovement study --out": ["countermovement", "study", "--fast", "--out", "{}"],
}


@pytest.mark.parametrize("command", FILE_COMMANDS)
def test_unwritable_file_outputs_fail_before_the_work(command, tmp_path, readonly, no_work, capsys):
    for what, path in bad_locations(tmp_path, readonly).items():
        argv = [str(tmp_path / "s") if a == "OUT" else a for a in FILE_COMMANDS[command]]
        argv = [str(path) if a == "{}" else a for a in argv]
        err = one_line_exit_2(capsys, argv)
        assert "error" in err, (what, err)


@pytest.mark.parametrize("command", FOLDER_COMMANDS)
def test_unwritable_folder_outputs_fail_before_the_work(
    command, tmp_path, readonly, no_work, capsys
):
    (tmp_path / "afile").write_text("x")
    for path in (readonly / "out", readonly, tmp_path / "afile" / "out", tmp_path / "afile"):
        argv = [str(path) if a == "{}" else a for a in FOLDER_COMMANDS[command]]
        one_line_exit_2(capsys, argv)


def test_a_json_write_failing_at_the_end_is_recovered(tmp_path, folder, monkeypatch):
    target = folder.path / "o.json"
    check_output_file(target, "--json")
    folder.lock()
    beside = tmp_path / "beside"
    beside.mkdir()
    with pytest.raises(DrakeJumpError) as info:
        emit_json({"apex": 1.5}, target, recover_in=beside)
    message = str(info.value)
    assert "\n" not in message and str(beside) in message
    (saved,) = beside.iterdir()
    assert json.loads(saved.read_text()) == {"apex": 1.5}
    # nowhere writable: the JSON goes to standard output
    monkeypatch.setattr(files, "_recovery_folders", lambda first: [folder.path])
    with pytest.raises(DrakeJumpError, match="standard output"):
        emit_json({"apex": 2.5}, target)


def test_simulate_json_failing_at_the_end_says_where_the_result_is(
    tmp_path, folder, monkeypatch, capsys
):
    real = cli_simulate.simulate

    def simulate_then_lock(*args, **kwargs):
        result = real(*args, **kwargs)
        folder.lock()
        return result

    monkeypatch.setattr(cli_simulate, "simulate", simulate_then_lock)
    monkeypatch.chdir(tmp_path)
    err = one_line_exit_2(capsys, ["simulate", "--json", str(folder.path / "o.json")])
    assert "o.recovered.json" in err
    record = json.loads((tmp_path / "o.recovered.json").read_text())
    assert record["apex_height_m"] > 1.0


def test_a_folder_write_failing_at_the_end_is_recovered(tmp_path, folder, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = folder.path / "s3"
    check_folder_destination(out, "m.json", "study folder")
    folder.lock()

    def write(where: Path) -> None:
        with build_folder(where) as tmp:
            (tmp / "m.json").write_text("{}")

    with pytest.raises(DrakeJumpError) as info:
        files.write_folder_or_recover(out, write, "study folder")
    assert "\n" not in str(info.value) and "s3.recovered" in str(info.value)
    assert (tmp_path / "s3.recovered" / "m.json").is_file()


# ----------------------------------------------------------------------------- item 6


def test_json_writes_through_a_symlink(tmp_path):
    target = tmp_path / "real" / "target.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    emit_json({"a": 1}, link)
    assert link.is_symlink() and json.loads(target.read_text()) == {"a": 1}
    assert sorted(p.name for p in target.parent.iterdir()) == ["target.json"]
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "real" / "new.json")
    emit_json({"b": 2}, dangling)
    assert dangling.is_symlink() and json.loads((tmp_path / "real" / "new.json").read_text())


def test_json_to_a_fifo_is_a_straight_write(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    check_output_file(fifo, "--json")
    emit_json({"a": 1}, fifo)
    reader.join(10)
    assert not reader.is_alive() and json.loads(got[0]) == {"a": 1}
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_json_dash_is_stdout(capsys):
    emit_json({"a": 1}, "-")
    assert json.loads(capsys.readouterr().out) == {"a": 1}


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_device_files_are_refused(capsys, no_work):
    with pytest.raises(InputError, match="device"):
        check_output_file("/dev/full", "--json")
    with pytest.raises(InputError, match="device"):
        atomic_write_text("/dev/full", "x")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    one_line_exit_2(capsys, ["simulate", "--json", "/dev/full"])
    emit_json({"a": 1}, os.devnull)  # discarding is harmless
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


# ----------------------------------------------------------------------------- item 8


def age(path: Path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_temporaries_carry_the_writer_pid(tmp_path, monkeypatch):
    seen = []
    real = os.replace
    monkeypatch.setattr(
        os, "replace", lambda a, b: (seen.extend([Path(a).name, Path(b).name]), real(a, b))
    )
    atomic_write_text(tmp_path / "o.json", "x")
    with build_folder(tmp_path / "out") as tmp:
        seen.append(tmp.name)
    with build_folder(tmp_path / "out"):
        pass
    pid = os.getpid()
    assert seen[0].startswith(f".o.json.{pid}.") and seen[0].endswith(".tmp")
    assert seen[2].startswith(f".out.tmp-{pid}-")
    assert any(name.startswith(f".out.old-{pid}-") for name in seen[2:])


def test_stale_temporaries_are_removed_by_the_next_write(tmp_path):
    dead, alive = dead_pid(), os.getpid()
    stale = [
        tmp_path / f".o.json.{dead}.ab12cd.tmp",
        tmp_path / ".o.json.k2j3h4g5.tmp",  # no pid (an older version), old
        tmp_path / f".o.json.{alive}.zz99yy.tmp",  # ours, but minutes old
    ]
    kept = [
        tmp_path / f".o.json.{alive}.qq11ww.tmp",  # a write in progress
        tmp_path / ".o.json.n3m4b5v6.tmp",  # no pid, fresh
        tmp_path / ".other.json.x.tmp",
        tmp_path / ".o.json.bak",
    ]
    for p in stale + kept:
        p.write_text("half")
    for p in stale[1:]:
        age(p, 3600)
    emit_json({"a": 1}, tmp_path / "o.json")
    assert not [p for p in stale if p.exists()]
    assert all(p.exists() for p in kept)

    out = tmp_path / "s3"
    out.mkdir()
    (out / "study.json").write_text("{}")
    stale_dirs = [tmp_path / f".s3.tmp-{dead}-abc", tmp_path / f".s3.old-{dead}-def"]
    kept_dirs = [tmp_path / f".s3.tmp-{alive}-ghi", tmp_path / ".s3x.tmp-1-jkl"]
    for d in stale_dirs + kept_dirs:
        d.mkdir()
        (d / "half.png").write_text("x")
    check_folder_destination(out, "study.json", "study folder")
    assert not [d for d in stale_dirs if d.exists()]
    assert all(d.exists() for d in kept_dirs)


def test_a_killed_swap_puts_the_old_folder_back(tmp_path):
    dead = dead_pid()
    old = tmp_path / f".s3.old-{dead}-abc"
    old.mkdir()
    (old / "study.json").write_text("{}")
    (tmp_path / f".s3.tmp-{dead}-def").mkdir()
    check_folder_destination(tmp_path / "s3", "study.json", "study folder")
    assert (tmp_path / "s3" / "study.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s3"]


def test_cli_removes_stale_checkpoint_temporaries(tmp_path, no_work, capsys):
    stale = tmp_path / f".ck.json.{dead_pid()}.ab12cd.tmp"
    stale.write_text("half")
    with pytest.raises(AssertionError, match="work started"):
        main(["optimize", "--no-progress", "--checkpoint", str(tmp_path / "ck.json")])
    assert not stale.exists()
