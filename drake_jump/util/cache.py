"""What the package computes once per machine, where it keeps it, and the keys that keep it
fresh.

Three kinds of artefact live under one folder, ``$DRAKE_JUMP_CACHE`` (default
``~/.cache/drake_jump``):

- ``compiled/``: the generated modules of the fast path (:mod:`drake_jump.fast.codegen`);
- ``numba/``: numba's compiled machine code of every numba function of the package and of
  those generated modules (:mod:`drake_jump.model.numba_cache`);
- ``equilibrium/``: solved static starts (:mod:`drake_jump.model.equilibrium`).

Every artefact is keyed by *content*, never by a file's name or time stamp: the key is
a hash of the source of the module that made it and of every module of this package
that module imports, directly or through others (:func:`source_closure`, read from the
sources themselves, so a callee in another file counts), together with the versions of
the package, Python, numba, NumPy, SciPy, SymPy and Drake (:func:`versions`). A change
to any of these gives a new key, and the old artefact is simply not used again: an
edited physics function, an upgraded package or a new numba is followed at once, with
nothing to clear by hand. ``drake-jump cache info`` shows the folder and ``drake-jump
cache clear`` removes it (:func:`describe`, :func:`clear`).
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import sys
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from drake_jump.util.errors import OutputError

ENVIRONMENT = "DRAKE_JUMP_CACHE"
"""The environment variable naming the cache folder."""

KINDS: dict[str, str] = {
    "compiled": "generated modules of the fast path (skeleton terms, integrators)",
    "numba": "numba's machine code of the package's compiled functions",
    "equilibrium": "solved static-equilibrium starts",
}
"""The sub-folders of the cache folder and what each holds."""

PACKAGE_DIR = Path(__file__).resolve().parents[1]
"""The folder of the ``drake_jump`` package these sources belong to."""

_VERSIONED = ("drake_jump", "numba", "numpy", "scipy", "sympy", "drake", "llvmlite")
"""Distributions whose version enters every key."""


def cache_root() -> Path:
    """The cache folder: ``$DRAKE_JUMP_CACHE``, or ``~/.cache/drake_jump``."""
    return Path(os.environ.get(ENVIRONMENT) or Path.home() / ".cache" / "drake_jump")


def cache_folder(kind: str) -> Path:
    """The sub-folder ``kind`` (one of :data:`KINDS`) of the cache folder, made if
    missing (OSError if it cannot be)."""
    if kind not in KINDS:
        raise ValueError(f"unknown cache kind {kind!r}")
    path = cache_root() / kind
    path.mkdir(parents=True, exist_ok=True)
    return path


@functools.cache
def versions() -> str:
    """One line naming Python and the versions of :data:`_VERSIONED` installed here."""
    parts = [f"python {sys.version.split()[0]} {sys.implementation.cache_tag}"]
    for name in _VERSIONED:
        try:
            parts.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            parts.append(f"{name} -")
    return "; ".join(parts)


def _module_file(name: str) -> Path | None:
    """The source file of the package module ``name`` (``drake_jump.x.y``) in this copy
    of the package, None if ``name`` is not one (a function or class imported by name,
    or another package)."""
    parts = name.split(".")
    if parts[0] != "drake_jump":
        return None
    base = PACKAGE_DIR.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _package_of(path: Path) -> list[str] | None:
    """The dotted package a source file of this package lies in, None for a file
    elsewhere (a generated module, a test's module)."""
    try:
        relative = path.resolve().relative_to(PACKAGE_DIR)
    except ValueError:
        return None
    parts = ["drake_jump", *relative.parts[:-1]]
    return parts


_IMPORT = re.compile(
    r"^[ \t]*(?:from[ \t]+(?P<module>\.*[\w.]*)[ \t]+import[ \t]+(?P<names>\([^)]*\)|[^\n#;]*)"
    r"|import[ \t]+(?P<plain>[^\n#;]+))",
    re.MULTILINE,
)
"""An import statement at the start of a line, anywhere in a file (at the top or inside a
function; ``from X import (a, b)`` over several lines). Read as text, not parsed (a
tenth of the time): a line of a docstring that reads like an import only adds a file
to a key."""


@functools.cache
def _imports(path: Path, stamp: tuple[int, int]) -> tuple[Path, ...]:
    """Source files of the package modules that the file ``path`` imports anywhere in it
    (absolute or relative), in the order they appear. ``stamp`` (modification time and
    size) only keys the memo."""
    package = _package_of(path)
    found: list[Path] = []

    def add(name: str) -> None:
        file = _module_file(name)
        if file is not None and file not in found:
            found.append(file)

    for match in _IMPORT.finditer(path.read_text(encoding="utf-8", errors="replace")):
        if match["plain"] is not None:
            for alias in match["plain"].split(","):
                words = alias.split()
                if words:
                    add(words[0])
            continue
        module = match["module"]
        level = len(module) - len(module.lstrip("."))
        if level:
            if package is None or level > len(package):
                continue
            base = package[: len(package) - level + 1]
            rest = module[level:]
            module = ".".join(base + ([rest] if rest else []))
        add(module)
        for alias in match["names"].strip("()").split(","):  # ``from pkg import module``
            words = alias.split()
            if words:
                add(f"{module}.{words[0]}")
    return tuple(found)


@functools.cache
def source_closure(path: str | os.PathLike) -> tuple[Path, ...]:
    """The file ``path`` and the source files of every package module it imports,
    directly or through others: everything a compiled function of that file can
    call or read. Sorted, so that the order of imports does not matter. Read once per
    process (a process compiles each function once)."""
    start = Path(path).resolve()
    seen = {start}
    stack = [start]
    while stack:
        file = stack.pop()
        st = file.stat()
        for imported in _imports(file, (st.st_mtime_ns, st.st_size)):
            if imported not in seen:
                seen.add(imported)
                stack.append(imported)
    return tuple(sorted(seen))


@functools.cache
def _file_digest(path: Path, stamp: tuple[int, int]) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of the file's bytes (memoised per process by time stamp and size)."""
    path = Path(path).resolve()
    st = path.stat()
    return _file_digest(path, (st.st_mtime_ns, st.st_size))


def source_label(path: Path) -> str:
    """A file's name in a key: its place in the package (so that two copies of the same
    sources share their artefacts), or its full path outside it."""
    try:
        return "drake_jump/" + path.relative_to(PACKAGE_DIR).as_posix()
    except ValueError:
        return str(path)


@functools.cache
def content_key(*sources: str | os.PathLike, extra: str = "") -> str:
    """A hash of the bytes of each of ``sources`` (with its :func:`source_closure`),
    the :func:`versions` and ``extra``: the key of an artefact made from them (computed
    once per process)."""
    files: set[Path] = set()
    for source in sources:
        files.update(source_closure(source))
    h = hashlib.sha256()
    for part in (versions(), extra):
        h.update(part.encode() + b"\0")
    for file in sorted(files):
        h.update(f"{source_label(file)} {file_digest(file)}".encode() + b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class Usage:
    """What one sub-folder of the cache holds."""

    kind: str
    path: Path
    files: int
    bytes: int


def describe() -> list[Usage]:
    """The sub-folders of the cache folder with their number of files and bytes."""
    rows = []
    for kind in KINDS:
        path = cache_root() / kind
        files = size = 0
        if path.is_dir():
            for root, _, names in os.walk(path):
                for name in names:
                    try:
                        size += os.lstat(os.path.join(root, name)).st_size
                        files += 1
                    except OSError:
                        pass
        rows.append(Usage(kind, path, files, size))
    return rows


def clear() -> list[Usage]:
    """Remove every sub-folder of the cache folder (only those of :data:`KINDS`: the
    folder may be shared with other files); what was removed. OutputError if a folder
    cannot be removed."""
    removed = describe()
    for usage in removed:
        if usage.path.is_symlink() or usage.path.is_file():
            raise OutputError(f"{usage.path} is not a folder of drake_jump's cache")
        try:
            shutil.rmtree(usage.path)
        except FileNotFoundError:
            pass
        except OSError as err:
            raise OutputError(f"cannot remove {usage.path}: {err.strerror or err}") from None
    return removed
