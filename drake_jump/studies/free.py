"""The free-stimulation part of a study folder: every optimised free-form condition
beside the one-switch optimum it was warm started from.

For a study with free-form conditions (:mod:`drake_jump.control.free`) whose
optimisation starts from another condition (``initial``), :func:`write_free_stimulation`
writes ``free/``: a table (apex, gain over the start, total MTC work, efficacy, and
per MTC what the free STIM does that one switch does not, and the height each MTC's
most dispensable node level is worth), a figure of STIM(t) and the
active state per MTC of each pair, and, where free conditions of one start differ only
in their nodes, the apex gain against the nodes per MTC; its index page shows them and
each table is also written as ``NAME.md`` and ``NAME.csv``. It returns what it wrote
(:class:`FreeStimulation`), which the study's index shows too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_jump.analysis.free import (
    node_convergence_figure,
    stimulation_features,
    stimulation_figure,
)
from drake_jump.control.free import FreeStimulationControl
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.ocp.engines import make_evaluator
from drake_jump.studies.format import OPTIMISE, Study
from drake_jump.util.pages import Page
from drake_jump.util.tables import Column, Table

LEVEL_PROBE = 0.1
"""How far :func:`level_losses` lowers one node's level."""


def level_losses(model: Any, result: Any) -> dict[str, tuple[float, float]]:
    """Per MTC, the smallest apex loss (mm, compiled path) when the level of one of its
    nodes that start before take-off is lowered by :data:`LEVEL_PROBE` (from the free
    optimum ``result``; a node whose STIM that does not change, being beyond a ramp's
    reach, is skipped), and the node's start (ms after the MTC's switch). All losses
    positive: no single level wants to come down, the optimum is one of levels at 1.
    The compiled apex is smooth to about 0.001 mm: smaller losses are noise."""
    control = result.control
    init = result.initial_state
    evaluate = make_evaluator(model, "compiled")
    base = evaluate(control, init).apex_height_m
    knots = control.parameters(init.stim0)
    takeoff = float(result.summary["takeoff_time_s"])
    levels = [list(row) for row in control.levels]
    out = {}
    for i, name in enumerate(MUSCLE_NAMES):
        best = (float("inf"), float("nan"))
        for k, tau in enumerate(control.node_times):
            if control.switch_times[i] + tau >= takeoff or levels[i][k] < LEVEL_PROBE:
                continue
            moved = [list(row) for row in levels]
            moved[i][k] -= LEVEL_PROBE
            probe = FreeStimulationControl(
                control.switch_times,
                control.node_times,
                tuple(tuple(row) for row in moved),
                control.max_rate,
            )
            if np.array_equal(probe.parameters(init.stim0), knots):
                continue  # a level a ramp does not reach: STIM is the same
            loss = (base - evaluate(probe, init).apex_height_m) * 1000.0
            best = min(best, (loss, tau * 1000.0))
        out[name] = best
    return out


