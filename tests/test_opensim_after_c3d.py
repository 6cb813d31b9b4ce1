"""The OpenSim export after ezc3d has written and read a C3D file in the same process
(both are SWIG modules, and share SWIG's record of std::vector<std::string>)."""

from __future__ import annotations

import numpy as np
import pytest

import drake_jump
from drake_jump.export.opensim import to_opensim

osim = pytest.importorskip("opensim")
ezc3d = pytest.importorskip("ezc3d")


def test_the_opensim_export_works_after_a_c3d_file_was_written(tmp_path):
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("toe", "heel")
    c3d["data"]["points"] = np.zeros((4, 2, 3))
    c3d.write(str(tmp_path / "trial.c3d"))
    ezc3d.c3d(str(tmp_path / "trial.c3d"))
    path = tmp_path / "jumper.osim"
    assert to_opensim(drake_jump.load_model("revised"), path) == path
    assert osim.Model(str(path)).getMuscles().getSize() == 6
