"""The summary of a simulated jump: the keys of ``drake-jump simulate --json``."""

from __future__ import annotations

from typing import Any

import numpy as np

from drake_jump.model.params import JOINT_NAMES
from drake_jump.model.skeleton import GRAVITY, apex_height, effective_energy
from drake_jump.sim.result import SimulationResult
from drake_jump.util.checks import MUSCLES, keyed, rate_to_json
from drake_jump.util.version import __version__

N = len(MUSCLES)


def lowest_cm(result: SimulationResult) -> tuple[int, float, float]:
    """(sample index, time s, height m) of the lowest CM position before take-off."""
    k = int(np.argmin(result.cm_position[:, 1]))
    return k, float(result.time[k]), float(result.cm_position[k, 1])


def start_of_shortening(result: SimulationResult) -> np.ndarray:
    """Per MTC, the sample index from which its CE shortens without interruption until
    the end of the push-off (the start of its final shortening), (6,) int."""
    v = result.ce_velocity
    out = np.zeros(N, dtype=int)
    for i in range(N):
        lengthening = np.flatnonzero(v[:, i] >= 0.0)
        out[i] = min(int(lengthening[-1]) + 1, v.shape[0] - 1) if lengthening.size else 0
    return out


def summarize(r: SimulationResult) -> dict[str, Any]:
    """The summary of a push-off: the keys of ``drake-jump simulate --json``."""
    mass, weight = r.total_mass, r.total_mass * GRAVITY
    z0, z1 = r.cm_position[0, 1], r.cm_position[-1, 1]
    vz1 = r.cm_velocity[-1, 1]
    e_eff = effective_energy(mass, r.cm_position[:, 1], r.cm_velocity[:, 1])
    total_work = float(r.mtc_work[-1].sum())
    energy_change = float(r.total_energy[-1] - r.total_energy[0])
    external_work = total_work if r.heel_work is None else total_work + float(r.heel_work[-1])
    apex = apex_height(z1, vz1)
    vertical_grf = r.ground_reaction_force[:, 1]
    if r.heel_force is not None:
        vertical_grf = vertical_grf + r.heel_force[:, 1]  # toe + heel
    peak = float(np.max(vertical_grf))
    return {
        "model": r.model,
        "version": __version__,
        "manipulations": list(r.manipulations),
        "apex_height_m": float(apex),
        "initial_cm_height_m": float(z0),
        "rise_m": float(apex - z0),
        "takeoff_time_s": float(r.time[-1]),
        "takeoff_cm_height_m": float(z1),
        "takeoff_vertical_velocity_m_s": float(vz1),
        "takeoff_horizontal_velocity_m_s": float(r.cm_velocity[-1, 0]),
        "peak_vertical_grf_N": peak,
        "peak_vertical_grf_body_weights": peak / weight,
        "mtc_work_J": keyed(r.mtc_work[-1]),
        "ce_work_J": keyed(r.ce_work[-1]),
        "se_work_J": keyed(r.mtc_work[-1] - r.ce_work[-1]),
        "total_mtc_work_J": total_work,
        "effective_energy_gain_J": float(e_eff[-1] - e_eff[0]),
        "efficacy_ratio": float((e_eff[-1] - e_eff[0]) / total_work) if total_work > 0 else 0.0,
        "energy_balance_residual_J": energy_change - external_work,
        "takeoff_joint_angles_deg": {
            j: float(np.degrees(a)) for j, a in zip(JOINT_NAMES, r.joint_angles[-1], strict=True)
        },
        "switch_times_s": keyed(r.switch_times),
        "ramp_rate_per_s": rate_to_json(r.ramp_rate),
        "jump": r.control.family,
        "control": r.control.to_dict(),
        "took_off": bool(r.took_off),
        "stim0": keyed(r.initial_state.stim0),
        "initial_state": r.initial_state.to_dict(),
        **_countermovement_summary(r),
        **_heel_summary(r),
    }


def _countermovement_summary(r: SimulationResult) -> dict[str, Any]:
    """How deep the CM went, and when and at what active state each CE began its final
    shortening (Bobbert & Casius 2005 compare these between squat and countermovement)."""
    k, t_low, z_low = lowest_cm(r)
    start = start_of_shortening(r)
    return {
        "lowest_cm_height_m": z_low,
        "lowest_cm_time_s": t_low,
        "countermovement_depth_m": float(r.cm_position[0, 1] - z_low),
        "peak_pe_force_N": float(np.max(r.pe_force)),
        "active_state_at_lowest_cm": keyed(r.active_state[k]),
        "start_of_shortening_s": keyed(r.time[start]),
        "active_state_at_start_of_shortening": keyed(r.active_state[start, np.arange(N)]),
    }


def _heel_summary(r: SimulationResult) -> dict[str, Any]:
    """Summary keys of the heel contact (none without it)."""
    if r.heel_force is None:
        return {}
    loaded = np.flatnonzero(r.heel_force[:, 1] > 0.0)
    last = int(loaded[-1]) if loaded.size else None
    return {
        "heel_contact": True,
        "heel_work_J": float(r.heel_work[-1]),
        "initial_heel_force_N": float(r.heel_force[0, 1]),
        "peak_heel_force_N": float(np.max(r.heel_force[:, 1])),
        "heel_off_time_s": (
            float(r.time[last + 1]) if last is not None and last + 1 < r.time.size else None
        ),
    }
