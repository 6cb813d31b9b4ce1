"""``drake-jump study SWEEP``: load a sweep, check its outputs, run it, print the
tornado's rows and where the folder is."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, TextIO

from drake_jump.studies.options import StudyOptions
from drake_jump.studies.sweep.definition import DEFAULT_MAX_POINTS, Sweep, load_sweep
from drake_jump.studies.sweep.outcome import SweepOutcome
from drake_jump.studies.sweep.run import check_folder, run_sweep
from drake_jump.studies.sweep.store import COLUMNS, STORE_NAME
from drake_jump.studies.sweep.tables import tornado_table
from drake_jump.util.errors import InputError
from drake_jump.util.files import check_distinct, check_output_file, emit_json, resolved


def sweep_command(
    name_or_path: str | Path | Sweep,
    out: str | Path | None = None,
    *,
    json: str | Path | None = None,
    stream: TextIO | None = None,
    max_points: int = DEFAULT_MAX_POINTS,
    **run: Any,
) -> SweepOutcome:
    """``drake-jump study SWEEP``: compute the missing points of a sweep into
    ``OUT/sweep.sqlite`` (default ``results/NAME``), write its tables and figures, print
    the tornado's top rows and where the folder is. ``run``: as for a study (the
    keywords of :meth:`StudyOptions.for_command`; a sweep draws no animation); a sweep
    of more than ``max_points`` points is refused, and the count is announced on
    stderr."""
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise InputError(f"--max-points: must be a whole number >= 1, got {max_points!r}")
    options = StudyOptions.for_command(**run)
    sweep = (
        name_or_path
        if isinstance(name_or_path, Sweep)
        else load_sweep(name_or_path, max_points=max_points)
    )
    if sweep.point_count > max_points:  # a Sweep given as such
        raise InputError(
            f"sweep {sweep.name!r}: {sweep.point_count} points, more than the {max_points} "
            f"allowed; give --max-points {sweep.point_count} to run them all"
        )
    options.settings_for(sweep)
    folder = Path(out) if out is not None else Path("results") / sweep.name
    if json is not None:
        check_output_file(json, "--json")
    inputs = [("the sweep file", sweep.source), ("the sweep's model", sweep.parameters.source)]
    check_distinct(
        [("--out", folder), ("--json", json)],
        [(what, path) for what, path in inputs if path and os.path.isfile(path)],
    )
    check_folder(resolved(folder), make_parent=out is None)  # the default results/ is made
    outcome = run_sweep(sweep, folder, options)
    if json is not None:
        emit_json(
            [{k: r[k] for k in COLUMNS if k != "provenance"} for r in outcome.rows],
            json,
            recover_in=folder,
        )
    if str(json) != "-":
        stream = stream if stream is not None else sys.stdout
        stream.write(
            f"{len(outcome.rows)} points ({outcome.computed} computed now, the rest from the "
            f"store) in {outcome.wall_time_s:.1f} s\n"
        )
        table = tornado_table(outcome)
        if table is not None:
            stream.write(table.markdown() + "\n")
        stream.write(
            f"sweep folder: {folder}  (open {folder / 'index.html'}; store {folder / STORE_NAME})\n"
        )
    return outcome


__all__ = ["sweep_command"]
