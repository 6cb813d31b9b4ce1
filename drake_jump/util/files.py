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
(:func:`remove_stale_temporaries`). A NAME too long for a temporary's name to fit in
:data:`NAME_MAX` bytes is shortened there (a prefix and a hash of the whole name).

No output may be an input, another output or a folder holding one of them
(:func:`check_distinct`: resolved paths and inodes, so symlinks and hard links count),
and a missing parent folder of an output is an error, never made silently.
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import re
import shutil
import stat
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from drake_jump.util.errors import InputError, OutputError

STALE_AGE_S = 600.0
"""A temporary of ours older than this is stale even if its writer's pid is alive when
it is a file's (those live for milliseconds) or carries no pid (older versions)."""

NAME_MAX = 255
"""Longest name of one file or folder, bytes (Linux, macOS and the usual file systems)."""
PATH_MAX = 4096
"""Longest path the kernel takes, bytes, with its terminating NUL (Linux)."""
_TEMPORARY_ROOM = 32
"""Bytes a temporary's name adds to the output's name (dot, pid, random part, suffix)."""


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


def _shown(path: str | Path) -> str:
    """``path`` for a message: a very long one by its start and end."""
    text = str(path)
    return text if len(text) <= 160 else f"{text[:60]}...{text[-60:]} ({len(text)} characters)"


def check_path_length(path: str | Path, what: str = "output") -> None:
    """InputError (one line) if ``path`` is longer than the kernel takes
    (:data:`PATH_MAX`) or one of its names is longer than :data:`NAME_MAX` bytes."""
    raw = os.fsencode(path)
    if len(raw) >= PATH_MAX:
        raise InputError(
            f"{_shown(path)}: path too long ({len(raw)} bytes, at most {PATH_MAX - 1}) (for {what})"
        )
    for part in raw.split(b"/"):
        if len(part) > NAME_MAX:
            raise InputError(
                f"{_shown(path)}: name too long ({len(part)} bytes, at most {NAME_MAX}) "
                f"(for {what})"
            )


def resolved(path: str | Path) -> Path:
    """``path`` absolute, its symlinks resolved as far as they go (a symlink loop is left
    as it is, for :func:`check_output_file` and :func:`check_folder_destination` to
    refuse; ``Path.resolve`` would raise RuntimeError)."""
    return Path(os.path.realpath(path))


def _stem(name: str) -> str:
    """``name`` as the middle of its temporaries' names: itself, or if a temporary's name
    would pass :data:`NAME_MAX` bytes, a prefix of it and a hash of the whole name."""
    raw = os.fsencode(name)
    if len(raw) + _TEMPORARY_ROOM <= NAME_MAX:
        return name
    digest = hashlib.sha256(raw).hexdigest()[:16]
    keep = NAME_MAX - _TEMPORARY_ROOM - len(digest) - 1
    prefix = raw[:keep].decode("utf-8", errors="ignore") if _utf8(raw) else ""
    return f"{prefix or 'out'}~{digest}"


def _utf8(raw: bytes) -> bool:
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def _kind(path: Path) -> str | None:
    """What ``path`` is (following symlinks): file, folder, fifo, null (``/dev/null``),
    device, socket, loop (a symlink that names itself in the end); None if it does not
    exist (or cannot be looked at)."""
    try:
        mode = os.stat(path).st_mode
    except OSError as err:
        return "loop" if err.errno == errno.ELOOP and os.path.islink(path) else None
    except ValueError:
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
    if kind == "loop":
        raise InputError(f"{path}: is a symlink loop, expected a file path{for_what}")


def _target(path: Path) -> Path:
    """The file a symlink names (written in its place, beside it), else ``path``."""
    return Path(os.path.realpath(path)) if os.path.islink(path) else path


def _temporary_file(folder: Path, name: str) -> tuple[int, str]:
    return tempfile.mkstemp(dir=folder, prefix=f".{_stem(name)}.{os.getpid()}.", suffix=".tmp")


def _temporary_folder(out: Path, kind: str = "tmp") -> Path:
    """A new folder ``.NAME.KIND-PID-RANDOM`` beside ``out`` (``kind``: tmp or old)."""
    prefix = f".{_stem(out.name)}.{kind}-{os.getpid()}-"
    return Path(tempfile.mkdtemp(dir=out.parent, prefix=prefix))


@contextmanager
def temporary_folder_beside(out: str | Path) -> Iterator[Path]:
    """A scratch folder beside ``out`` (named as :func:`build_folder`'s, so that one a
    killed run left is removed by the next write of ``out``), removed at the end."""
    out = Path(out).absolute()
    remove_stale_temporaries(out)
    folder = _temporary_folder(out)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def check_output_file(path: str | Path, what: str = "output", stdout: bool = True) -> None:
    """That a file can be written at ``path`` (``-``: standard output, if ``stdout``),
    before the work starts: its folder exists and takes a new file (one is made and
    removed), it is no folder or device file; a FIFO or ``/dev/null`` is fine. Stale
    temporaries of ours there are removed. InputError (one line, naming ``what``)."""
    if stdout and str(path) == "-":
        return
    check_path_length(path, what)
    path = Path(path)
    kind = _kind(path)
    _refuse_special(path, kind, what)
    if kind in ("fifo", "null"):
        return
    target = _target(path)
    check_path_length(target, what)
    folder = target.parent
    if not os.path.exists(folder):
        raise InputError(f"{folder}: folder does not exist (for {what})")
    if not os.path.isdir(folder):
        raise InputError(f"{folder}: is not a folder (for {what})")
    if kind == "file" and not os.access(target, os.W_OK):
        raise InputError(f"{target}: file is not writable (for {what})")
    remove_stale_temporaries(target)
    _probe(folder, target.name, what)


