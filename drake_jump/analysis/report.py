"""Reports: result files in, a folder of figures, tables and an index page out.

>>> runs = {"reference": load_result("a.json"), "stronger": load_result("b.json")}
>>> write_report(runs, "report/")          # or: drake-jump report a.json b.json --out report/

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

The report folder (:data:`REPORT_FILES` plus one replay page per condition) is written
into a temporary sibling folder and renamed into place at the end, so it is never
left half-written; an existing folder is replaced only if it is a drake_jump report.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import multiprocessing
import re
import stat
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from drake_jump.analysis.bookkeeping import JumpAnalysis, analyse, cached_model, model_for
from drake_jump.analysis.figures import (
    FIGURE_FORMATS,
    REPLAY_SLOW_MOTION,
    energy_figure,
    muscle_figure,
    replay_meshcat,
    save_figure,
    stick_figure,
    time_series_figure,
    work_figure,
    write_animation,
    write_replay,
)
from drake_jump.analysis.forceplate import (
    ForcePlateTrial,
    JointAngleTrial,
    TrialAnalysis,
    analyse_trial,
    forceplate_figure,
    joint_angle_figure,
    metrics_tables,
    simulated_metrics,
)
from drake_jump.control.base import Control
from drake_jump.control.registry import CONTROL_KEY, SWITCH_TIME_KEYS, record_control
from drake_jump.model.equilibrium import InitialState
from drake_jump.model.params import JOINT_NAMES, MUSCLE_NAMES
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.simulation import simulate
from drake_jump.util.checks import keyed
from drake_jump.util.errors import DrakeJumpError, InputError
from drake_jump.util.files import (
    atomic_write_text,
    build_folder,
    check_folder_destination,
    json_text,
    to_jsonable,
)
from drake_jump.util.pages import markdown_page
from drake_jump.util.tables import csv_table, fmt, markdown_table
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

FIGURES: tuple[str, ...] = ("stick", "muscles", "time_series", "work", "energy")
"""Stems of the figure files (each written in every format of FIGURE_FORMATS)."""

TABLES: tuple[str, ...] = (
    "work.csv",
    "work.md",
    "joint_work.csv",
    "energy.csv",
    "energy.md",
)
ANIMATION = "push_off.gif"
INDEX_FILES: tuple[str, ...] = ("index.html", "index.md")
MANIFEST = "report.json"
"""Machine-readable contents of the report; also marks the folder as a drake_jump report."""

REPORT_FILES: tuple[str, ...] = (
    *INDEX_FILES,
    MANIFEST,
    *TABLES,
    *(f"{stem}.{fmt}" for stem in FIGURES for fmt in FIGURE_FORMATS),
    ANIMATION,
)
"""Every file of a full report except the per-condition replays (``replay_NAME.html``)."""

WORK_QUANTITIES: tuple[tuple[str, str, str], ...] = tuple(
    (f"{element}_{part}" if part != "total" else f"{element}_work", element, part)
    for element in ("mtc", "ce", "se")
    for part in ("total", "positive", "negative")
)
"""Rows of work.csv per condition: (quantity, element, part)."""

ENERGY_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("apex_height_m", "apex height (m)", "{:.4f}"),
    ("initial_cm_height_m", "initial CM height (m)", "{:.4f}"),
    ("rise_m", "rise (m)", "{:.4f}"),
    ("takeoff_time_s", "take-off time (s)", "{:.4f}"),
    ("effective_energy_gain_J", "effective energy gain (J)", "{:.1f}"),
    ("cm_horizontal_kinetic_energy_J", "horizontal CM KE (J)", "{:.2f}"),
    ("rotational_energy_J", "rotational energy (J)", "{:.1f}"),
    ("relative_motion_energy_J", "relative segment motion (J)", "{:.1f}"),
    ("total_mtc_work_J", "total MTC work (J)", "{:.1f}"),
    ("efficacy_ratio", "efficacy", "{:.4f}"),
    ("energy_balance_residual_J", "energy-balance residual (J)", "{:.2g}"),
    ("energy_balance_residual_fraction", "residual / work", "{:.2g}"),
)
"""Columns of energy.csv / energy.md: (key of JumpAnalysis.takeoff_numbers, label, format)."""


# ----------------------------------------------------------------------------- result files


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


# ----------------------------------------------------------------------------- tables


def _per_name(values: Mapping[str, float], names: Sequence[str]) -> list[float]:
    row = [float(values[n]) for n in names]
    return row + [float(sum(row))]


def work_tables(analyses: Mapping[str, JumpAnalysis]) -> dict[str, str]:
    """work.csv, work.md and joint_work.csv: work at take-off per condition (J).

    work.csv has one row per condition and quantity of :data:`WORK_QUANTITIES` (MTC,
    CE and SE work, each total, positive and negative), MTCs as columns and a total;
    work.md shows the same as tables like Table 1 of Bobbert (2009), one per quantity.
    """
    header = ["condition", "quantity", *MUSCLE_NAMES, "total"]
    rows, md = [], ["# Work at take-off (J, both legs)\n"]
    titles = {"total": "", "positive": ", positive part", "negative": ", negative part"}
    per_quantity: dict[str, list] = {q: [] for q, _, _ in WORK_QUANTITIES}
    for name, a in analyses.items():
        for quantity, element, part in WORK_QUANTITIES:
            values = _per_name(getattr(a.work, element).at_takeoff(part), MUSCLE_NAMES)
            rows.append([name, quantity, *values])
            per_quantity[quantity].append([name, *(fmt(v) for v in values)])
    for quantity, element, part in WORK_QUANTITIES:
        md.append(f"\n## {element.upper()} work{titles[part]}\n\n")
        md.append(markdown_table(["condition", *MUSCLE_NAMES, "total"], per_quantity[quantity]))
    joint_rows, joint_md = [], []
    for name, a in analyses.items():
        for part in ("total", "positive", "negative"):
            values = _per_name(a.work.joint.at_takeoff(part), JOINT_NAMES)
            quantity = "joint_work" if part == "total" else f"joint_{part}"
            joint_rows.append([name, quantity, *values])
            if part == "total":
                joint_md.append([name, *(fmt(v) for v in values)])
    md.append("\n## Joint work (joint moment x angular velocity)\n\n")
    md.append(markdown_table(["condition", *JOINT_NAMES, "total"], joint_md))
    return {
        "work.csv": csv_table(header, rows),
        "work.md": "".join(md),
        "joint_work.csv": csv_table(["condition", "quantity", *JOINT_NAMES, "total"], joint_rows),
    }


def energy_tables(analyses: Mapping[str, JumpAnalysis]) -> dict[str, str]:
    """energy.csv and energy.md: jump height, energies at take-off, efficacy and the
    energy-balance residual per condition (columns of :data:`ENERGY_COLUMNS`)."""
    numbers = {name: a.takeoff_numbers() for name, a in analyses.items()}
    keys = [k for k, _, _ in ENERGY_COLUMNS]
    rows = [[name, *(n[k] for k in keys)] for name, n in numbers.items()]
    md_rows = [
        [name, *(fmt(n[k], spec) for k, _, spec in ENERGY_COLUMNS)] for name, n in numbers.items()
    ]
    md = "# Energies at take-off and efficacy\n\n" + markdown_table(
        ["condition", *(label for _, label, _ in ENERGY_COLUMNS)], md_rows
    )
    md += (
        "\nEffective energy = potential energy + vertical kinetic energy of the CM; "
        "efficacy = effective energy gain / total MTC work. The residual is the change of "
        "total mechanical energy minus the total MTC work (zero for an exact simulation).\n"
    )
    return {"energy.csv": csv_table(["condition", *keys], rows), "energy.md": md}


# ----------------------------------------------------------------------------- the report


@dataclass(frozen=True)
class Report:
    """A written report folder."""

    folder: Path
    files: tuple[str, ...]
    """Paths of its files, relative to ``folder``."""
    conditions: tuple[str, ...]

    @property
    def index(self) -> Path:
        return self.folder / "index.html"


def replay_file_name(name: str, taken: set[str] | None = None) -> str:
    """``replay_<name>.html`` with the condition name reduced to safe characters."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "condition"
    candidate, k = f"replay_{slug}.html", 2
    while taken is not None and candidate in taken:
        candidate, k = f"replay_{slug}_{k}.html", k + 1
    return candidate


