"""Sensitivity sweeps: which property matters, with the control re-optimised.

Bobbert & van Soest (1994) changed one property at a time and re-optimised the
control by hand. A *sweep* is a study whose points are generated: one at a time
(``tornado``: each chosen MTC and property at chosen factors) and over grids of two
or three properties, every point optimised as a whole (one task of the job pipeline,
:mod:`drake_jump.studies.jobs`) and also simulated with the reference's optimal
control. A sweep is a study file with a ``sweep:`` section instead of ``conditions``,
run by ``drake-jump study FILE``::

    name: sensitivity
    model: revised                        # as in a study file
    manipulations: []                     # applied to every point, first
    optimizer: {max_evaluations: 5000}    # as in a study file; and ``fast``
    sweep:
      factors: [0.8, 0.9, 1.1, 1.2]       # default factors of the tornado blocks
      tornado:                            # one property of one target at a time
        - {properties: [fmax, lce_opt, se_strain], muscles: ALL}
        - {property: mass, segments: [hat], factors: [0.9, 1.1]}
        - {property: hatze_rate}          # a property of the whole model
      grids:                              # every combination, re-optimised
        - name: vas-gas-fmax
          axes:                           # two or three
            - {property: fmax, muscles: VAS, factors: [0.8, 0.9, 1.0, 1.1, 1.2]}
            - {property: fmax, muscles: GAS, factors: [0.8, 0.9, 1.0, 1.1, 1.2]}

One module per job, each importing only those above it in this list:

- :mod:`~drake_jump.studies.sweep.definition`: the properties, axes, grids and points,
  and the reading of a sweep file.
- :mod:`~drake_jump.studies.sweep.plan`: every point's key and task.
- :mod:`~drake_jump.studies.sweep.store`: the SQLite store (one row per point, written
  as it finishes) and the folder's lock.
- :mod:`~drake_jump.studies.sweep.outcome`: what a run holds once every point is in.
- :mod:`~drake_jump.studies.sweep.tables`: the folder's tables, from the rows alone.
- :mod:`~drake_jump.studies.sweep.folder`: the folder's files and its index page.
- :mod:`~drake_jump.studies.sweep.run`: a run (resumed after a kill from the store).
- :mod:`~drake_jump.studies.sweep.command`: ``drake-jump study SWEEP``.
"""

from __future__ import annotations

from drake_jump.studies.sweep.command import sweep_command
from drake_jump.studies.sweep.definition import (
    BUILTIN_SWEEPS,
    DEFAULT_MAX_POINTS,
    PROPERTIES,
    REFERENCE,
    Axis,
    Grid,
    Point,
    Property,
    Sweep,
    builtin_sweep_path,
    is_sweep,
    load_sweep,
    sweep_from_dict,
)
from drake_jump.studies.sweep.folder import SECTIONS, Section, write_sweep_folder
from drake_jump.studies.sweep.outcome import SweepOutcome
from drake_jump.studies.sweep.plan import Plan, PointTask, plan, point_task
from drake_jump.studies.sweep.run import check_folder, run_sweep
from drake_jump.studies.sweep.store import (
    COLUMNS,
    LOCK_NAME,
    SCHEMA_VERSION,
    STORE_NAME,
    Store,
    read_store,
)
from drake_jump.studies.sweep.tables import grid_data, tornado_entries

__all__ = [
    "BUILTIN_SWEEPS",
    "COLUMNS",
    "DEFAULT_MAX_POINTS",
    "LOCK_NAME",
    "PROPERTIES",
    "REFERENCE",
    "SCHEMA_VERSION",
    "SECTIONS",
    "STORE_NAME",
    "Axis",
    "Grid",
    "Plan",
    "Point",
    "PointTask",
    "Property",
    "Section",
    "Store",
    "Sweep",
    "SweepOutcome",
    "builtin_sweep_path",
    "check_folder",
    "grid_data",
    "is_sweep",
    "load_sweep",
    "plan",
    "point_task",
    "read_store",
    "run_sweep",
    "sweep_command",
    "sweep_from_dict",
    "tornado_entries",
    "write_sweep_folder",
]
