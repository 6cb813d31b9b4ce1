"""A sweep's plan: every point's key (a digest of what decides its numbers) and the task
that computes it (:class:`PointTask`, run by :func:`point_task` in a worker process, on
a Dask worker or in this process).

A point's key digests its manipulated parameter set, the decision variables, the
optimiser settings with seed and budget, and the package version: points with the same
key (factor 1 of any property is the reference) share one optimisation.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from drake_jump.control.registry import control_from_dict
from drake_jump.model.manipulations import apply_manipulations
from drake_jump.ocp.optimizer import OptimizerSettings
from drake_jump.ocp.problem import DEFAULT as DEFAULT_LIMIT
from drake_jump.sim.simulation import simulate
from drake_jump.studies.families import optimisation
from drake_jump.studies.jobs import OptimisationTask, optimise
from drake_jump.studies.sweep.definition import Point, Sweep
from drake_jump.util.errors import DrakeJumpError
from drake_jump.util.version import __version__


@dataclass
class Plan:
    """The points of a sweep with their keys and tasks."""

    sweep: Sweep
    settings: OptimizerSettings
    points: tuple[Point, ...]
    keys: dict[str, str]
    """Point id -> key (points with equal keys share one optimisation)."""
    tasks: dict[str, PointTask]
    """Key -> the task of :func:`point_task` (without the reference's control)."""
    invalid: dict[str, str]
    """Key -> why the point's parameter set is invalid (no task)."""

    @property
    def definition_hash(self) -> str:
        return _digest({"points": self.keys})

    def by_key(self) -> dict[str, list[Point]]:
        out: dict[str, list[Point]] = {}
        for p in self.points:
            out.setdefault(self.keys[p.id], []).append(p)
        return out


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def plan(sweep: Sweep, settings: OptimizerSettings) -> Plan:
    """Every point's key and task: its manipulated parameter set (with the heel contact
    the family needs), the decision variables of the sweep's ``control`` (its family's
    description: default the switch-time family's defaults) and ``settings``."""
    control = sweep.control
    family = control.family
    variables = optimisation(family).create(control.options, "sweep: control")
    common = {
        "variables": variables.to_dict(),
        "settings": settings.describe() | {"max_evaluations": settings.max_evaluations},
        "version": __version__,
    }
    if control.minimum_cm_height != DEFAULT_LIMIT:  # the default's keys are those they were
        common["minimum_cm_height"] = control.minimum_cm_height
    keys: dict[str, str] = {}
    tasks: dict[str, dict[str, Any]] = {}
    invalid: dict[str, str] = {}
    points = sweep.points()
    for point in points:
        strings = [*sweep.manipulations, *point.manipulations]
        try:
            applied = apply_manipulations(sweep.parameters, strings)
        except DrakeJumpError as err:
            key = _digest({"manipulations": strings, **common})
            keys[point.id] = key
            invalid[key] = str(err)
            continue
        parameters = applied.parameters
        if family.heel_contact:
            parameters = parameters.with_heel_contact()
        data = parameters.to_dict()
        key = _digest({"parameters": data, "source": parameters.source, **common})
        keys[point.id] = key
        if key not in tasks:
            tasks[key] = PointTask(
                OptimisationTask(
                    parameters=data,
                    parameter_source=parameters.source,
                    manipulations=tuple(applied.manipulations),
                    variables=variables,
                    settings=settings,
                    minimum_cm_height=control.minimum_cm_height,
                )
            )
    return Plan(sweep, settings, points, keys, tasks, invalid)


@dataclass(frozen=True)
class PointTask:
    """One point of a sweep: the optimisation of its parameter set, and the control of
    the reference (a control mapping, or None) to simulate on the same model."""

    optimisation: OptimisationTask
    reference_control: dict[str, Any] | None = None


def point_task(task: PointTask) -> dict[str, Any]:
    """One point, from plain data (in a worker process, on a Dask worker or in-process):
    the condition's optimisation (:func:`~drake_jump.studies.jobs.optimise`), its
    optimum simulated on the Diagram, and the reference's control simulated on the
    point's model."""
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        model = task.optimisation.model()
        found = optimise(task.optimisation, model)
    except DrakeJumpError as err:
        return {"error": str(err), "worker": where}
    out: dict[str, Any] = {**found, "worker": where}
    try:
        jump = simulate(model, control_from_dict(found["control"], "optimum"))
        out["summary"] = _numbers(jump.summary)
    except DrakeJumpError as err:
        out["summary_error"] = str(err)
    if task.reference_control is not None:
        try:
            fixed = simulate(model, control_from_dict(task.reference_control, "reference"))
            out["fixed"] = _numbers(fixed.summary)
        except DrakeJumpError as err:
            out["fixed_error"] = str(err)
    return out


def _numbers(summary: Mapping[str, Any]) -> dict[str, Any]:
    keys = ("apex_height_m", "rise_m", "takeoff_time_s", "total_mtc_work_J", "efficacy_ratio")
    return {k: float(summary[k]) for k in keys if k in summary} | {
        "mtc_work_J": {m: float(v) for m, v in summary.get("mtc_work_J", {}).items()}
    }


__all__ = ["Plan", "PointTask", "plan", "point_task"]
