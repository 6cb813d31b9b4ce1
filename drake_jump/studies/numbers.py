"""The numbers of a jump that a study compares, and how they are shown.

Every condition's summary in a study is the jump's summary
(:func:`drake_jump.sim.summary.summarize`, the keys of ``drake-jump simulate --json``)
plus the numbers of its *propulsion phase*, from the lowest CM position to take-off
(:func:`propulsion_numbers`; docs/model.md section 4). For a squat jump, which starts at
rest in its lowest position, that phase is the whole push-off; a countermovement jump
first sinks and is still moving at its lowest point. Bobbert & Casius (2005) compare the
two jumps in these terms: the MTC work of the propulsion phase, its efficacy (effective
energy gained / MTC work), and the active state of each MTC at the start of its final
shortening.

:data:`COMPARABLE` lists the keys a comparison may name, with their labels and formats.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_jump.model.skeleton import effective_energy
from drake_jump.sim.result import SimulationResult
from drake_jump.sim.summary import lowest_cm
from drake_jump.util.checks import keyed


def propulsion_numbers(result: SimulationResult) -> dict[str, Any]:
    """The numbers of ``result``'s propulsion phase (lowest CM position to take-off):

    - ``propulsion_mtc_work_J`` / ``propulsion_ce_work_J`` (by MTC) and
      ``propulsion_work_J`` (their total): MTC and CE work in that phase, J;
    - ``countermovement_mtc_work_J`` (by MTC): MTC work before it, J;
    - ``propulsion_effective_energy_gain_J``: effective energy (potential energy plus
      the kinetic energy of the vertical CM velocity) at take-off minus at the lowest
      CM position, J; ``propulsion_efficacy``: that gain / ``propulsion_work_J``;
    - ``other_kinetic_energy_at_lowest_cm_J`` / ``..._at_takeoff_J``: kinetic energy
      not in the CM's vertical motion (segment rotation, horizontal and relative
      motion), J: zero at the lowest point of a jump that starts there at rest;
    - ``propulsion_heel_work_J``: work of the heel contact in the phase, J, and
      ``lowest_heel_work_J``: the minimum of the heel's cumulative work, J (at most
      this much was stored in its spring at some instant); both 0 without heel contact;
    - ``total_mass_kg``: the body's mass (what a height difference is worth in J).
    """
    k, _, _ = lowest_cm(result)
    mass = result.total_mass
    e_eff = effective_energy(mass, result.cm_position[:, 1], result.cm_velocity[:, 1])
    work = result.mtc_work[-1] - result.mtc_work[k]
    ce_work = result.ce_work[-1] - result.ce_work[k]
    gain = float(e_eff[-1] - e_eff[k])
    other = result.kinetic_energy - 0.5 * mass * result.cm_velocity[:, 1] ** 2
    total = float(work.sum())
    heel = result.heel_work
    return {
        "propulsion_mtc_work_J": keyed(work),
        "propulsion_ce_work_J": keyed(ce_work),
        "propulsion_work_J": total,
        "countermovement_mtc_work_J": keyed(result.mtc_work[k]),
        "propulsion_effective_energy_gain_J": gain,
        "propulsion_efficacy": gain / total if total > 0 else 0.0,
        "other_kinetic_energy_at_lowest_cm_J": float(other[k]),
        "other_kinetic_energy_at_takeoff_J": float(other[-1]),
        "propulsion_heel_work_J": float(heel[-1] - heel[k]) if heel is not None else 0.0,
        "lowest_heel_work_J": float(np.min(heel)) if heel is not None else 0.0,
        "total_mass_kg": float(mass),
    }


@dataclass(frozen=True)
class Quantity:
    """How a comparable key is shown."""

    label: str
    """Short name with its unit: ``apex (m)``."""
    value_format: str
    """Format of a value (``{:.4f}``)."""
    difference_scale: float
    """Factor from a difference in the key's unit to the unit it is shown in."""
    difference_unit: str
    difference_format: str
    per_muscle: bool = False
    """The key holds a mapping by MTC (SOL..HAM)."""

    def value(self, v: float | None) -> str:
        return "–" if v is None else self.value_format.format(v)

    def difference(self, d: float | None) -> str:
        return "–" if d is None else self.difference_format.format(self.difference_scale * d)

    @property
    def difference_label(self) -> str:
        name = self.label.rsplit(" (", 1)[0]
        return f"Δ {name} ({self.difference_unit})" if self.difference_unit else f"Δ {name}"


