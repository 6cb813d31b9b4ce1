"""Writes tests/data/subject_trial.csv: a synthetic force-plate trial of a squat jump.

Not a measurement: the jump of the model scaled to a subject (75 kg, 1.78 m, maximal
isometric moments ankle 300, knee 420, hip 500 N m), with STIM rising at 5/s as human
jumpers' does (Bobbert et al. 2008) and the reference's optimal switch times, sampled at
1 kHz on two plates with 3 N of noise each, after 1 s of quiet standing, with a landing.
notebooks/08_subject.ipynb compares the scaled model's optimum with it.

    .venv/bin/python tests/data/subject_trial.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import drake_jump
from drake_jump.analysis.forceplate import simulated_trial, write_trial
from drake_jump.model.params import load_parameters
from drake_jump.model.scaling import Subject, scale_parameters, write_scaled

SUBJECT = Subject(75.0, 1.78, isometric_moments={"ankle": 300.0, "knee": 420.0, "hip": 500.0})
SWITCH_TIMES = (0.02468, 0.03894, 0.0, 0.10846, 0.03136, 0.03045)
"""s, SOL..HAM: the reference's optimum (tests/data/redesign_baseline.json, seed 0)."""
RAMP_RATE = 5.0
OUT = Path(__file__).with_name("subject_trial.csv")


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        scaled = scale_parameters(load_parameters("revised"), SUBJECT)
        parameters = write_scaled(scaled, Path(folder) / "subject.yaml")
        model = drake_jump.load_model(parameters.source)
        control = drake_jump.SwitchTimeControl.create(list(SWITCH_TIMES), RAMP_RATE)
        jump = drake_jump.simulate(model, control)
    sim = simulated_trial(jump, rate_hz=1000.0, both_legs=True, noise_n=3.0, seed=2026)
    comment = (
        "drake_jump synthetic force-plate trial (not a measurement): the model scaled to "
        "75 kg, 1.78 m, isometric moments ankle 300, knee 420, hip 500 N m;\n"
        f"STIM rising at {RAMP_RATE:g}/s from the reference's optimal switch times; 1 kHz, "
        "two plates, 3 N noise each (seed 2026); made by tests/data/subject_trial.py\n"
        f"simulated take-off {sim.takeoff_time_s:.6f} s; CM rise from take-off to apex "
        f"{sim.rise_after_takeoff_m:.5f} m; apex {jump.summary['apex_height_m']:.5f} m"
    )
    write_trial(sim.trial, OUT, comment)
    print(
        f"{OUT}: {sim.trial.time.size} samples; rise after take-off "
        f"{sim.rise_after_takeoff_m:.4f} m, apex {jump.summary['apex_height_m']:.4f} m"
    )


if __name__ == "__main__":
    main()
