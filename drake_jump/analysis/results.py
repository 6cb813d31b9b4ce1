"""Result files: the JSON of one jump, written and read back.

A *result file* is the JSON that ``drake-jump simulate --json`` (and ``drake-jump
optimize``) write, one format for every stimulation family: the summary keys of a jump
at the top level, its ``parameters`` (the full parameter set), ``initial_state``,
``control`` (the stimulation, with its ``family``:
:func:`~drake_jump.control.registry.control_from_dict` reads it back) and
``provenance``. Such files hold no time series, so :func:`load_result` re-runs the
simulation from those inputs; a file written by :func:`save_result` also holds the time
series (``time_series``) and is used as it is. Files written before controls carried
their family still load: a squat jump's ``switch_times_s`` and ``ramp_rate_per_s`` are
its switch-time control, and a countermovement control without ``family`` is
recognised by its keys.
"""

from __future__ import annotations

import dataclasses
import json
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.analysis.bookkeeping import cached_model
from drake_jump.control.base import Control
from drake_jump.control.registry import CONTROL_KEY, SWITCH_TIME_KEYS, record_control
from drake_jump.model.equilibrium import InitialState
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.simulation import simulate
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.files import atomic_write_text, to_jsonable
from drake_jump.util.version import __version__

REQUIRED_KEYS: tuple[str, ...] = ("model", "parameters", "initial_state", "provenance")
"""Keys every result file must have: what is needed to re-run the jump, and its origin
(besides its control: ``control``, or :data:`SWITCH_TIME_KEYS` in older files)."""


MAX_RESULT_BYTES = 256 << 20
"""Largest result file read, bytes: a result with its time series is a few MB; a device
such as /dev/zero, or a file beyond this, is refused before it fills the memory."""
TIME_SERIES_KEY = "time_series"

TIME_SERIES_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(SimulationResult) if f.type == "np.ndarray"
)
"""The array fields of a SimulationResult that :func:`save_result` stores."""

OPTIONAL_TIME_SERIES_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(SimulationResult) if f.type == "np.ndarray | None"
)
"""Array fields that may be None (e.g. the heel contact's); stored when present."""


@dataclass
class LoadedResult:
    """A result read from a file: the jump, and how it was obtained."""

    result: SimulationResult
    path: str
    rerun: bool
    """True if the simulation was re-run from the file's inputs (no stored time series)."""
    stored: dict[str, Any] = field(default_factory=dict)
    """The file's top-level keys other than parameters and time series (its summary)."""

    @property
    def apex_difference_m(self) -> float | None:
        """Re-run apex minus the apex stored in the file, m (None if none stored)."""
        stored = self.stored.get("apex_height_m")
        if not isinstance(stored, (int, float)) or isinstance(stored, bool):
            return None
        return float(self.result.summary["apex_height_m"]) - float(stored)


def _version_tuple(text: Any) -> tuple[int, ...] | None:
    match = re.match(r"^(\d+)\.(\d+)", str(text))
    return (int(match.group(1)), int(match.group(2))) if match else None


def check_record(record: Any, where: str) -> None:
    """Raise InputError (one line, starting with ``where``) unless ``record`` is a
    drake_jump result of a compatible version with every key of :data:`REQUIRED_KEYS`."""
    if not isinstance(record, dict):
        raise InputError(f"{where}: not a drake_jump result (expected a JSON object)")
    provenance = record.get("provenance")
    if not isinstance(provenance, dict) or provenance.get("package") != "drake_jump":
        raise InputError(f"{where}: not a drake_jump result (no drake_jump provenance)")
    theirs, ours = _version_tuple(provenance.get("version")), _version_tuple(__version__)
    if theirs is None or ours is None or theirs[0] != ours[0]:
        raise InputError(
            f"{where}: written by drake_jump {provenance.get('version')!r}, incompatible "
            f"with this version {__version__}"
        )
    missing = [key for key in REQUIRED_KEYS if key not in record]
    if CONTROL_KEY not in record:
        missing += [key for key in SWITCH_TIME_KEYS if key not in record]
    if missing:
        raise InputError(
            f"{where}: incompatible result file (missing {', '.join(map(repr, missing))})"
        )


def result_from_record(record: Any, where: str = "result") -> LoadedResult:
    """The jump of a result record (the parsed JSON of a result file).

    With stored time series they are used as they are; otherwise the simulation is
    re-run on the record's parameter set (on the model a jump of its control's family
    starts from) from its initial state with its control. Every problem raises a
    one-line DrakeJumpError starting with ``where``.
    """
    check_record(record, where)
    try:
        control = record_control(record)
        model = cached_model(
            record["parameters"], _manipulations(record), where=f"{where}: parameters"
        ).for_control(control)
        init = InitialState.from_mapping(record["initial_state"], where="initial_state")
        stored = {k: v for k, v in record.items() if k not in ("parameters", TIME_SERIES_KEY)}
        if TIME_SERIES_KEY in record:
            result = _result_from_time_series(record, model, control, init)
            return LoadedResult(result, where, False, stored)
        result = simulate(model, control, initial_state=init)
    except DrakeJumpError as err:
        message = str(err)
        if not message.startswith(where):
            message = f"{where}: {message}"
        raise type(err)(message) from None
    return LoadedResult(result, where, True, stored)


