"""A sweep's store, ``OUT/sweep.sqlite``, and the lock of its folder.

Each point becomes one row of the ``points`` table as soon as its optimisation
finishes, in one transaction (SQLite from the standard library: a file anyone can query
with ``sqlite3`` or pandas, atomic and durable per row, WAL mode so readers never block
the writer; one writer, the run, writes rows as the workers' results arrive, so workers
need no access to the file and a Dask worker on another machine needs no shared disk).
The ``meta`` table holds the sweep definition and its digest (every point's id and key):
a store written by a different definition is refused in one line, and nothing is
touched. Rows are inserted, never replaced; ``run`` says which run computed each (the
``runs`` table: when, where, how many points).
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sqlite3
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import quote

from drake_jump.control.registry import control_from_dict
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.sweep.definition import Point, Sweep
from drake_jump.studies.sweep.plan import Plan
from drake_jump.util.errors import InputError, OutputError
from drake_jump.util.records import provenance
from drake_jump.util.version import __version__

STORE_NAME = "sweep.sqlite"
"""The result store in a sweep's folder (also what marks a folder as a sweep's)."""
LOCK_NAME = ".sweep.lock"
"""The lock file of a sweep's folder, held by the run computing it."""
SCHEMA_VERSION = 1

_COLUMNS = (
    ("id", "TEXT PRIMARY KEY"),
    ("key", "TEXT NOT NULL"),
    ("kind", "TEXT NOT NULL"),
    ("grid", "TEXT"),
    ("property", "TEXT"),
    ("target", "TEXT"),
    ("factor", "REAL"),
    ("coords", "TEXT"),
    ("manipulations", "TEXT"),
    ("status", "TEXT NOT NULL"),
    ("error", "TEXT"),
    ("apex_m", "REAL"),
    ("apex_optimizer_m", "REAL"),
    ("fixed_apex_m", "REAL"),
    ("total_work_J", "REAL"),
    ("fixed_total_work_J", "REAL"),
    ("efficacy", "REAL"),
    ("fixed_efficacy", "REAL"),
    ("takeoff_time_s", "REAL"),
    *((f"switch_{m}_s", "REAL") for m in MUSCLE_NAMES),
    ("evaluations", "INTEGER"),
    ("optimizer_status", "TEXT"),
    ("wall_time_s", "REAL"),
    ("worker", "TEXT"),
    ("run", "INTEGER"),
    ("finished", "TEXT"),
    ("control", "TEXT"),
    ("provenance", "TEXT"),
)
COLUMNS: tuple[str, ...] = tuple(c for c, _ in _COLUMNS)
"""The columns of the ``points`` table, one row per point."""


def _definition_hash(path: Path) -> tuple[Any, ...] | None:
    """The ``definition_hash`` row of the store ``path`` (None: none), read without
    making anything beside it: as an immutable file when it has no ``-wal`` (then all of
    it is in the main file), else read-only (its ``-wal`` is there already; a ``-shm``
    that reading made is removed again). InputError if it is no SQLite store of ours."""
    wal, shm = Path(f"{path}-wal"), Path(f"{path}-shm")
    had_shm = shm.exists()
    how = "mode=ro" if wal.exists() else "immutable=1"
    check = sqlite3.connect(f"file:{quote(str(path))}?{how}", uri=True)
    try:
        return check.execute("SELECT value FROM meta WHERE name='definition_hash'").fetchone()
    except sqlite3.DatabaseError as err:
        raise InputError(f"{path}: not a sweep store ({err})") from None
    finally:
        check.close()
        if not had_shm and how == "mode=ro":
            shm.unlink(missing_ok=True)


