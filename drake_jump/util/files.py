"""Writing result files so that nothing is ever half-written, and JSON conversion.

Every file the package writes goes through here: a single file via a temporary
sibling and a rename (:func:`atomic_write_text`, :func:`atomic_write_bytes`), a whole
folder built beside its destination and swapped in at the end (:func:`build_folder`).
Files get the usual permissions (the umask), not ``mkstemp``'s 0600.

Special paths: a symlink is written through (the file it names is replaced, beside
it), a FIFO or ``/dev/null`` gets a straight write, another device file or a socket is
refused; ``-`` is standard output for :func:`emit_json`. Every output is checked before
the work starts (:func:`check_output_file`, :func:`check_folder_destination`: a probe
file is made and removed in the target folder). A write that still fails at the end
puts the result elsewhere and says where (:func:`emit_json`, :func:`write_folder_or_recover`).

Temporaries carry the writer's pid: ``.NAME.PID.RANDOM.tmp`` (a file), ``.NAME.tmp-PID-RANDOM``
and ``.NAME.old-PID-RANDOM`` (a folder being built, an old one being swapped out). Those
a killed run left are removed by the next write of the same output
(:func:`remove_stale_temporaries`).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import stat
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from drake_jump.util.errors import InputError, OutputError

STALE_AGE_S = 600.0
"""A temporary of ours older than this is stale even if its writer's pid is alive when
it is a file's (those live for milliseconds) or carries no pid (older versions)."""


def to_jsonable(value: Any) -> Any:
    """Numbers, arrays and mappings as JSON-ready values (inf/nan as strings)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def json_text(data: Any) -> str:
    """``data`` as indented JSON text (via :func:`to_jsonable`), ending in a newline."""
    return json.dumps(to_jsonable(data), indent=2) + "\n"


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _reason(err: OSError) -> str:
    return err.strerror or str(err)


def _kind(path: Path) -> str | None:
    """What ``path`` is (following symlinks): file, folder, fifo, null (``/dev/null``),
    device, socket; None if it does not exist (or cannot be looked at)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISDIR(mode):
        return "folder"
    if stat.S_ISFIFO(mode):
        return "fifo"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "null" if os.path.samefile(path, os.devnull) else "device"
    return "socket"


def _refuse_special(path: Path, kind: str | None, what: str) -> None:
    for_what = f" for {what}" if what else ""
    if kind == "folder":
        raise InputError(f"{path}: is a folder, expected a file path{for_what}")
    if kind == "device":
        raise InputError(f"{path}: is a device file, expected a file path{for_what}")
    if kind == "socket":
        raise InputError(f"{path}: is a socket, expected a file path{for_what}")


def _target(path: Path) -> Path:
    """The file a symlink names (written in its place, beside it), else ``path``."""
    return Path(os.path.realpath(path)) if os.path.islink(path) else path


def _temporary_file(folder: Path, name: str) -> tuple[int, str]:
    return tempfile.mkstemp(dir=folder, prefix=f".{name}.{os.getpid()}.", suffix=".tmp")


def check_output_file(path: str | Path, what: str = "output", stdout: bool = True) -> None:
    """That a file can be written at ``path`` (``-``: standard output, if ``stdout``),
    before the work starts: its folder exists and takes a new file (one is made and
    removed), it is no folder or device file; a FIFO or ``/dev/null`` is fine. Stale
    temporaries of ours there are removed. InputError (one line, naming ``what``)."""
    if stdout and str(path) == "-":
        return
    path = Path(path)
    kind = _kind(path)
    _refuse_special(path, kind, what)
    if kind in ("fifo", "null"):
        return
    target = _target(path)
    folder = target.parent
    if not folder.exists():
        raise InputError(f"{folder}: folder does not exist (for {what})")
    if not folder.is_dir():
        raise InputError(f"{folder}: is not a folder (for {what})")
    if kind == "file" and not os.access(target, os.W_OK):
        raise InputError(f"{target}: file is not writable (for {what})")
    remove_stale_temporaries(target)
    _probe(folder, target.name, what)


def _probe(folder: Path, name: str, what: str) -> None:
    """That ``folder`` takes a new file (made and removed), else InputError."""
    try:
        fd, probe = _temporary_file(folder, name)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise InputError(f"{folder}: cannot write here ({_reason(err)}) (for {what})") from None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except PermissionError:  # another user's process
        return True
    except (ProcessLookupError, OverflowError, ValueError):
        return False
    return pid > 0


def _stale(pid: str | None, entry: os.DirEntry, short_lived: bool, now: float) -> bool:
    try:
        old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_AGE_S
    except OSError:
        return False
    if pid is None:
        return old
    if not _pid_alive(int(pid)):
        return True
    return short_lived and old


def remove_stale_temporaries(path: str | Path) -> None:
    """Remove the temporaries of ours that killed runs left beside ``path``: those named
    for ``path`` (see the module docstring) whose writer's pid is dead on this machine,
    or (files, and names without a pid) older than :data:`STALE_AGE_S`. A folder's
    old copy moved aside by a swap that was killed is put back if ``path`` is missing."""
    path = Path(path)
    name = re.escape(path.name)
    file_name = re.compile(rf"\.{name}\.(?:(\d+)\.)?[a-z0-9_]+\.tmp", re.IGNORECASE)
    folder_name = re.compile(rf"\.{name}\.(tmp|old)-(?:(\d+)-)?[a-z0-9_]+", re.IGNORECASE)
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return
    now = time.time()
    olds = []
    for entry in entries:
        m = file_name.fullmatch(entry.name)
        if m and entry.is_file(follow_symlinks=False):
            if _stale(m.group(1), entry, True, now):
                try:
                    os.unlink(entry.path)
                except OSError:
                    pass
            continue
        m = folder_name.fullmatch(entry.name)
        if m and entry.is_dir(follow_symlinks=False) and _stale(m.group(2), entry, False, now):
            if m.group(1) == "old":
                olds.append(Path(entry.path))
            else:
                shutil.rmtree(entry.path, ignore_errors=True)
    olds.sort(key=lambda p: p.stat().st_mtime)
    if olds and not os.path.lexists(path):
        try:
            os.replace(olds.pop(), path)
        except OSError:
            pass
    for old in olds:
        shutil.rmtree(old, ignore_errors=True)