def _manipulations(record: dict) -> tuple[str, ...]:
    value = record.get("manipulations", record["provenance"].get("manipulations", []))
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError("manipulations: expected a list of names")
    return tuple(value)


def _result_from_time_series(
    record: dict, model: Model, control: Control, init: InitialState
) -> SimulationResult:
    series = record[TIME_SERIES_KEY]
    if not isinstance(series, dict):
        raise InputError(f"{TIME_SERIES_KEY}: expected a mapping of arrays")
    missing = [name for name in TIME_SERIES_FIELDS if name not in series]
    if missing:
        raise InputError(f"{TIME_SERIES_KEY}: missing {', '.join(missing)}")
    arrays = {}
    for name in (*TIME_SERIES_FIELDS, *(f for f in OPTIONAL_TIME_SERIES_FIELDS if f in series)):
        try:
            arrays[name] = np.asarray(series[name], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{TIME_SERIES_KEY}.{name}: not an array of numbers") from None
    n = len(arrays["time"])
    if n < 2 or any(len(a) != n for a in arrays.values()):
        raise InputError(f"{TIME_SERIES_KEY}: arrays must have one row per sample (>= 2)")
    summary = {
        k: v for k, v in record.items() if k not in ("parameters", "provenance", TIME_SERIES_KEY)
    }
    return SimulationResult(
        model=model.name,
        control=control,
        took_off=bool(record.get("took_off", True)),
        initial_state=init,
        total_mass=model.total_mass,
        parameters=model.parameters.to_dict(),
        manipulations=model.manipulations,
        summary=summary,
        **arrays,
    )


def load_result(path: str | Path) -> LoadedResult:
    """Read a result file (see the module docstring); one-line InputError if it is
    missing, unreadable, not valid JSON (e.g. truncated) or not a compatible result."""
    path = Path(path)
    try:
        exists = path.exists()
        mode = path.stat().st_mode if exists else 0
    except OSError as err:
        raise InputError(
            f"{path}: cannot look up the result file ({err.strerror or err})"
        ) from None
    if not exists:
        raise InputError(f"{path}: result file does not exist")
    if stat.S_ISDIR(mode):
        raise InputError(f"{path}: is a folder, expected a result file (JSON)")
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):  # /dev/zero would never end
        raise InputError(f"{path}: is a device, expected a result file (JSON)")
    try:
        with path.open("rb") as stream:  # a pipe is fine, to the limit
            data = stream.read(MAX_RESULT_BYTES + 1)
        if len(data) > MAX_RESULT_BYTES:
            raise InputError(f"{path}: larger than {MAX_RESULT_BYTES >> 20} MB, not a result file")
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read result file: {err}") from None
    try:
        record = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(
            f"{path}: not valid JSON ({err.msg} at line {err.lineno}, column {err.colno}; "
            "truncated?)"
        ) from None
    return result_from_record(record, where=str(path))


def result_record(
    result: SimulationResult, command: str | None = None, time_series: bool = True
) -> dict[str, Any]:
    """``result.record()``, with the time series of :data:`TIME_SERIES_FIELDS` when
    ``time_series`` (so that a report need not re-run the simulation)."""
    record = result.record(command)
    if time_series:
        series = {name: getattr(result, name) for name in TIME_SERIES_FIELDS}
        for name in OPTIONAL_TIME_SERIES_FIELDS:
            if getattr(result, name) is not None:
                series[name] = getattr(result, name)
        record[TIME_SERIES_KEY] = series
    return record


def save_result(
    result: SimulationResult,
    path: str | Path,
    command: str | None = None,
    time_series: bool = True,
) -> Path:
    """Write :func:`result_record` as JSON to ``path`` (atomically); the path."""
    atomic_write_text(path, json.dumps(to_jsonable(result_record(result, command, time_series))))
    return Path(path)


__all__ = [
    "MAX_RESULT_BYTES",
    "OPTIONAL_TIME_SERIES_FIELDS",
    "REQUIRED_KEYS",
    "TIME_SERIES_FIELDS",
    "TIME_SERIES_KEY",
    "LoadedResult",
    "check_record",
    "load_result",
    "result_from_record",
    "result_record",
    "save_result",
]
