"""Writes tests/data/opensim_forward_run.json: the exported jumper simulated forward in
OpenSim, the record tests/test_opensim.py::test_forward_simulation_in_opensim checks.

The run is that of the test: ``drake_jump.export.opensim.simulate_in_opensim`` of the
revised model exported by ``to_opensim``, from drake_jump's initial state with the
optimal switch times (seed 0 of tests/data/redesign_baseline.json), to drake_jump's
take-off time, at OpenSim's integrator accuracy 1e-6 (the function's default). It
records the apex (CM height + max(vz, 0)^2 / 2g at the end), the vertical CM velocity
at the end (drake_jump's take-off), and the CM height and vertical velocity at a few
times (linear interpolation of OpenSim's recorded states, steps of about 1.5 ms); the
same numbers at accuracy 1e-5 and 1e-7 (the spread a 10x change of the integrator's
accuracy makes, the ground of the test's tolerances); drake_jump's own jump at the same
times; and what produced it (versions, commit, machine).

    .venv/bin/python tests/data/opensim_forward_run.py
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

import drake_jump
from drake_jump.control.switch_time import SwitchTimeControl
from drake_jump.export.opensim import import_opensim, simulate_in_opensim, to_opensim
from drake_jump.model.params import MUSCLE_NAMES
from drake_jump.model.skeleton import GRAVITY

DATA = Path(__file__).parent
OUT = DATA / "opensim_forward_run.json"
SAMPLE_TIMES_S = (0.05, 0.10, 0.15, 0.20, 0.25)
"""s: where the CM trajectory is recorded (the push-off lasts 0.276 s)."""
ACCURACY = 1e-6
"""simulate_in_opensim's default, the test's run."""
COARSER, FINER = 1e-5, 1e-7
"""10x either side of ACCURACY."""


def switch_times() -> list[float]:
    """s, SOL..HAM: the reference's optimum (redesign_baseline.json, seed 0)."""
    record = json.loads((DATA / "redesign_baseline.json").read_text())
    return [record["optimize"]["seed_0"]["switch_times_s"][m] for m in MUSCLE_NAMES]


def numbers(time_s, cm_z, cm_vz) -> dict:
    """Apex, end velocity and the samples of one trajectory (time, CM z, CM vz)."""
    return {
        "apex_height_m": float(cm_z[-1] + max(float(cm_vz[-1]), 0.0) ** 2 / (2.0 * GRAVITY)),
        "end_cm_height_m": float(cm_z[-1]),
        "end_vertical_velocity_m_s": float(cm_vz[-1]),
        "cm_height_m": [float(z) for z in np.interp(SAMPLE_TIMES_S, time_s, cm_z)],
        "cm_vertical_velocity_m_s": [float(v) for v in np.interp(SAMPLE_TIMES_S, time_s, cm_vz)],
    }


def _git(*args: str) -> str:
    root = DATA.parents[1]
    return subprocess.run(
        ["git", *args], cwd=root, capture_output=True, text=True, check=True
    ).stdout.rstrip()


def main() -> None:
    osim = import_opensim()
    model = drake_jump.load_model("revised")
    control = SwitchTimeControl.create(switch_times())
    ours = drake_jump.simulate(model, control)
    t_to = float(ours.summary["takeoff_time_s"])
    runs = {}
    with tempfile.TemporaryDirectory() as folder:
        path = to_opensim(model, Path(folder) / "jumper.osim")
        for accuracy in (ACCURACY, COARSER, FINER):
            run = simulate_in_opensim(path, model, control, ours.initial_state, t_to, accuracy)
            runs[accuracy] = numbers(run.time, run.cm_position[:, 1], run.cm_velocity[:, 1])
            runs[accuracy]["recorded_states"] = len(run.time)
            if accuracy == ACCURACY:
                assert abs(runs[accuracy]["apex_height_m"] - run.apex_height_m) < 1e-12
    record = {
        "description": (
            "The revised model exported to OpenSim (to_opensim) and simulated forward in "
            "OpenSim (simulate_in_opensim) from drake_jump's initial state with the optimal "
            "switch times of redesign_baseline.json (seed 0) to drake_jump's take-off "
            "time. apex = CM z + max(vz, 0)^2 / 2g at the end; samples are linear "
            "interpolations of OpenSim's recorded states. 'opensim' is the run at accuracy "
            "1e-6 (the test's); 'opensim_accuracy_1e-05' and 'opensim_accuracy_1e-07' the "
            "same run at 10x coarser and finer integrator accuracy; 'drake_jump' is "
            "drake_jump.simulate of the same control (the Diagram)."
        ),
        "command": ".venv/bin/python tests/data/opensim_forward_run.py",
        "function": "drake_jump.export.opensim.simulate_in_opensim",
        "recorded": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "package_version": drake_jump.__version__,
        "package_commit": _git("rev-parse", "HEAD"),
        "uncommitted_changes_to_package_and_model": _git(
            "status", "--porcelain", "--", "drake_jump", "sdf"
        ).splitlines(),
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "processor": platform.machine(),
            "versions": {
                "opensim": osim.GetVersionAndDate(),
                "drake": metadata.version("drake"),
                "numpy": np.__version__,
            },
        },
        "model": "revised",
        "switch_times_s": dict(zip(MUSCLE_NAMES, control.switch_on_times.tolist(), strict=True)),
        "end_time_s": t_to,
        "accuracy": ACCURACY,
        "sample_times_s": list(SAMPLE_TIMES_S),
        "opensim": runs[ACCURACY],
        "opensim_accuracy_1e-05": runs[COARSER],
        "opensim_accuracy_1e-07": runs[FINER],
        "drake_jump": numbers(ours.time, ours.cm_position[:, 1], ours.cm_velocity[:, 1])
        | {"apex_height_m": float(ours.summary["apex_height_m"])},
    }
    OUT.write_text(json.dumps(record, indent=2) + "\n")
    main_run = runs[ACCURACY]
    print(
        f"{OUT}: OpenSim apex {main_run['apex_height_m']:.5f} m, end vz "
        f"{main_run['end_vertical_velocity_m_s']:.4f} m/s; drake_jump apex "
        f"{ours.summary['apex_height_m']:.5f} m",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()
