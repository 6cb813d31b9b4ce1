"""The free-stimulation part of a study folder: every optimised free-form condition
beside the one-switch optimum it was warm started from.

For a study with free-form conditions (:mod:`drake_jump.control.free`) whose
optimisation starts from another condition (``initial``), :func:`write_free_stimulation`
writes ``free/``: a table (apex, gain over the start, total MTC work, efficacy, and
per MTC what the free STIM does that one switch does not), a figure of STIM(t) and the
active state per MTC of each pair, and, where free conditions of one start differ only
in their nodes, the apex gain against the nodes per MTC. It returns the Markdown the
study's index shows.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from drake_jump.analysis.free import (
    node_convergence_figure,
    stimulation_features,
    stimulation_figure,
)
from drake_jump.control.free import FreeStimulationControl
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.studies.format import OPTIMISE, Study
from drake_jump.util.files import atomic_write_text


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


def write_free_stimulation(study: Study, conditions: Mapping[str, Any], folder: Path) -> str:
    """Write ``folder/free/`` (module docstring); the index's Markdown ('' without free
    conditions)."""
    pairs = free_pairs(study, conditions)
    if not pairs:
        return ""
    out = folder / "free"
    out.mkdir()
    header = (
        "| condition | start | nodes | max dSTIM/dt (1/s) | apex (m) | gain (mm) | "
        "total MTC work (J) | Δ work (J) | efficacy | Δ efficacy |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows, features, figures = [], [], []
    by_start: dict[tuple[str, float], list[tuple[int, float, str]]] = {}
    for name, start in pairs:
        free, base = conditions[name].result, conditions[start].result
        fs, bs = free.summary, base.summary
        control = conditions[name].control
        gain = (fs["apex_height_m"] - bs["apex_height_m"]) * 1000.0
        rate = "inf" if control.max_rate == float("inf") else f"{control.max_rate:g}"
        rows.append(
            f"| {name} | {start} | {control.nodes} | {rate} | {fs['apex_height_m']:.5f} | "
            f"{gain:+.3f} | {fs['total_mtc_work_J']:.1f} | "
            f"{fs['total_mtc_work_J'] - bs['total_mtc_work_J']:+.1f} | "
            f"{fs['efficacy_ratio']:.4f} | {fs['efficacy_ratio'] - bs['efficacy_ratio']:+.4f} |\n"
        )
        described = stimulation_features(free)
        features.append(f"| {name} | " + " | ".join(described[m] for m in MUSCLE_NAMES) + " |\n")
        stimulation_figure(free, base, out / f"{name}.png", labels=(name, start))
        figures.append(f"\n![{name}](free/{name}.png)\n")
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
        convergence.append(f"\n![{stem}](free/{stem}.png)\n")
    feature_header = (
        "| condition | "
        + " | ".join(MUSCLE_NAMES)
        + " |\n|---|"
        + "---|" * len(MUSCLE_NAMES)
        + "\n"
    )
    text = "".join(
        [
            "Each free-form optimum beside the one-switch optimum it started from "
            "(gain: its apex minus the start's, on the Diagram).\n\n",
            header,
            *rows,
            "\nWhat each MTC's free STIM does between its switch and take-off:\n\n",
            feature_header,
            *features,
            *convergence,
            *figures,
        ]
    )
    atomic_write_text(out / "index.md", "# Free stimulation\n\n" + text.replace("](free/", "]("))
    return text