def _conditions(
    results: Mapping[str, SimulationResult | LoadedResult],
) -> tuple[dict[str, SimulationResult], dict[str, LoadedResult]]:
    if not isinstance(results, Mapping) or not results:
        raise InputError("a report needs at least one condition: {name: result}")
    runs, loaded = {}, {}
    for name, value in results.items():
        if not isinstance(name, str) or not name:
            raise InputError(f"condition names must be non-empty strings, got {name!r}")
        if isinstance(value, LoadedResult):
            runs[name], loaded[name] = value.result, value
        elif isinstance(value, SimulationResult):
            runs[name] = value
        else:
            raise InputError(
                f"condition {name!r}: expected a SimulationResult or LoadedResult, "
                f"got {type(value).__name__}"
            )
    return runs, loaded


def write_report(
    results: Mapping[str, SimulationResult | LoadedResult],
    out_dir: str | Path,
    models: Mapping[str, Model] | None = None,
    title: str = "drake_jump report",
    formats: Sequence[str] = FIGURE_FORMATS,
    animation: bool = True,
    replay: bool = True,
    stick_interval: float | None = None,
    figure_names: Sequence[str] = FIGURES,
    up: tuple[str, str] | None = None,
    measured: Mapping[str, ForcePlateTrial | TrialAnalysis | JointAngleTrial] | None = None,
    workers: int = 1,
) -> Report:
    """Write the report of the conditions ``{name: result}`` into the folder ``out_dir``.

    Files: the figures of :mod:`drake_jump.analysis.figures` (those of :data:`FIGURES` named in
    ``figure_names``, each in every one of ``formats``),
    the push-off animation (``animation``), a Meshcat replay per condition
    (``replay``), the work and energy tables (:func:`work_tables`,
    :func:`energy_tables`), ``report.json`` (all numbers and provenance) and
    ``index.html`` / ``index.md`` showing them. ``models``: the Model of each condition
    if already built (else rebuilt from each result's parameters). ``up``: (title,
    relative path of its folder) of the page this report belongs to (a study's), linked
    from the index pages. ``measured``: force-plate trials ``{name: trial}`` shown beside
    the simulated jumps (:data:`FORCEPLATE_FILES`: the vertical GRF overlaid at take-off,
    both sets of metrics by one method in one table); measured joint angles
    (:class:`~drake_jump.analysis.forceplate.JointAngleTrial`) are overlaid on the
    simulated ones (``joint_angles.*``), aligned at the take-off of the one measured
    force-plate trial if there is one, else at their file's t = 0. ``workers``: with 2
    or more (and where processes can be forked), part of the figures and the animation
    are drawn in a forked process while this one draws the rest (the same files). The
    folder is written next to ``out_dir`` under a temporary name and renamed at the end;
    on any error nothing is left behind and an existing report is kept.
    """
    runs, loaded = _conditions(results)
    formats = tuple(formats)
    unknown = [f for f in formats if f not in ("png", "svg", "pdf")]
    if not formats or unknown:
        raise InputError(f"figure formats: choose from png, svg, pdf; got {list(formats)}")
    chosen = tuple(figure_names)
    if any(name not in FIGURES for name in chosen):
        raise InputError(f"figures: choose from {', '.join(FIGURES)}; got {list(chosen)}")
    models = {
        name: model_for(r, None if models is None else models.get(name)) for name, r in runs.items()
    }
    analyses = {name: analyse(r, models[name]) for name, r in runs.items()}
    trials = {
        name: t if isinstance(t, TrialAnalysis) else analyse_trial(t)
        for name, t in (measured or {}).items()
        if not isinstance(t, JointAngleTrial)
    }
    takeoff = next(iter(trials.values())).metrics.takeoff_time_s if len(trials) == 1 else 0.0
    angles = {
        name: (t, takeoff) for name, t in (measured or {}).items() if isinstance(t, JointAngleTrial)
    }
    out = Path(out_dir).resolve()  # "." or "a/.." name a folder with a parent too
    check_folder_destination(out, MANIFEST, "drake_jump report")
    with build_folder(out) as tmp:
        contents = _Contents(
            runs, loaded, models, analyses, title, formats, animation, replay,
            stick_interval, chosen, up, trials, angles,
        )  # fmt: skip
        files = _write_contents(tmp, contents, workers)
    return Report(out, tuple(files), tuple(runs))


