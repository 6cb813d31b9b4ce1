"""A report drawn on two processes (``write_report(workers=2)``: about half of its
figures and the animation in a forked process) writes the same files as on one.

It runs in a new process of its own: a report forks only from a process with no other
Python thread, and the tests before it may leave idle pool threads behind."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from drake_jump.analysis.report import ANIMATION

SCRIPT = textwrap.dedent(
    """
    import os, sys, warnings
    from pathlib import Path
    from tqdm import tqdm

    import drake_jump
    from drake_jump.analysis import drawing, report
    from drake_jump.studies import runner  # noqa: F401 - its progress bars' settings

    # Python warns of any fork of a process with an OS thread besides the main one (an
    # idle pool of a native library here); the child only draws with matplotlib
    warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
    out = Path(sys.argv[1])
    model = drake_jump.load_model("revised")
    times = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
    runs = {
        "a": drake_jump.simulate(model, times),
        "ramp": drake_jump.simulate(model, times, ramp_rate=20.0),
    }
    models = {name: model for name in runs}
    options = dict(formats=("png",), animation=True, replay=False,
                   figure_names=("stick", "work", "energy"))
    tqdm(total=1, disable=True).close()  # as a study's bar without a terminal: no thread
    print("can fork", drawing.can_fork())
    one = report.write_report(runs, out / "one", models=models, workers=1, **options)
    two = report.write_report(runs, out / "two", models=models, workers=2, **options)
    print("same list", one.files == two.files)
    parent = os.getpid()
    real = report.save_figure

    def fails_in_the_child(*args, **kwargs):
        if os.getpid() != parent:
            raise RuntimeError("a failure in the forked process")
        return real(*args, **kwargs)

    report.save_figure = fails_in_the_child
    report.write_report(runs, out / "redrawn", models=models, workers=2, **options)
    """
)


def _files(folder: Path) -> dict[str, bytes]:
    return {
        p.name: p.read_bytes() for p in folder.iterdir() if p.suffix in (".png", ".gif", ".csv")
    }


def test_two_processes_write_the_same_files_as_one(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, check=True
    )
    # the fork is taken (else this checks nothing) and both list the same files
    assert done.stdout.split("\n")[:2] == ["can fork True", "same list True"], done.stdout
    one, two = _files(tmp_path / "one"), _files(tmp_path / "two")
    assert set(one) >= {"stick.png", "work.png", "energy.png", ANIMATION}
    assert one == two  # byte for byte: PNG pixels, the GIF and the tables
    # a failed share of the forked process is drawn again here: the same files again
    assert _files(tmp_path / "redrawn") == one


STUDY_SCRIPT = textwrap.dedent(
    """
    import os, sys, warnings
    from dataclasses import replace
    from pathlib import Path

    from drake_jump.studies import folder, runner
    from drake_jump.studies.format import study_from_dict

    warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
    out = Path(sys.argv[1])
    early = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
    study = study_from_dict({
        "name": "pair",
        "conditions": [
            {"name": "early", "control": {"switch_times": early}},
            {"name": "late", "control": {"switch_times": [t + 0.01 for t in early]}},
        ],
        "comparisons": [{
            "name": "later", "keys": ["apex_height_m"], "report": True,
            "pairs": [{"baseline": "early", "condition": "late", "label": "10 ms"}],
        }],
    })
    one = runner.StudyOptions(workers=1, progress=False, animation=False, replay=False,
                              formats=("png",), command="drake-jump study pair")
    outcome = runner.run_study(study, out / "one", one)
    two = replace(one, workers=2)
    parent = os.getpid()
    real = folder.write_report

    def noted(results, out_dir, **kwargs):
        if Path(out_dir).name == "report":  # the report of all conditions
            (out / "main_report_pid").write_text(str(os.getpid()))
        return real(results, out_dir, **kwargs)

    folder.write_report = noted
    runner.write_study_folder(outcome, out / "two", two)
    print("main report forked", (out / "main_report_pid").read_text() != str(parent))

    def fails_in_the_child(*args, **kwargs):
        if os.getpid() != parent:
            raise RuntimeError("a failure in the forked process")
        return real(*args, **kwargs)

    folder.write_report = fails_in_the_child
    runner.write_study_folder(outcome, out / "redrawn", two)
    """
)


def _tree(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.suffix in (".png", ".gif", ".csv")
    }


@pytest.mark.heavy
def test_a_study_folder_written_on_two_processes_is_the_one_written_on_one(tmp_path):
    """With two drawing processes the study's report of all conditions is written in a
    forked one while the pairs' reports are written here: the same files."""
    done = subprocess.run(
        [sys.executable, "-c", STUDY_SCRIPT, str(tmp_path)],
        capture_output=True,
        text=True,
        check=True,
    )
    # the fork is taken (else this checks nothing)
    assert "main report forked True" in done.stdout.split("\n"), done.stdout
    one = _tree(tmp_path / "one")
    assert {"report/muscles.png", "report/work.csv", "comparisons/later/10_ms/work.png"} <= set(one)
    assert _tree(tmp_path / "two") == one
    assert _tree(tmp_path / "redrawn") == one
