"""Running a sweep: check its folder, compute the points missing from its store (each
stored as it finishes, by the one job pipeline of :mod:`drake_jump.studies.jobs`), then
write the folder from the store.

Run again after a kill (SIGKILL included), a sweep computes only the points missing
from the store; a stored point is never computed again. The reference is computed
first: every other point also simulates the reference's optimal control on its model.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from drake_jump.studies.jobs import dask_client, executor, run_jobs, warm_up
from drake_jump.studies.options import StudyOptions
from drake_jump.studies.sweep.definition import REFERENCE, Sweep
from drake_jump.studies.sweep.folder import write_sweep_folder
from drake_jump.studies.sweep.outcome import SweepOutcome
from drake_jump.studies.sweep.plan import Plan, PointTask, plan, point_task
from drake_jump.studies.sweep.store import (
    LOCK_NAME,
    STORE_NAME,
    Store,
    folder_lock,
    point_rows,
    stored_control,
)
from drake_jump.util.errors import InputError
from drake_jump.util.files import check_path_length, resolved


def run_sweep(
    sweep: Sweep, out_dir: str | Path, options: StudyOptions | None = None
) -> SweepOutcome:
    """Compute the points of ``sweep`` missing from ``OUT/sweep.sqlite`` (each stored
    as it finishes), then write the tables and figures of ``OUT`` from the store."""
    options = options if options is not None else StudyOptions()
    start = time.perf_counter()
    out = resolved(out_dir)
    settings = options.settings_for(sweep)
    the_plan = plan(sweep, settings)
    command = options.command if options.command is not None else " ".join(sys.argv)
    check_folder(out)
    store_path = out / STORE_NAME
    sweep_json = {
        "name": sweep.name,
        "model": sweep.base_model,
        "manipulations": list(sweep.manipulations),
        "sweep": sweep.definition,
        "optimizer": settings.describe() | {"max_evaluations": settings.max_evaluations},
    }
    if store_path.exists():
        Store.open(store_path, the_plan, sweep_json).close()  # a foreign store: nothing made
    out.mkdir(exist_ok=True)
    with folder_lock(out):
        store = Store.open(store_path, the_plan, sweep_json)
        try:
            # announced once every check has passed (an error stays one line)
            print(f"sweep {sweep.name}: {sweep.point_count} points", file=sys.stderr)
            computed = _compute(the_plan, store, options, command)
            rows = store.rows()
            runs = store.runs()
        finally:
            store.close()
        order = {p.id: k for k, p in enumerate(the_plan.points)}
        rows.sort(key=lambda r: order.get(r["id"], len(order)))
        outcome = SweepOutcome(sweep, rows, out, computed, time.perf_counter() - start, runs)
        write_sweep_folder(outcome, options)
    return outcome


def check_folder(out: Path, make_parent: bool = False) -> None:
    """That ``out`` can be the sweep's folder (``make_parent``: its parent, the default
    ``results/``, is made if missing; a missing parent is otherwise an InputError)."""
    check_path_length(out, "the sweep folder")
    if os.path.lexists(out) and not out.is_dir():  # a file, a dangling link, a loop
        raise InputError(f"{out}: exists and is not a folder")
    ours = (LOCK_NAME, f"{STORE_NAME}-wal", f"{STORE_NAME}-shm")
    others = [p for p in out.iterdir() if p.name not in ours] if out.is_dir() else []
    if others and not (out / STORE_NAME).is_file():
        raise InputError(f"{out}: folder exists and is not a sweep folder; choose another")
    if not out.parent.is_dir():
        if out.parent.exists():
            raise InputError(f"{out.parent}: is not a folder (for the sweep folder)")
        if not make_parent:
            raise InputError(f"{out.parent}: folder does not exist (for the sweep folder)")
        try:
            out.parent.mkdir()
        except OSError as err:
            raise InputError(f"{out.parent}: cannot create folder ({err.strerror})") from None
    if not os.access(out if out.is_dir() else out.parent, os.W_OK):
        raise InputError(f"{out}: not writable (for the sweep folder)")


def _compute(the_plan: Plan, store: Store, options: StudyOptions, command: str) -> int:
    by_key = the_plan.by_key()
    done = store.done()
    missing = {k: [p for p in pts if p.id not in done] for k, pts in by_key.items()}
    missing = {k: pts for k, pts in missing.items() if pts}
    n_missing = sum(len(v) for v in missing.values())
    total = len(the_plan.points)
    scheduler = options.scheduler if missing else None
    with dask_client(scheduler, options.connect_timeout_s) as client:
        backend = (
            f"dask {client.scheduler.address}"
            if client is not None
            else f"{options.workers} processes"
            if options.workers > 1
            else "in-process"
        )
        run = store.start_run(backend, command, n_missing)
        started = time.perf_counter()
        bar = None
        if options.progress:
            bar = tqdm(
                total=total,
                initial=total - n_missing,
                desc=f"sweep {the_plan.sweep.name}",
                unit="point",
                file=sys.stderr,
                dynamic_ncols=True,
                disable=None,
            )
        computed = 0

        def store_result(key: str, result: dict[str, Any]) -> None:
            nonlocal computed
            if key == the_plan.keys[REFERENCE] and "summary" in result:
                result = {**result, "fixed": result["summary"]}  # its control is the reference's
            rows = point_rows(
                missing.pop(key), {**result, "key": key}, run, command, the_plan.sweep
            )
            store.insert(rows, run)
            computed += len(rows)
            if bar is not None:
                bar.update(len(rows))
                apex = rows[0].get("apex_m")
                bar.set_postfix_str(
                    f"{rows[0]['id']}: " + (f"{apex:.4f} m" if apex else rows[0]["status"])
                )

        try:
            for key in [k for k in missing if k in the_plan.invalid]:
                store_result(key, {"error": the_plan.invalid[key]})
            if not missing:
                return computed
            reference_key = the_plan.keys[REFERENCE]
            reference = stored_control(store, REFERENCE)
            first_reference = reference_key in missing
            todo = [k for k in missing if k != reference_key]
            with executor(options.workers, client, len(missing)) as where:
                # one thread per optimisation on workers (a process or a Dask worker thread
                # each); in this process the optimiser's default (a thread per core): the
                # same numbers either way
                threads = 1 if where is not None else None

                def task(key: str, reference: dict[str, Any] | None) -> PointTask:
                    optimisation = replace(the_plan.tasks[key].optimisation, threads=threads)
                    return PointTask(optimisation, reference)

                if where is not None:
                    warm_up(
                        the_plan.tasks[reference_key if first_reference else todo[0]].optimisation
                    )
                if first_reference:  # the reference first: every other point needs its control
                    found = run_jobs(
                        where, point_task, {reference_key: task(reference_key, None)}, store_result
                    )
                    reference = found[reference_key].get("control")
                run_jobs(where, point_task, {k: task(k, reference) for k in todo}, store_result)
        finally:
            store.finish_run(run, time.perf_counter() - started)
            if bar is not None:
                bar.close()
    return computed


__all__ = ["check_folder", "run_sweep"]
