"""A report drawn on two processes (``write_report(workers=2)``: about half of its
figures and the animation in a forked process) writes the same files as on one."""

from __future__ import annotations

import os

import pytest

import drake_jump
from drake_jump.analysis import report

pytestmark = pytest.mark.filterwarnings(
    # Python warns of any fork of a process with an OS thread besides the main one (an
    # idle pool of a native library here); the child only draws with matplotlib
    "ignore:This process .* is multi-threaded, use of fork:DeprecationWarning"
)

OPTIONS = {
    "formats": ("png",),
    "animation": True,
    "replay": False,
    "figure_names": ("stick", "work", "energy"),
}


@pytest.fixture(scope="module")
def conditions(run_a, model, run_a_switch_times):
    return {"run A": run_a, "ramp": drake_jump.simulate(model, run_a_switch_times, ramp_rate=20.0)}


def _files(folder):
    return {
        p.name: p.read_bytes() for p in folder.iterdir() if p.suffix in (".png", ".gif", ".csv")
    }


def test_two_processes_write_the_same_files_as_one(conditions, model, tmp_path):
    assert report._can_fork()  # else the report is drawn here alone and this checks nothing
    models = {name: model for name in conditions}
    one = report.write_report(conditions, tmp_path / "one", models=models, workers=1, **OPTIONS)
    two = report.write_report(conditions, tmp_path / "two", models=models, workers=2, **OPTIONS)
    assert one.files == two.files
    a, b = _files(tmp_path / "one"), _files(tmp_path / "two")
    assert set(a) >= {"stick.png", "work.png", "energy.png", report.ANIMATION}
    assert a == b  # byte for byte: PNG pixels, the GIF and the tables


def test_a_failed_child_share_is_drawn_again_here(conditions, model, tmp_path, monkeypatch):
    """If the forked process fails, this process draws its figures itself."""
    parent = os.getpid()
    real = report.save_figure

    def fails_in_the_child(*args, **kwargs):
        if os.getpid() != parent:
            raise RuntimeError("a failure in the forked process")
        return real(*args, **kwargs)

    monkeypatch.setattr(report, "save_figure", fails_in_the_child)
    models = {name: model for name in conditions}
    out = report.write_report(conditions, tmp_path / "r", models=models, workers=2, **OPTIONS)
    for name in ("stick.png", "work.png", "energy.png", report.ANIMATION):
        assert (tmp_path / "r" / name).stat().st_size > 0
    assert set(out.files) >= {"stick.png", "work.png", "energy.png"}