def atomic_write_bytes(path: str | Path, data: bytes, sync: bool = False) -> None:
    """Write ``data`` to ``path`` via a temporary sibling and a rename (never
    half-written); with ``sync`` the data reach the disk before the rename. A symlink
    is written through; a FIFO or ``/dev/null`` gets a straight write; another device
    file or a socket is an InputError."""
    path = Path(path)
    kind = _kind(path)
    _refuse_special(path, kind, "")
    if kind in ("fifo", "null"):
        with open(path, "wb") as fh:
            fh.write(data)
        return
    path = _target(path)
    if not path.parent.exists():
        raise InputError(f"{path.parent}: folder does not exist")
    remove_stale_temporaries(path)
    fd, tmp = _temporary_file(path.parent, path.name)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            if sync:
                fh.flush()
                os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` via a temporary file and a rename."""
    atomic_write_bytes(path, text.encode("utf-8"))


def emit_json(data: Any, destination: str | Path | None, recover_in: Path | None = None) -> None:
    """Write ``data`` as JSON to a path, or to stdout for ``-`` (nothing for None).

    If the file cannot be written, the JSON goes to a new file ``STEM.recovered.json``
    in ``recover_in``, else the current folder, else the temporary folder, else to
    standard output, and an OutputError says where."""
    if destination is None:
        return
    text = json_text(data)
    if str(destination) == "-":
        sys.stdout.write(text)
        return
    try:
        atomic_write_text(destination, text)
    except OSError as err:
        _recover_text(Path(destination), text, err, recover_in)


def _recovery_folders(first: Path | None) -> list[Path]:
    folders = [] if first is None else [Path(first)]
    try:
        folders.append(Path.cwd())
    except OSError:
        pass
    folders.append(Path(tempfile.gettempdir()))
    return list(dict.fromkeys(folders))


def _new_name(folder: Path, stem: str, suffix: str) -> Path:
    """A path in ``folder`` that does not exist yet: ``STEM SUFFIX``, ``STEM-2 SUFFIX``..."""
    k = 1
    while True:
        candidate = folder / (f"{stem}{suffix}" if k == 1 else f"{stem}-{k}{suffix}")
        if not os.path.lexists(candidate):
            return candidate
        k += 1


def _recover_text(path: Path, text: str, err: OSError, first: Path | None) -> NoReturn:
    message = f"{path}: cannot write ({_reason(err)})"
    suffix = path.suffix or ".json"
    for folder in _recovery_folders(first):
        candidate = _new_name(folder, f"{path.stem}.recovered", suffix)
        try:
            with open(candidate, "x", encoding="utf-8") as fh:
                fh.write(text)
        except OSError:
            if os.path.isfile(candidate):
                os.unlink(candidate)
            continue
        raise OutputError(f"{message}; the result is in {candidate} instead")
    sys.stdout.write(text)
    sys.stdout.flush()
    raise OutputError(f"{message}; the result was printed to standard output instead")


def write_folder_or_recover(out: Path, write: Callable[[Path], Any], what: str) -> Any:
    """``write(out)`` (which builds the folder ``out``); if that fails with an OSError,
    ``write`` again to a new folder ``NAME.recovered`` in the current, else the temporary
    folder, and an OutputError says where (or that no copy could be written)."""
    out = Path(out)
    try:
        return write(out)
    except OSError as err:
        message = f"{out}: cannot write the {what} ({_reason(err)})"
    for folder in _recovery_folders(None):
        candidate = _new_name(folder, f"{out.name}.recovered", "")
        try:
            write(candidate)
        except (OSError, InputError):
            continue
        raise OutputError(f"{message}; it was written to {candidate} instead")
    raise OutputError(f"{message}, nor a copy in the current or the temporary folder")


def check_folder_destination(out: Path, marker: str, what: str) -> None:
    """That ``out`` can become a folder of ours: absent, empty, or one we wrote (it holds
    ``marker``); its parent is made if missing. InputError otherwise."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{out.parent}: cannot create folder: {err}") from None
    remove_stale_temporaries(out)
    if out.is_dir() and any(out.iterdir()) and not (out / marker).is_file():
        raise InputError(f"{out}: folder exists and is not a {what}; choose another")
    _probe(out.parent, out.name, f"the {what}")
    if out.is_dir() and os.path.ismount(out):
        raise InputError(f"{out}: is a mount point; choose a folder inside it for the {what}")
    if out.is_dir() and not os.access(out, os.W_OK):
        raise InputError(f"{out}: folder is not writable (for the {what})")


@contextmanager
def build_folder(out: str | Path) -> Iterator[Path]:
    """Build a folder under a temporary name beside ``out`` and swap it in at the end.

    ``with build_folder(out) as tmp: ...write into tmp...``: on success ``tmp`` is
    renamed to ``out`` (an old ``out`` is moved aside first and removed after; if the
    rename fails the old folder is put back); on any error ``tmp`` is removed and
    ``out`` is left as it was."""
    out = Path(out)
    pid = os.getpid()
    remove_stale_temporaries(out)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-{pid}-"))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-{pid}-"))
            os.rmdir(old)
            os.replace(out, old)
            try:
                os.replace(tmp, out)
            except BaseException:
                os.replace(old, out)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
