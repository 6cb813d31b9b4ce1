"""Writing result files so that nothing is ever half-written, and JSON conversion.

Every file the package writes goes through here: a single file via a temporary
sibling and a rename (:func:`atomic_write_text`, :func:`atomic_write_bytes`), a whole
folder built beside its destination and swapped in at the end (:func:`build_folder`).
Files get the usual permissions (the umask), not ``mkstemp``'s 0600.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.util.errors import InputError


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


def atomic_write_bytes(path: str | Path, data: bytes, sync: bool = False) -> None:
    """Write ``data`` to ``path`` via a temporary sibling and a rename (never
    half-written); with ``sync`` the data reach the disk before the rename."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a file path")
    if not path.parent.exists():
        raise InputError(f"{path.parent}: folder does not exist")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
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


def emit_json(data: Any, destination: str | Path | None) -> None:
    """Write ``data`` as JSON to a path, or to stdout for ``-`` (nothing for None)."""
    if destination is None:
        return
    text = json_text(data)
    if str(destination) == "-":
        sys.stdout.write(text)
    else:
        atomic_write_text(destination, text)


def check_folder_destination(out: Path, marker: str, what: str) -> None:
    """That ``out`` can become a folder of ours: absent, empty, or one we wrote (it holds
    ``marker``); its parent is made if missing. InputError otherwise."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / marker).is_file():
        raise InputError(f"{out}: folder exists and is not a {what}; choose another")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{out.parent}: cannot create folder: {err}") from None


@contextmanager
def build_folder(out: str | Path) -> Iterator[Path]:
    """Build a folder under a temporary name beside ``out`` and swap it in at the end.

    ``with build_folder(out) as tmp: ...write into tmp...``: on success ``tmp`` is
    renamed to ``out`` (an old ``out`` is moved aside first and removed after; if the
    rename fails the old folder is put back); on any error ``tmp`` is removed and
    ``out`` is left as it was."""
    out = Path(out)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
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