def free_pairs(study: Study, conditions: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(free condition, its start) for every simulated free condition warm started from
    a simulated one."""
    out = []
    for name, outcome in conditions.items():
        control = study.condition(name).control
        if control.kind != OPTIMISE or control.initial is None:
            continue
        start = conditions.get(control.initial)
        if not isinstance(outcome.control, FreeStimulationControl) or outcome.result is None:
            continue
        if start is None or start.result is None:
            continue
        out.append((name, control.initial))
    return out


@dataclass(frozen=True)
class FreeStimulation:
    """What :func:`write_free_stimulation` wrote into ``free/``: its tables and figures."""

    tables: tuple[Table, ...]
    figures: tuple[str, ...]
    """File names of the figures in ``free/`` (the nodes' convergence, then each pair)."""

    def markdown(self, folder: str = "free/") -> str:
        """The tables and figures as Markdown (the figures linked under ``folder``)."""
        parts = [t.markdown(title=True) for t in self.tables]
        parts += [f"![{Path(f).stem}]({folder}{f})\n" for f in self.figures]
        return "\n".join(parts)


def _rate(max_rate: float) -> float | str:
    return "inf" if max_rate == float("inf") else max_rate


def write_free_stimulation(
    study: Study, conditions: Mapping[str, Any], folder: Path
) -> FreeStimulation | None:
    """Write ``folder/free/`` (module docstring: its index page, its tables as ``NAME.md``
    and ``NAME.csv`` and its figures); what it holds (None without free conditions)."""
    pairs = free_pairs(study, conditions)
    if not pairs:
        return None
    out = folder / "free"
    out.mkdir()
    rows, features, losses, figures = [], [], [], []
    by_start: dict[tuple[str, float], list[tuple[int, float, str]]] = {}
    for name, start in pairs:
        free, base = conditions[name].result, conditions[start].result
        fs, bs = free.summary, base.summary
        control = conditions[name].control
        gain = (fs["apex_height_m"] - bs["apex_height_m"]) * 1000.0
        rows.append(
            [
                name,
                start,
                control.nodes,
                _rate(control.max_rate),
                fs["apex_height_m"],
                gain,
                fs["total_mtc_work_J"],
                fs["total_mtc_work_J"] - bs["total_mtc_work_J"],
                fs["efficacy_ratio"],
                fs["efficacy_ratio"] - bs["efficacy_ratio"],
            ]
        )
        described = stimulation_features(free)
        features.append([name, *(described[m] for m in MUSCLE_NAMES)])
        probed = level_losses(conditions[name].model, free)
        losses.append(
            [name, *(f"{probed[m][0]:+.3f} ({probed[m][1]:.0f} ms)" for m in MUSCLE_NAMES)]
        )
        stimulation_figure(free, base, out / f"{name}.png", labels=(name, start))
        figures.append(f"{name}.png")
        by_start.setdefault((start, control.max_rate), []).append((control.nodes, gain, name))
    convergence = []
    for (start, _), entries in by_start.items():
        nodes = sorted({n for n, _, _ in entries})
        if len(nodes) < 2:
            continue
        stem = f"nodes_{start}"
        node_convergence_figure(
            [n for n, _, _ in entries],
            [g for _, g, _ in entries],
            out / f"{stem}.png",
            title=f"free minus {start}",
        )
        convergence.append(f"{stem}.png")
    by_mtc = [Column("condition"), *(Column(m) for m in MUSCLE_NAMES)]
    tables = (
        Table(
            "optima",
            "Each free-form optimum beside the one-switch optimum it started from "
            "(gain: its apex minus the start's, on the Diagram).",
            [
                Column("condition"),
                Column("start"),
                Column("nodes"),
                Column("max dSTIM/dt", "1/s", "g"),
                Column("apex", "m", ".5f"),
                Column("gain", "mm", "+.3f"),
                Column("total MTC work", "J", ".1f"),
                Column("Δ work", "J", "+.1f"),
                Column("efficacy", None, ".4f"),
                Column("Δ efficacy", None, "+.4f"),
            ],
            rows,
        ),
        Table(
            "features",
            "What each MTC's free STIM does between its switch and take-off:",
            by_mtc,
            features,
        ),
        Table(
            "level_losses",
            f"Apex lost (mm) when one node's level comes down by {LEVEL_PROBE:g}, the "
            "smallest loss over each MTC's nodes before take-off (the node's start after "
            "the switch; nodes beyond a ramp's reach skipped). The compiled apex is smooth "
            "to about 0.001 mm: no loss below -0.001 means no single level wants to come "
            "down from the optimum:",
            by_mtc,
            losses,
        ),
    )
    found = FreeStimulation(tables, (*convergence, *figures))
    page = Page("Free stimulation")
    for table in tables:
        page.table(table)
        page.text("\n")
    for figure in found.figures:
        page.image(Path(figure).stem, figure)
    page.write(out)
    return found