class _Contents(NamedTuple):
    """What a report shows: the arguments of :func:`write_report`, checked and resolved."""

    runs: dict[str, SimulationResult]
    loaded: dict[str, LoadedResult]
    models: dict[str, Model]
    analyses: dict[str, JumpAnalysis]
    title: str
    formats: tuple[str, ...]
    animation: bool
    replay: bool
    stick_interval: float | None
    chosen: tuple[str, ...]
    up: tuple[str, str] | None
    trials: Mapping[str, TrialAnalysis] | None
    angles: Mapping[str, tuple[JointAngleTrial, float]] | None


def _write_contents(folder: Path, contents: _Contents, workers: int = 1) -> list[str]:
    c = contents
    runs, models, formats, chosen = c.runs, c.models, c.formats, c.chosen
    stick_interval, animation = c.stick_interval, c.animation
    files: list[str] = []
    stick_options = {} if stick_interval is None else {"interval": stick_interval}
    makers = {
        "stick": lambda: stick_figure(runs, models, **stick_options),
        "muscles": lambda: muscle_figure(runs, models),
        "time_series": lambda: time_series_figure(runs, models),
        "work": lambda: work_figure(runs, models),
        "energy": lambda: energy_figure(runs, models),
    }
    drawings = [
        _Drawing(
            [f"{stem}.{fmt}" for fmt in formats],
            _FIGURE_COST[stem],
            lambda stem=stem: save_figure(makers[stem](), folder / stem, formats),
        )
        for stem in FIGURES
        if stem in chosen
    ]
    if animation:
        drawings.append(
            _Drawing(
                [ANIMATION],
                _FIGURE_COST[ANIMATION],
                lambda: write_animation(runs, folder / ANIMATION, models),
            )
        )
    for drawing in drawings:
        files += drawing.files
    with _drawn(drawings, workers):
        _write_rest(folder, files, contents)
    return files