Named = tuple[str, str | Path | None]
"""An option's name (``--json``, ``FILE``) and its path (None or ``-``: none)."""


def _identity(path: str | Path) -> tuple[str, tuple[int, int] | None]:
    """The resolved path of ``path`` and its (device, inode), None if it does not exist."""
    try:
        real = os.path.realpath(path)
    except (OSError, ValueError):
        real = os.path.abspath(path)
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return real, None
    return real, (st.st_dev, st.st_ino)


def _inside(inner: str, outer: tuple[str, tuple[int, int] | None]) -> bool:
    """Whether the resolved path ``inner`` lies in the folder ``outer`` (by path, or by
    inode for a folder seen through a bind mount)."""
    real, ident = outer
    if os.path.commonpath([inner, real]) == real:
        return True
    if ident is None:
        return False
    parent = os.path.dirname(inner)
    while True:
        try:
            st = os.stat(parent)
        except OSError:
            return False
        if (st.st_dev, st.st_ino) == ident:
            return True
        up = os.path.dirname(parent)
        if up == parent:
            return False
        parent = up


def _named(items: Iterable[Named]) -> list[tuple[str, str, tuple[str, tuple[int, int] | None]]]:
    out = []
    for label, path in items:
        if path is None or str(path) == "-":
            continue
        out.append((label, str(path), _identity(path)))
    return out


def check_distinct(outputs: Iterable[Named], inputs: Iterable[Named] = ()) -> None:
    """That no output names an input, another output, or a folder holding one of them
    (``outputs``, ``inputs``: (option, path) pairs; None or ``-`` is skipped, as is an
    output that is a FIFO or ``/dev/null``). Paths are compared resolved and by inode, so
    a symlink or a hard link to an input counts as the input. InputError (one line)
    before the work starts, so that nothing an input is ever overwritten."""
    outs = [o for o in _named(outputs) if _kind(Path(o[1])) not in ("fifo", "null")]
    ins = _named(inputs)
    for k, (label, path, ident) in enumerate(outs):
        for in_label, in_path, in_ident in ins:
            same = ident[0] == in_ident[0] or (ident[1] is not None and ident[1] == in_ident[1])
            shown = "" if os.path.abspath(path) == os.path.abspath(in_path) else f" ({in_path})"
            if same:
                raise InputError(
                    f"{path}: {label} is the input {in_label}{shown}, which it would "
                    f"overwrite; choose another path"
                )
            if _inside(in_ident[0], ident):
                raise InputError(
                    f"{path}: {label} would replace the folder holding the input {in_label} "
                    f"({in_path}); choose another path"
                )
        for other_label, other_path, other_ident in outs[k + 1 :]:
            same = ident[0] == other_ident[0] or (
                ident[1] is not None and ident[1] == other_ident[1]
            )
            if same:
                raise InputError(f"{other_path}: {label} and {other_label} name the same file")
            if _inside(other_ident[0], ident) or _inside(ident[0], other_ident):
                raise InputError(
                    f"{other_path}: {label} ({path}) and {other_label} lie one inside the "
                    "other; choose separate places"
                )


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
    name = re.escape(_stem(path.name))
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


def check_folder_destination(out: Path, marker: str, what: str, make_parent: bool = False) -> None:
    """That ``out`` can become a folder of ours: absent, empty, or one we wrote (it holds
    ``marker``), in a folder that exists (``make_parent``: that is made if missing, for a
    default destination such as ``results/NAME``, and removed again if ``out`` is then
    refused). InputError otherwise."""
    check_path_length(out, f"the {what}")
    kind = _kind(out)
    if kind == "loop":
        raise InputError(f"{out}: is a symlink loop, expected a folder")
    if os.path.lexists(out) and kind != "folder":
        raise InputError(f"{out}: exists and is not a folder")
    made = None
    if not os.path.lexists(out.parent) and make_parent:
        try:
            out.parent.mkdir()
        except OSError as err:
            raise InputError(f"{out.parent}: cannot create folder ({_reason(err)})") from None
        made = out.parent
    try:
        _check_folder_destination(out, marker, what)
    except BaseException:
        if made is not None:
            shutil.rmtree(made, ignore_errors=True)
        raise


def _check_folder_destination(out: Path, marker: str, what: str) -> None:
    if not os.path.lexists(out.parent):
        raise InputError(f"{out.parent}: folder does not exist (for the {what})")
    if not os.path.isdir(out.parent):
        raise InputError(f"{out.parent}: is not a folder (for the {what})")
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
    remove_stale_temporaries(out)
    tmp = _temporary_folder(out)
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        if out.exists():
            old = _temporary_folder(out, "old")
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
