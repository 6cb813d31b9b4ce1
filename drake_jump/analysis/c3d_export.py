"""A simulated jump as a C3D file: its force-plate trial and the model's joints as
markers (``drake-jump forceplate RESULT.json --export OUT.c3d``; docs/measured_data.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from drake_jump.analysis.bookkeeping import POINT_NAMES, model_for, segment_kinematics
from drake_jump.analysis.c3d import c3d_bytes
from drake_jump.analysis.forceplate import simulated_trial
from drake_jump.analysis.trial import ForcePlateTrial
from drake_jump.model.skeleton import GRAVITY
from drake_jump.sim.model import Model
from drake_jump.sim.result import SimulationResult

SIMULATED_LABELS = {
    "toe": "RTOE",
    "ankle": "RANK",
    "knee": "RKNE",
    "hip": "RHIP",
    "shoulder": "RSHO",
}
"""Labels of the markers of a simulated jump's C3D file (the model's joints and the top
of its HAT)."""


def simulated_markers(
    result: SimulationResult, model: Model, time: np.ndarray
) -> dict[str, np.ndarray]:
    """{label: (n, 3) lab positions, m} of the model's toe, ankle, knee, hip and HAT top
    at the trial times ``time`` (0 = start of the push-off): the initial posture before,
    the simulated push-off, then the take-off posture carried on the CM's ballistic path
    (until it is back at its take-off height, then held). Lab axes: X lateral (0.1 m,
    the right side), Y forward (the model's x), Z up."""
    t = np.asarray(time, dtype=float)
    t_to = float(result.time[-1])
    inside = np.clip(t, 0.0, t_to)
    kin = segment_kinematics(result, model, inside)
    points = kin.joint_positions.copy()  # (n, 5, 2) model x, z
    vx, vz = (float(v) for v in result.cm_velocity[-1])
    g = GRAVITY
    flight = 2.0 * max(vz, 0.0) / g
    tau = np.clip(t - t_to, 0.0, flight)
    after = t > t_to
    points[after, :, 0] += (vx * tau[after])[:, None]
    points[after, :, 1] += (vz * tau[after] - g * tau[after] ** 2 / 2)[:, None]
    order = ("toe", "ankle", "knee", "hip", "shoulder")
    out = {}
    for landmark, point in zip(order, POINT_NAMES, strict=True):
        p = points[:, POINT_NAMES.index(point)]
        out[SIMULATED_LABELS[landmark]] = np.column_stack([np.full(t.size, 0.1), p[:, 0], p[:, 1]])
    return out


def simulated_c3d_bytes(
    result: SimulationResult,
    model: Model | None = None,
    rate_hz: float = 1000.0,
    point_rate_hz: float = 200.0,
    **trial_options: Any,
) -> bytes:
    """A simulated jump as a C3D file: its force-plate trial
    (:func:`~drake_jump.analysis.forceplate.simulated_trial` with ``trial_options``;
    one plate, or two with ``both_legs``) and the markers of :func:`simulated_markers`
    at ``point_rate_hz``. The file's clock starts at the trial's first sample."""
    sim = simulated_trial(result, rate_hz=rate_hz, **trial_options)
    trial = sim.trial
    ratio = round(rate_hz / point_rate_hz)
    frames = trial.time.size // ratio
    frame_times = trial.time[: frames * ratio : ratio]
    markers = simulated_markers(result, model_for(result, model), frame_times)
    shifted = ForcePlateTrial(trial.time - trial.time[0], trial.force, trial.legs, trial.source)
    return c3d_bytes(shifted, markers, point_rate_hz)