def _height(label: str) -> Quantity:
    return Quantity(label, "{:.4f}", 100.0, "cm", "{:+.2f}")


def _energy(label: str, per_muscle: bool = False) -> Quantity:
    return Quantity(label, "{:.1f}", 1.0, "J", "{:+.1f}", per_muscle)


def _ratio(label: str, per_muscle: bool = False) -> Quantity:
    return Quantity(label, "{:.3f}", 1.0, "", "{:+.3f}", per_muscle)


def _time(label: str, per_muscle: bool = False) -> Quantity:
    return Quantity(label, "{:.4f}", 1000.0, "ms", "{:+.1f}", per_muscle)


COMPARABLE: dict[str, Quantity] = {
    "apex_height_m": _height("apex (m)"),
    "rise_m": _height("rise (m)"),
    "initial_cm_height_m": _height("initial CM (m)"),
    "lowest_cm_height_m": _height("lowest CM (m)"),
    "countermovement_depth_m": _height("countermovement depth (m)"),
    "takeoff_cm_height_m": _height("take-off CM (m)"),
    "takeoff_time_s": _time("take-off (s)"),
    "lowest_cm_time_s": _time("lowest CM time (s)"),
    "takeoff_vertical_velocity_m_s": Quantity(
        "take-off velocity (m/s)", "{:.3f}", 1.0, "m/s", "{:+.3f}"
    ),
    "peak_vertical_grf_N": Quantity("peak vertical GRF (N)", "{:.0f}", 1.0, "N", "{:+.0f}"),
    "total_mtc_work_J": _energy("total MTC work (J)"),
    "effective_energy_gain_J": _energy("effective energy gain (J)"),
    "efficacy_ratio": _ratio("efficacy"),
    "propulsion_work_J": _energy("propulsion work (J)"),
    "propulsion_effective_energy_gain_J": _energy("propulsion effective energy gain (J)"),
    "propulsion_efficacy": _ratio("propulsion efficacy"),
    "other_kinetic_energy_at_lowest_cm_J": _energy("other kinetic energy at lowest CM (J)"),
    "other_kinetic_energy_at_takeoff_J": _energy("other kinetic energy at take-off (J)"),
    "propulsion_heel_work_J": _energy("propulsion heel work (J)"),
    "heel_work_J": _energy("heel work (J)"),
    "mtc_work_J": _energy("MTC work (J)", per_muscle=True),
    "ce_work_J": _energy("CE work (J)", per_muscle=True),
    "se_work_J": _energy("SE work (J)", per_muscle=True),
    "propulsion_mtc_work_J": _energy("propulsion MTC work (J)", per_muscle=True),
    "propulsion_ce_work_J": _energy("propulsion CE work (J)", per_muscle=True),
    "countermovement_mtc_work_J": _energy("countermovement MTC work (J)", per_muscle=True),
    "active_state_at_start_of_shortening": _ratio(
        "active state at the start of shortening", per_muscle=True
    ),
    "active_state_at_lowest_cm": _ratio("active state at lowest CM", per_muscle=True),
    "start_of_shortening_s": _time("start of shortening (s)", per_muscle=True),
    "switch_times_s": _time("switch-on time (s)", per_muscle=True),
    "stim0": _ratio("STIM0", per_muscle=True),
}
"""The keys a comparison may name (a condition's summary holds them), and how each is
shown: heights in m with differences in cm, work in J, times in s with differences in
ms; ``per_muscle`` keys are mappings by MTC."""

DEFAULT_KEYS: tuple[str, ...] = ("apex_height_m", "total_mtc_work_J", "efficacy_ratio")
"""The keys of a named comparison that gives none."""