@dataclass(frozen=True)
class _Drawing:
    """A figure (or the animation) of a report: its files, its relative cost, and what
    draws and writes them."""

    files: list[str]
    cost: float
    draw: Callable[[], Any]


_FIGURE_COST = {
    "stick": 0.5,
    "muscles": 1.15,
    "time_series": 0.9,
    "work": 0.3,
    "energy": 0.35,
    ANIMATION: 1.05,
}
"""CPU seconds of making and writing a report's figures (PNG and SVG) and its animation,
3 conditions: how :func:`_drawn` shares them between two processes."""
_REST_COST = 0.35
"""The same for the rest of a report (its replays, tables and pages)."""


def _can_fork() -> bool:
    """Whether a process may be forked here: a platform with ``fork`` and no other thread
    (one holding a lock at the fork would leave it locked in the child)."""
    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def _draw_all(drawings: Sequence[_Drawing]) -> None:
    for drawing in drawings:
        with _collector_paused():
            drawing.draw()


@contextmanager
def _collector_paused():
    """Python's cyclic garbage collector paused (if it runs) in the body.

    A figure is some hundred thousand linked matplotlib objects, made and drawn at once:
    the collections their allocation triggers walk all the objects of the process (a
    study's: some 200 000) again and again, about a tenth of a report's drawing time. Paused
    while one figure is made and written, the figure's garbage is collected by the next
    collection after it, in one pass."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _child_runs(work: Callable[[], Any]) -> None:
    try:
        work()
    except BaseException:  # noqa: BLE001 - the parent runs it again and reports the error
        sys.exit(1)


@contextmanager
def forked(work: Callable[[], Any], enabled: bool = True):
    """Run ``work`` (which only writes files) in a forked process while the body of the
    ``with`` runs here, when ``enabled`` and this process may fork (:func:`_can_fork`);
    else here, before the body. Leaves only when ``work`` is done; ``work`` is run again
    here if the forked process failed (so that its error is raised here)."""
    if not enabled or not _can_fork():
        work()
        yield
        return
    sys.stdout.flush()  # the child must not write out a copy of what is buffered here
    sys.stderr.flush()
    child = multiprocessing.get_context("fork").Process(
        target=_child_runs, args=(work,), daemon=True
    )
    child.start()
    try:
        yield
        child.join()
    finally:
        if child.is_alive():
            child.terminate()
            child.join()
    if child.exitcode != 0:
        work()


@contextmanager
def _drawn(drawings: Sequence[_Drawing], workers: int):
    """Draw ``drawings``: with ``workers`` >= 2, those of about half the cost in a forked
    process (:func:`forked`) while the rest are drawn here and the body of the ``with``
    runs, else all here first. Leaves only when all are written."""
    if workers < 2 or len(drawings) < 2 or not _can_fork():
        _draw_all(drawings)
        yield
        return
    # the costliest first, each to the process with less to do (the body's work here)
    here, there, load = [], [], [_REST_COST, 0.0]
    for drawing in sorted(drawings, key=lambda d: -d.cost):
        side = 0 if load[0] <= load[1] else 1
        (here, there)[side].append(drawing)
        load[side] += drawing.cost
    with forked(lambda: _draw_all(there)):
        _draw_all(here)
        yield


def _write_rest(folder: Path, files: list[str], contents: _Contents) -> None:
    """Write the files of a report besides its figures and animation, and add their
    names to ``files`` (the figures' and the animation's already)."""
    c = contents
    runs, loaded, models, analyses = c.runs, c.loaded, c.models, c.analyses
    title, formats, animation, replay, chosen = c.title, c.formats, c.animation, c.replay, c.chosen
    up, trials, angles = c.up, c.trials, c.angles

    def text(name: str, content: str) -> None:
        (folder / name).write_text(content, encoding="utf-8")
        files.append(name)

    replays: dict[str, str] = {}
    if replay:
        with replay_meshcat() as meshcat:
            for name, r in runs.items():
                replays[name] = replay_file_name(name, set(replays.values()))
                write_replay(r, folder / replays[name], models[name], meshcat=meshcat, label=name)
                files.append(replays[name])
        del meshcat
    tables = {**work_tables(analyses), **energy_tables(analyses)}
    for name in TABLES:
        text(name, tables[name])
    forceplate_md = ""
    if trials:
        metrics = {name: ("simulated", simulated_metrics(r)) for name, r in runs.items()}
        metrics.update({name: ("measured", a.metrics) for name, a in trials.items()})
        fp_tables = metrics_tables(metrics)
        for name in ("forceplate.csv", "forceplate.md"):
            text(name, fp_tables[name])
        files.extend(
            p.name
            for p in save_figure(forceplate_figure(runs, trials), folder / "forceplate", formats)
        )
        forceplate_md = _forceplate_section(fp_tables["forceplate.md"], formats, trials)
    manifest = _manifest(runs, loaded, analyses, replays, title)
    if trials:
        manifest["forceplate"] = {
            name: {
                "kind": kind,
                "source": trials[name].trial.source if kind == "measured" else None,
                **m.to_dict(),
            }
            for name, (kind, m) in metrics.items()
        }
    manifest["figures"] = [stem for stem in FIGURES if stem in chosen]
    manifest["files"] = sorted([*files, *INDEX_FILES, MANIFEST])
    text(MANIFEST, json_text(manifest))
    index = _indexmarkdown_table(manifest, tables, formats, animation, replays, up)
    index += forceplate_md
    if angles:
        figure = joint_angle_figure(runs, angles)
        files.extend(p.name for p in save_figure(figure, folder / "joint_angles", formats))
        image = "png" if "png" in formats else formats[0]
        index += (
            "\n## Measured joint angles beside simulated\n\n"
            + ", ".join(f"{n}: {a.source}" for n, (a, _) in angles.items())
            + f"\n\n![joint angles](joint_angles.{image})\n"
        )
    text("index.md", index)
    text("index.html", markdown_page(manifest["title"], index))
    return files


FORCEPLATE_FILES: tuple[str, ...] = (
    "forceplate.csv",
    "forceplate.md",
    *(f"forceplate.{fmt}" for fmt in FIGURE_FORMATS),
)
"""Files a report has besides :data:`REPORT_FILES` when measured trials are given."""


def _forceplate_section(table_md: str, formats: Sequence[str], trials) -> str:
    image = "png" if "png" in formats else formats[0]
    links = ", ".join(f"[{f}](forceplate.{f})" for f in formats)
    sources = ", ".join(f"{name}: {a.trial.source}" for name, a in trials.items())
    return (
        "\n## Measured beside simulated\n\n"
        f"Measured trials ({sources}) beside the simulated jumps, the vertical ground "
        "reaction force aligned at take-off:\n\n"
        f"![forceplate](forceplate.{image})\n\n({links})\n\n"
        + table_md.replace("# ", "### ", 1)
        + "\nAs CSV: [forceplate.csv](forceplate.csv).\n"
    )


def _source(name: str, r: SimulationResult, loaded: dict[str, LoadedResult]) -> dict[str, Any]:
    out: dict[str, Any] = {"parameter_set": r.model, "manipulations": list(r.manipulations)}
    if name in loaded:
        item = loaded[name]
        provenance = item.stored.get("provenance", {})
        out.update(
            file=item.path,
            rerun=item.rerun,
            written_by=f"drake_jump {provenance.get('version', '?')}",
            command=provenance.get("command"),
            stored_apex_height_m=item.stored.get("apex_height_m"),
            rerun_apex_difference_m=item.apex_difference_m if item.rerun else None,
        )
        for key in ("evaluations", "wall_time_s"):
            if key in item.stored:
                out[key] = item.stored[key]
    else:
        out.update(file=None, rerun=False)
    return out


def _manifest(runs, loaded, analyses, replays, title) -> dict[str, Any]:
    return {
        "drake_jump_report": __version__,
        "title": title,
        "conditions": {
            name: {
                "source": _source(name, r, loaded),
                "control": r.control.to_dict(),
                "switch_times_s": keyed(r.switch_times),
                "ramp_rate_per_s": r.ramp_rate,
                "takeoff": analyses[name].takeoff_numbers(),
                "replay": replays.get(name),
            }
            for name, r in runs.items()
        },
    }


def _provenance_rows(manifest: dict) -> list[list[str]]:
    rows = []
    for name, c in manifest["conditions"].items():
        s = c["source"]
        origin = "in memory" if s["file"] is None else str(s["file"])
        if s.get("rerun"):
            diff = s.get("rerun_apex_difference_m")
            origin += " (re-simulated" + (
                f"; apex differs from the file's by {diff:+.2g} m)" if diff is not None else ")"
            )
        switch = ", ".join(f"{t:.4f}" for t in c["switch_times_s"].values())
        rate = c["ramp_rate_per_s"]
        rows.append(
            [
                name,
                s["parameter_set"],
                ", ".join(s["manipulations"]) or "none",
                c["control"]["family"],
                switch,
                "instant" if not math.isfinite(rate) else f"{rate:g} /s",
                origin,
            ]
        )
    return rows


_PROVENANCE_HEADER = [
    "condition",
    "parameter set",
    "manipulations",
    "control",
    "switch-on times SOL..HAM (s)",
    "STIM rise",
    "source",
]

_FIGURE_TITLES = {
    "stick": "Stick diagrams of the push-off (ground reaction force from the centre of "
    "pressure, gravity from the CM)",
    "muscles": "Per MTC against CE length: active state, CE velocity, CE force (with the "
    "isometric force-length relation at maximal active state) and CE work",
    "time_series": "STIM, active state, MTC force, joint angles and ground reaction force, "
    "aligned at take-off",
    "work": "Work per MTC (CE + SE) and total work against effective energy gain",
    "energy": "Energy decomposition over the push-off",
}


def _indexmarkdown_table(manifest, tables, formats, animation, replays, up=None) -> str:
    image = "png" if "png" in formats else formats[0]
    out = [
        f"# {manifest['title']}\n\n",
        ""
        if up is None
        else f"Part of [{up[0]}]({up[1]}/index.md) ([HTML]({up[1]}/index.html)).\n\n",
        f"drake_jump {manifest['drake_jump_report']}; {len(manifest['conditions'])} "
        "condition(s).\n\n## Conditions\n\n",
        markdown_table(_PROVENANCE_HEADER, _provenance_rows(manifest)),
        "\n",
    ]
    out.append(tables["energy.md"].replace("# ", "## ", 1) + "\n")
    out.append(tables["work.md"].replace("# ", "## ", 1).replace("\n## ", "\n### "))
    out.append(
        "\nTables as CSV: [work.csv](work.csv), [joint_work.csv](joint_work.csv), "
        f"[energy.csv](energy.csv); all numbers: [{MANIFEST}]({MANIFEST}).\n\n## Figures\n\n"
    )
    for stem in manifest["figures"]:
        links = ", ".join(f"[{f}]({stem}.{f})" for f in formats)
        out.append(f"### {_FIGURE_TITLES[stem]}\n\n![{stem}]({stem}.{image})\n\n({links})\n\n")
    if animation:
        out.append(f"### Animation of the push-off\n\n![push-off]({ANIMATION})\n\n")
    if replays:
        out.append(
            f"### 3-D replays (Meshcat, {REPLAY_SLOW_MOTION:g} times slower than real time)\n\n"
        )
        out += [f"- [{name}]({page})\n" for name, page in replays.items()]
    return "".join(out)