class Store:
    """The sweep's SQLite file: ``meta`` (definition), ``runs``, ``points`` (one row each)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.db = sqlite3.connect(path, timeout=30.0, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")

    @classmethod
    def open(cls, path: Path, plan: Plan, sweep_json: Mapping[str, Any]) -> Store:
        """Open (or create) the store of ``plan``; InputError if it belongs to another
        definition (the file is then left as it was)."""
        existed = path.exists()
        if existed:
            row = _definition_hash(path)
            if row is None or row[0] != plan.definition_hash:
                raise InputError(
                    f"{path}: written by a different sweep definition (other points, model, "
                    "optimiser settings or seed); choose another --out or remove the store"
                )
        store = cls(path)
        if not existed:
            store._create(plan, sweep_json)
        return store

    def _create(self, plan: Plan, sweep_json: Mapping[str, Any]) -> None:
        columns = ", ".join(f"{c} {t}" for c, t in _COLUMNS)
        with self.transaction():
            self.db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT)")
            self.db.execute(
                "CREATE TABLE runs (run INTEGER PRIMARY KEY, started TEXT, host TEXT, pid "
                "INTEGER, backend TEXT, command TEXT, missing INTEGER, computed INTEGER, "
                "wall_time_s REAL)"
            )
            self.db.execute(f"CREATE TABLE points ({columns})")
            meta = {
                "schema_version": str(SCHEMA_VERSION),
                "definition_hash": plan.definition_hash,
                "definition": json.dumps(sweep_json, sort_keys=True),
                "points": json.dumps(plan.keys),
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "version": __version__,
            }
            self.db.executemany("INSERT INTO meta VALUES (?, ?)", list(meta.items()))

    def transaction(self):
        return _Transaction(self.db)

    def done(self) -> set[str]:
        return {r[0] for r in self.db.execute("SELECT id FROM points")}

    def rows(self) -> list[dict[str, Any]]:
        cursor = self.db.execute(f"SELECT {', '.join(COLUMNS)} FROM points")
        return [dict(zip(COLUMNS, r, strict=True)) for r in cursor]

    def start_run(self, backend: str, command: str, missing: int) -> int:
        with self.transaction():
            cur = self.db.execute(
                "INSERT INTO runs (started, host, pid, backend, command, missing, computed) "
                "VALUES (?, ?, ?, ?, ?, ?, 0)",
                (
                    time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    socket.gethostname(),
                    os.getpid(),
                    backend,
                    command,
                    missing,
                ),
            )
        return int(cur.lastrowid)

    def finish_run(self, run: int, wall_time_s: float) -> None:
        with self.transaction():
            self.db.execute("UPDATE runs SET wall_time_s = ? WHERE run = ?", (wall_time_s, run))

    def runs(self) -> list[dict[str, Any]]:
        keys = ("run", "started", "host", "backend", "missing", "computed", "wall_time_s")
        cursor = self.db.execute(f"SELECT {', '.join(keys)} FROM runs ORDER BY run")
        return [dict(zip(keys, r, strict=True)) for r in cursor]

    def insert(self, rows: Sequence[Mapping[str, Any]], run: int) -> None:
        """Insert the rows of one result (every point of one key) in one transaction;
        a row already there is an error, never replaced."""
        marks = ", ".join("?" for _ in COLUMNS)
        try:
            with self.transaction():
                self.db.executemany(
                    f"INSERT INTO points ({', '.join(COLUMNS)}) VALUES ({marks})",
                    [tuple(r.get(c) for c in COLUMNS) for r in rows],
                )
                self.db.execute(
                    "UPDATE runs SET computed = computed + ? WHERE run = ?", (len(rows), run)
                )
        except sqlite3.OperationalError as err:  # e.g. the disk is full
            try:
                kept = f"the {len(self.done())} points stored before are kept"
            except sqlite3.Error:
                kept = "the points stored before are kept"
            raise OutputError(
                f"{self.path}: cannot store the result of {rows[0].get('id') if rows else '?'} "
                f"({err}); {kept}, and a rerun computes the rest"
            ) from None

    def close(self) -> None:
        self.db.close()


class _Transaction:
    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.db.execute("COMMIT")
        elif self.db.in_transaction:  # SQLite rolls back itself, e.g. on a full disk
            self.db.execute("ROLLBACK")


def read_store(path: str | Path) -> list[dict[str, Any]]:
    """Every row of a sweep store (column name -> value), for queries from Python."""
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        cursor = db.execute(f"SELECT {', '.join(COLUMNS)} FROM points ORDER BY rowid")
        return [dict(zip(COLUMNS, r, strict=True)) for r in cursor]
    finally:
        db.close()


def point_rows(
    points: Sequence[Point], result: Mapping[str, Any], run: int, command: str, sweep: Sweep
) -> list[dict[str, Any]]:
    """The store's rows of the points of one result."""
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    out = []
    for p in points:
        row: dict[str, Any] = {
            "id": p.id,
            "key": result["key"],
            "kind": p.kind,
            "grid": p.grid or None,
            "property": p.property or None,
            "target": p.target or None,
            "factor": p.coords[0][1] if p.kind == "tornado" else None,
            "coords": json.dumps(dict(p.coords)),
            "manipulations": json.dumps([*sweep.manipulations, *p.manipulations]),
            "run": run,
            "finished": now,
            "worker": result.get("worker"),
            "provenance": json.dumps(
                provenance(sweep.base_model, [*sweep.manipulations, *p.manipulations], command)
            ),
        }
        if "error" in result:
            row.update(status="invalid", error=result["error"])
        else:
            s = result.get("summary", {})
            fixed = result.get("fixed", {})
            times = control_from_dict(result["control"], "optimum").switch_on_times
            row.update(
                status="ok" if "summary" in result else "invalid",
                error=result.get("summary_error") or result.get("fixed_error"),
                apex_m=s.get("apex_height_m"),
                apex_optimizer_m=result["apex_height_m"],
                fixed_apex_m=fixed.get("apex_height_m"),
                total_work_J=s.get("total_mtc_work_J"),
                fixed_total_work_J=fixed.get("total_mtc_work_J"),
                efficacy=s.get("efficacy_ratio"),
                fixed_efficacy=fixed.get("efficacy_ratio"),
                takeoff_time_s=s.get("takeoff_time_s"),
                evaluations=result["evaluations"],
                optimizer_status=result["status"],
                wall_time_s=result["wall_time_s"],
                control=json.dumps(result["control"]),
                **{f"switch_{m}_s": float(t) for m, t in zip(MUSCLE_NAMES, times, strict=True)},
            )
        out.append(row)
    return out


def stored_control(store: Store, point_id: str) -> dict[str, Any] | None:
    row = store.db.execute("SELECT control FROM points WHERE id = ?", (point_id,)).fetchone()
    return None if row is None or row[0] is None else json.loads(row[0])


@contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold the sweep folder's lock (one run computes a sweep at a time); InputError if
    another run holds it. The kernel drops the lock of a killed run."""
    with open(out / LOCK_NAME, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(
                f"{out}: another run is computing this sweep now (it holds {LOCK_NAME}); "
                "wait for it or stop it"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


__all__ = [
    "COLUMNS",
    "LOCK_NAME",
    "SCHEMA_VERSION",
    "STORE_NAME",
    "Store",
    "folder_lock",
    "point_rows",
    "read_store",
    "stored_control",
]
