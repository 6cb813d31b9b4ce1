"""Reports: results in, a folder of figures, tables and an index page out.

>>> runs = {"reference": load_result("a.json"), "stronger": load_result("b.json")}
>>> write_report(runs, "report/")          # or: drake-jump report a.json b.json --out report/

Results are :class:`~drake_jump.sim.result.SimulationResult` objects or result files read
by :func:`~drake_jump.analysis.results.load_result`. The report holds its figures
(:data:`FIGURES`, :mod:`drake_jump.analysis.figures`), the push-off animation, one
Meshcat replay per condition, the tables of :data:`TABLE_BUILDERS`
(:mod:`drake_jump.analysis.report_tables`) and ``report.json`` (all numbers and their
provenance); its index page (:class:`~drake_jump.util.pages.Page`) is built from these,
shows every table and writes each as ``NAME.md`` and ``NAME.csv``. With two workers
part of the figures is drawn in a forked process (:mod:`drake_jump.analysis.drawing`).

The folder (:data:`REPORT_FILES` plus one replay page per condition) is written into a
temporary sibling folder and renamed into place at the end, so it is never left
half-written; an existing folder is replaced only if it is a drake_jump report.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from drake_jump.analysis.bookkeeping import JumpAnalysis, analyse, model_for
from drake_jump.analysis.cmj_metrics import countermovement_metrics, phases_table, simulated_phases
from drake_jump.analysis.drawing import DRAWING_COST, Drawing, drawn, forked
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
    metrics_table,
    simulated_metrics,
)
from drake_jump.analysis.report_tables import (
    WORK_QUANTITIES,
    conditions_table,
    energy_table,
    joint_work_table,
    work_table,
)
from drake_jump.analysis.results import LoadedResult, load_result
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult
from drake_jump.util.checks import keyed
from drake_jump.util.errors import InputError
from drake_jump.util.files import build_folder, check_folder_destination, json_text
from drake_jump.util.pages import Page
from drake_jump.util.tables import Table
from drake_jump.util.version import __version__

FIGURES: tuple[str, ...] = ("stick", "muscles", "time_series", "work", "energy")
"""Stems of the figure files (each written in every format of FIGURE_FORMATS)."""

TABLE_BUILDERS: tuple[Callable[[Mapping[str, JumpAnalysis]], Table], ...] = (
    energy_table,
    work_table,
    joint_work_table,
)
"""The tables of every report, in the order of its index page: each a function of the
conditions' analyses ``{name: JumpAnalysis}``. The page shows each and writes it as
``NAME.md`` and ``NAME.csv``."""

TABLE_FORMATS: tuple[str, ...] = ("md", "csv")
"""The files of each table of a report."""

TABLES: tuple[str, ...] = ("energy", "work", "joint_work")
"""Names of the tables of a report without measured trials (those of
:data:`TABLE_BUILDERS`)."""

ANIMATION = "push_off.gif"
INDEX_FILES: tuple[str, ...] = ("index.html", "index.md")
MANIFEST = "report.json"
"""Machine-readable contents of the report; also marks the folder as a drake_jump report."""

REPORT_FILES: tuple[str, ...] = (
    *INDEX_FILES,
    MANIFEST,
    *(f"{name}.{kind}" for name in TABLES for kind in TABLE_FORMATS),
    *(f"{stem}.{fmt}" for stem in FIGURES for fmt in FIGURE_FORMATS),
    ANIMATION,
)
"""Every file of a full report except the per-condition replays (``replay_NAME.html``)."""

FORCEPLATE_FILES: tuple[str, ...] = (
    *(f"forceplate.{kind}" for kind in TABLE_FORMATS),
    *(f"phases.{kind}" for kind in TABLE_FORMATS),
    *(f"forceplate.{fmt}" for fmt in FIGURE_FORMATS),
)
"""Files a report has besides :data:`REPORT_FILES` when measured trials are given."""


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
    (``replay``), the tables of :data:`TABLE_BUILDERS` (each as ``NAME.md`` and
    ``NAME.csv``), ``report.json`` (all numbers and provenance) and ``index.html`` /
    ``index.md`` showing them. ``models``: the Model of each condition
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
    runs, models, formats = c.runs, c.models, c.formats
    stick_options = {} if c.stick_interval is None else {"interval": c.stick_interval}
    makers = {
        "stick": lambda: stick_figure(runs, models, **stick_options),
        "muscles": lambda: muscle_figure(runs, models),
        "time_series": lambda: time_series_figure(runs, models),
        "work": lambda: work_figure(runs, models),
        "energy": lambda: energy_figure(runs, models),
    }
    drawings = [
        Drawing(
            [f"{stem}.{fmt}" for fmt in formats],
            DRAWING_COST[stem],
            lambda stem=stem: save_figure(makers[stem](), folder / stem, formats),
        )
        for stem in FIGURES
        if stem in c.chosen
    ]
    if c.animation:
        drawings.append(
            Drawing(
                [ANIMATION],
                DRAWING_COST["animation"],
                lambda: write_animation(runs, folder / ANIMATION, models),
            )
        )
    files = [name for drawing in drawings for name in drawing.files]
    with drawn(drawings, workers):
        files += _write_rest(folder, files, contents)
    return files


def _write_rest(folder: Path, drawn_files: Sequence[str], contents: _Contents) -> list[str]:
    """Write the files of a report besides its figures and animation (``drawn_files``,
    drawn meanwhile); their names."""
    c = contents
    runs, models, formats = c.runs, c.models, c.formats
    files: list[str] = []
    replays: dict[str, str] = {}
    if c.replay:
        with replay_meshcat() as meshcat:
            for name, r in runs.items():
                replays[name] = replay_file_name(name, set(replays.values()))
                write_replay(r, folder / replays[name], models[name], meshcat=meshcat, label=name)
                files.append(replays[name])
        del meshcat
    manifest = _manifest(runs, c.loaded, c.analyses, replays, c.title)
    manifest["figures"] = [stem for stem in FIGURES if stem in c.chosen]
    tables = [builder(c.analyses) for builder in TABLE_BUILDERS]
    measured_table = phase_table = None
    if c.trials:
        metrics = {name: ("simulated", simulated_metrics(r)) for name, r in runs.items()}
        metrics.update({name: ("measured", a.metrics) for name, a in c.trials.items()})
        measured_table = metrics_table(metrics)
        phases = {name: ("simulated", simulated_phases(r)) for name, r in runs.items()}
        phases.update(
            {name: ("measured", countermovement_metrics(a)) for name, a in c.trials.items()}
        )
        phase_table = phases_table(phases)
        manifest["phases"] = {
            name: {**m.to_dict(), "kind": kind, "jump": m.kind}
            for name, (kind, m) in phases.items()
        }
        figure = forceplate_figure(runs, c.trials)
        files += [p.name for p in save_figure(figure, folder / "forceplate", formats)]
        manifest["forceplate"] = {
            name: {
                "kind": kind,
                "source": c.trials[name].trial.source if kind == "measured" else None,
                **m.to_dict(),
            }
            for name, (kind, m) in metrics.items()
        }
    if c.angles:
        figure = joint_angle_figure(runs, c.angles)
        files += [p.name for p in save_figure(figure, folder / "joint_angles", formats)]
    page = index_page(manifest, tables, c, replays, measured_table, phase_table)
    files += page.write(folder, table_formats=TABLE_FORMATS)
    manifest["files"] = sorted([*drawn_files, *files, MANIFEST])
    (folder / MANIFEST).write_text(json_text(manifest), encoding="utf-8")
    files.append(MANIFEST)
    return files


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


def _image(formats: Sequence[str]) -> str:
    """The format of the figures shown on a page (PNG if written)."""
    return "png" if "png" in formats else formats[0]


def _links(stem: str, formats: Sequence[str]) -> str:
    return ", ".join(f"[{f}]({stem}.{f})" for f in formats)


def index_page(
    manifest: Mapping[str, Any],
    tables: Sequence[Table],
    contents: _Contents,
    replays: Mapping[str, str],
    measured: Table | None = None,
    phases: Table | None = None,
) -> Page:
    """The index page of a report: built from what it holds (its manifest, ``tables``,
    figures, animation, ``replays`` and the table of ``measured`` trials), never from
    what is on disk. Shows every table, so :meth:`Page.write` writes each."""
    c = contents
    image = _image(c.formats)
    page = Page(manifest["title"])
    if c.up is not None:
        title, path = c.up
        page.paragraph(f"Part of [{title}]({path}/index.md) ([HTML]({path}/index.html)).")
    page.paragraph(
        f"drake_jump {manifest['drake_jump_report']}; {len(manifest['conditions'])} condition(s)."
    )
    # the provenance of report.json, shown (its numbers are that file's, not a table's)
    page.heading("Conditions").text(conditions_table(manifest).markdown())
    page.heading("Tables")
    for table in tables:
        page.table(table).text("\n")
    page.paragraph(
        "Tables as CSV: "
        + ", ".join(f"[{t.name}.csv]({t.name}.csv)" for t in page.tables)
        + f"; all numbers: [{MANIFEST}]({MANIFEST})."
    )
    page.heading("Figures")
    for stem in manifest["figures"]:
        page.heading(_FIGURE_TITLES[stem], 3)
        page.paragraph(f"![{stem}]({stem}.{image})")
        page.paragraph(f"({_links(stem, c.formats)})")
    if c.animation:
        page.heading("Animation of the push-off", 3).paragraph(f"![push-off]({ANIMATION})")
    if replays:
        page.heading(
            f"3-D replays (Meshcat, {REPLAY_SLOW_MOTION:g} times slower than real time)", 3
        )
        page.bullets(f"[{name}]({file})" for name, file in replays.items())
    if measured is not None:
        sources = ", ".join(f"{name}: {a.trial.source}" for name, a in c.trials.items())
        page.heading("Measured beside simulated")
        page.paragraph(
            f"Measured trials ({sources}) beside the simulated jumps, the vertical ground "
            "reaction force aligned at take-off:"
        )
        page.paragraph(f"![forceplate](forceplate.{image})")
        page.paragraph(f"({_links('forceplate', c.formats)})")
        page.table(measured)
        page.paragraph(f"As CSV: [{measured.name}.csv]({measured.name}.csv).")
        if phases is not None:
            page.heading("Jump phases, simulated and measured", 3)
            page.table(phases)
            page.paragraph(f"As CSV: [{phases.name}.csv]({phases.name}.csv).")
    if c.angles:
        page.heading("Measured joint angles beside simulated")
        page.paragraph(", ".join(f"{n}: {a.source}" for n, (a, _) in c.angles.items()))
        page.paragraph(f"![joint angles](joint_angles.{image})")
    return page


__all__ = [
    "ANIMATION",
    "FIGURES",
    "FORCEPLATE_FILES",
    "INDEX_FILES",
    "MANIFEST",
    "REPORT_FILES",
    "TABLE_BUILDERS",
    "TABLES",
    "WORK_QUANTITIES",
    "LoadedResult",
    "Report",
    "forked",
    "index_page",
    "load_result",
    "replay_file_name",
    "write_report",
]
"""``forked`` and ``load_result`` are re-exported for their earlier importers (the
study runner, ``drake-jump export``)."""
