"""Every notebook executes without error in fast mode (DRAKE_JUMP_FAST=1: small optimiser
budgets), is stored with its outputs cleared, and shows the right numbers.

The numbers are read from the executed cells' outputs (printed text, displayed
Markdown tables, a cell's value) and checked against what fast mode guarantees: the
runs that do not depend on a budget (the model, run A, the standing equilibrium, a
given countermovement jump) against the published figures, the redesign's record or
a fresh simulation in this process; the optimisations (tiny budgets, so not their
optima) against their bounds (budget, start point) and against re-simulations of the
controls they report. Where the exact control a notebook found is needed, the test
appends one cell that prints it (``PROBES``; the stored notebooks stay clean).
Each notebook needs a check here (``CHECKS``).
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import nbformat
import pytest
import yaml
from nbclient import NotebookClient

import drake_jump
from drake_jump import MUSCLE_NAMES
from drake_jump.analysis.forceplate import analyse_trial, read_trial
from drake_jump.demo.jump import simulate_demo
from drake_jump.demo.model import build_demo_diagram

from .conftest import DATA

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
PUBLISHED = yaml.safe_load((DATA / "published_runs.yaml").read_text())
BASELINE = json.loads((DATA / "redesign_baseline.json").read_text())
PROBE_MARK = "DRAKE_JUMP_NOTEBOOK_PROBE "
FAST_BUDGET_BOUND = 1000
"""Jumps per optimisation in fast mode are far fewer than this (the full studies' budgets
are 5000-6000): an evaluation count above it means fast mode was not in effect."""


def apply_manipulations(parameters, manipulations):
    """The package's ``apply_manipulations`` (``.parameters``, ``.manipulations``,
    ``.settings.posture_name``, ``.settings.ramp_rate``): the one internal import here."""
    from drake_jump.model.manipulations import apply_manipulations as apply

    return apply(parameters, manipulations)


# ----------------------------------------------------------------------------- running

_PROBE_CODE = """
import json as _json
def _plain(o):
    return o.tolist() if hasattr(o, "tolist") else str(o)
print({mark!r} + _json.dumps({expression}, default=_plain))
"""
PROBES = {
    "03_optimisation": "{'budget': budget}",
    "04_strengthening": "{'summaries': outcome.summaries()}",
    "05_manipulations": "{'reference_switch_times': list(reference.switch_times_s)}",
}
"""Per notebook: an expression of its variables that the appended cell prints."""


class Executed:
    """An executed notebook: each code cell's text outputs, and the probe's values."""

    def __init__(self, nb, probe: bool) -> None:
        cells = [c for c in nb.cells if c.cell_type == "code"]
        self.probe = None
        if probe:
            text = self._text(cells.pop())
            (line,) = [x for x in text.splitlines() if x.startswith(PROBE_MARK)]
            self.probe = json.loads(line[len(PROBE_MARK) :])
        self.cells = [self._text(c) for c in cells]
        self.text = "\n".join(self.cells)

    @staticmethod
    def _text(cell) -> str:
        parts = []
        for o in cell.outputs:
            if o.output_type == "stream":
                parts.append(o.text)
            elif o.output_type in ("execute_result", "display_data"):
                for kind in ("text/markdown", "text/plain"):
                    if kind in o.data and not o.data[kind].startswith("<IPython"):
                        parts.append(o.data[kind])
                        break
        return "\n".join(parts)

    def number(self, pattern: str) -> float:
        """The number of the one match of ``pattern`` (its first group)."""
        found = re.findall(pattern, self.text, flags=re.M)
        assert len(found) == 1, f"{pattern!r}: {len(found)} matches in the outputs"
        return float(found[0])

    def table(self, first_header: str) -> list[dict[str, str]]:
        """The rows of the Markdown table whose first column is ``first_header``."""
        lines = self.text.splitlines()
        for i, line in enumerate(lines):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if line.startswith("|") and cells[0] == first_header:
                rows = []
                for row in lines[i + 2 :]:
                    if not row.startswith("|"):
                        break
                    values = [c.strip() for c in row.strip().strip("|").split("|")]
                    rows.append(dict(zip(cells, values, strict=True)))
                return rows
        raise AssertionError(f"no table starting with {first_header!r} in the outputs")


def execute(path: Path, tmp_path: Path, monkeypatch) -> Executed:
    monkeypatch.setenv("DRAKE_JUMP_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    probe = PROBES.get(path.stem)
    if probe is not None:
        code = _PROBE_CODE.format(mark=PROBE_MARK, expression=probe)
        nb.cells.append(nbformat.v4.new_code_cell(code))
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors, [f"{e.ename}: {e.evalue}" for e in errors]
    return Executed(nb, probe is not None)


# ----------------------------------------------------------------------------- checks


def check_01_model(out: Executed) -> None:
    """The parameter table and the squat equilibrium as printed, against the parameter
    file (at the printed precision) and the published equilibrium (STIM0 and l_CE/l_opt
    within 5e-4, F_SE within 0.5 N: the tolerances of the two independent
    implementations, tests/test_regression.py)."""
    params = drake_jump.load_parameters("revised")
    assert out.number(r"total mass ([\d.]+) kg") == pytest.approx(
        drake_jump.load_model("revised").total_mass, abs=5e-5
    )
    rows = {}
    for line in out.text.splitlines():
        m = re.match(r"(SOL|GAS|VAS|RF|GLU|HAM)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s*$", line)
        if m:
            rows[m[1]] = [float(v) for v in m.groups()[1:]]
    assert list(rows) == list(MUSCLE_NAMES)
    for m in params.muscles:
        fmax, lopt, slack = rows[m.name]
        assert fmax == pytest.approx(m.max_isometric_force, abs=0.5)
        assert lopt == pytest.approx(m.optimal_ce_length, abs=5e-4)
        assert slack == pytest.approx(m.tendon_slack_length, abs=5e-5)
    ref = PUBLISHED["revised_squat_equilibrium"]
    pattern = r"(\w+)\s+STIM0 ([\d.]+)\s+l_CE/l_opt ([\d.]+)\s+F_SE\s+([\d.]+) N"
    found = re.findall(pattern, out.text)
    assert [f[0] for f in found] == list(MUSCLE_NAMES)
    for i, (_, stim0, lce, force) in enumerate(found):
        assert float(stim0) == pytest.approx(ref["stim0"][i], abs=5e-4)
        assert float(lce) == pytest.approx(ref["lce_rel0"][i], abs=5e-4)
        assert float(force) == pytest.approx(ref["tendon_force_N"][i], abs=0.5)


def check_02_one_jump(out: Executed) -> None:
    """Run A's figures (the value of the first cell, in full precision) against the
    redesign's record at 1e-9 (deterministic arithmetic, tests/test_redesign_baseline.py)
    and the published figures (at their tolerances, tests/test_regression.py); the
    energy balance as printed below 0.05 J (tests/test_invariants.py)."""
    shown = ast.literal_eval(out.cells[0].strip())
    record = BASELINE["run_a"]["diagram"]
    published = PUBLISHED["stored_run_A"]["outputs_at_crossing"]
    for key in ("apex_height_m", "takeoff_time_s", "efficacy_ratio"):
        assert shown[key] == pytest.approx(record[key], abs=1e-9), key
    assert shown["total_mtc_work_J"] == pytest.approx(record["total_mtc_work_J"], abs=1e-6)
    assert shown["apex_height_m"] == pytest.approx(published["apex_height_m"], abs=1e-3)
    assert shown["takeoff_time_s"] == pytest.approx(published["takeoff_time_s"], abs=2e-3)
    assert shown["efficacy_ratio"] == pytest.approx(published["efficacy_ratio"], abs=0.005)
    residual = out.number(r"energy balance residual: (\S+) J")
    assert abs(residual) < 0.05
    assert out.number(r"of ([\d.]+) J MTC work") == pytest.approx(
        shown["total_mtc_work_J"], abs=0.05
    )


def check_03_optimisation(out: Executed) -> None:
    """Three back ends with a budget of ``budget`` jumps each. Fast mode guarantees no
    optimum, but: no back end exceeds its budget; NLopt's first jump is its start (run
    A's switch times), so it is at least as high as the published apex of run A's times
    from the squat equilibrium (less 0.01 mm between the engines); the polish of
    CMA-ES's best is no lower than that best; the best re-simulated on the Diagram is the
    best engine apex (within the printed 0.1 mm and the engines' 0.01 mm); and the
    printed relative switch times (rounded to 0.1 ms) give that apex again within 1 mm
    (the apex changes by at most ~2 mm per ms of one switch time: the sensitivity
    table of the strengthening study)."""
    budget = out.probe["budget"]
    results = {}
    pattern = r"^(cmaes\+nlopt|cmaes|nlopt)\s+apex ([\d.]+) m\s+(\d+) jumps"
    for method, apex, jumps in re.findall(pattern, out.text, flags=re.M):
        results[method] = (float(apex), int(jumps))
    assert set(results) == {"cmaes", "nlopt", "cmaes+nlopt"}
    for method, (_, jumps) in results.items():
        assert 0 < jumps <= budget, method
    start = PUBLISHED["revised_squat_equilibrium"]["apex_with_stored_run_A_switch_times_m"]
    assert results["nlopt"][0] >= start - 5e-4  # published to 0.1 mm
    assert results["cmaes+nlopt"][0] >= results["cmaes"][0]
    best = max(apex for apex, _ in results.values())
    diagram_apex = out.number(r"^apex ([\d.]+) m; efficacy")
    assert diagram_apex == pytest.approx(best, abs=5e-5 + 5e-6 + 1e-5)
    (line,) = [x for x in out.text.splitlines() if x.startswith("{") and x.endswith("ms")]
    relative = [
        float(v)
        for v in re.findall(r"'(?:SOL|GAS|VAS|RF|GLU|HAM)': (?:np\.float64\()?([\d.]+)", line)
    ]
    assert len(relative) == 6 and min(relative) == 0.0
    model = drake_jump.load_model("revised")
    again = drake_jump.simulate(model, [t / 1000 for t in relative]).summary["apex_height_m"]
    assert again == pytest.approx(diagram_apex, abs=1e-3)


def _switch_times(summary: dict) -> list[float]:
    times = summary.get("switch_times_s")
    if times is None:
        times = summary["control"]["switch_times_s"]
    return [times[m] for m in MUSCLE_NAMES] if isinstance(times, dict) else list(times)


def check_04_strengthening(out: Executed) -> None:
    """The study's summary table in fast mode: every condition ok, within the fast budget,
    rising from the squat posture's CM height (published, 0.7361 m; apex - rise within
    the printed rounding); each row's apex is the Diagram jump of that condition's
    control, re-simulated here (the condition not re-optimised with the reference's
    switch times on the strengthened model) within the printed 0.1 mm; and the switch
    time table shows the reference's times for the condition not re-optimised."""
    rows = {r["condition"]: r for r in out.table("condition")}
    assert list(rows) == ["reference", "stronger_not_reoptimised", "stronger_reoptimised"]
    start = PUBLISHED["stored_run_A"]["outputs"]["initial_cm_height_m"]
    for name, row in rows.items():
        assert row["status"] == "ok", name
        apex, rise = float(row["apex (m)"]), float(row["rise (m)"])
        assert apex - rise == pytest.approx(start, abs=1.5e-4), name
        if row["evaluations"] not in ("—", "-", ""):
            assert 0 < int(row["evaluations"]) <= FAST_BUDGET_BOUND, name
    assert rows["stronger_not_reoptimised"]["evaluations"] in ("—", "-", "")
    summaries = out.probe["summaries"]
    reference_times = _switch_times(summaries["reference"])
    revised = drake_jump.load_parameters("revised")
    stronger = apply_manipulations(revised, ["strengthen:VAS,RF:1.2"]).parameters
    jumps = {
        "reference": (revised, reference_times),
        "stronger_not_reoptimised": (stronger, reference_times),
        "stronger_reoptimised": (stronger, _switch_times(summaries["stronger_reoptimised"])),
    }
    for name, (parameters, times) in jumps.items():
        apex = drake_jump.simulate(drake_jump.Model(parameters), times).summary["apex_height_m"]
        assert float(rows[name]["apex (m)"]) == pytest.approx(apex, abs=5e-5 + 1e-9), name
    tables = [t for t in _all_tables(out) if t and "order" in t[0]]  # the first: relative
    # the rows of times relative to the first switch (not the rows of changes)
    relative = {
        r["condition"]: [r[f"{m} (ms)"] for m in MUSCLE_NAMES]
        for r in tables[0]
        if not r["times"].startswith("change")
    }
    assert relative["stronger_not_reoptimised"] == relative["reference"]


def _all_tables(out: Executed) -> list[list[dict[str, str]]]:
    """Every Markdown table of the outputs, as rows of header: value."""
    tables, lines = [], out.text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in lines[i].strip().strip("|").split("|")]
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                values = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                rows.append(dict(zip(header, values, strict=True)))
                i += 1
            tables.append(rows)
        else:
            i += 1
    return tables


def check_05_manipulations(out: Executed) -> None:
    """Each manipulation's apex with the reference's optimal switch times ("old
    control"), against a re-simulation here of the manipulated model with those times,
    posture and ramp rate (within the printed 0.1 mm); every manipulation valid; the
    re-optimised jumps take off (their apex is above the squat posture's CM)."""
    times = out.probe["reference_switch_times"]
    rows = re.findall(r"^(\S.*?)\s+([\d.]+)\s+([\d.]+)$", out.text, flags=re.M)
    shown = {label.strip(): (float(old), float(new)) for label, old, new in rows}
    assert "invalid" not in out.text
    revised = drake_jump.load_parameters("revised")
    start = PUBLISHED["stored_run_A"]["outputs"]["initial_cm_height_m"]
    expected = ["tendon-compliance:ALL:1.5", "monoarticular-gas", "posture:depth=0.9"]
    expected += ["ramp-rate:8", "one-leg + posture:depth=1"]
    assert list(shown) == expected
    for label, (old, new) in shown.items():
        applied = apply_manipulations(revised, label.split(" + "))
        model = drake_jump.Model(applied.parameters, manipulations=applied.manipulations)
        s = drake_jump.simulate(
            model,
            times,
            posture=applied.settings.posture_name,
            ramp_rate=applied.settings.ramp_rate,
        ).summary
        assert old == pytest.approx(s["apex_height_m"], abs=5e-5 + 1e-9), label
        assert new > start - 0.1, label  # a deeper start posture is up to ~7 cm lower


def check_06_countermovement(out: Executed) -> None:
    """The standing equilibrium (weight, heel force, STIM0) and the standing test (at
    rest within 1e-6 rad, tests/test_heel_contact.py), the given countermovement jump
    re-simulated here (apex, lowest CM, heel-off and take-off times within the printed
    precision; its energy balance below 0.5 % of the MTC work), and the study's table in
    fast mode: every condition ok and within the fast budget, every CMJ rising from the
    standing CM height of the jump above."""
    model = drake_jump.load_countermovement_model("revised")
    weight = model.total_mass * 9.81
    assert out.number(r"of a weight of (\d+) N") == pytest.approx(weight, abs=0.5)
    heel = out.number(r"heel force (\d+) N")
    assert heel == pytest.approx(model.equilibrium("standing").heel_force, abs=0.5)
    assert 0.0 < heel < weight
    assert out.number(r"largest change of a joint angle in 1 s: (\S+) rad") < 1e-6
    control = drake_jump.CountermovementControl.create(
        off_times=[0.0] * 6, on_times=[0.25, 0.25, 0.25, 0.25, 0.22, 0.22]
    )
    s = drake_jump.simulate(model, control).summary
    assert out.number(r"^apex ([\d.]+) m, lowest CM") == pytest.approx(s["apex_height_m"], abs=5e-5)
    assert out.number(r"lowest CM ([\d.]+) m") == pytest.approx(s["lowest_cm_height_m"], abs=5e-5)
    assert out.number(r"heel off at ([\d.]+) s") == pytest.approx(s["heel_off_time_s"], abs=5e-4)
    assert out.number(r"take-off at ([\d.]+) s") == pytest.approx(s["takeoff_time_s"], abs=5e-4)
    residual = out.number(r"energy balance residual (\S+) J")
    assert abs(residual) < 0.005 * out.number(r"\(MTC work ([\d.]+) J")
    rows = out.table("condition")
    assert rows and all(r["status"] == "ok" for r in rows)
    standing_cm = s["initial_cm_height_m"]
    for row in rows:
        assert 0 < int(row["evaluations"]) <= FAST_BUDGET_BOUND, row["condition"]
        if row["condition"].startswith("CMJ"):
            apex, rise = float(row["apex (m)"]), float(row["rise (m)"])
            assert apex - rise == pytest.approx(standing_cm, abs=1.5e-4), row["condition"]


def check_07_demo_efficacy(out: Executed) -> None:
    """The demonstration sweep: every energy residual below 1e-6 of the spring energy, the
    best wire length interior and above the model without a wire, the apex of the best
    re-simulated here, and the same energy released at every length that left the floor."""
    assert out.number(r"largest energy residual: (\S+) of the spring") < 1e-6
    rows = out.table("wire length (m)")
    wired = [r for r in rows if r["wire length (m)"] != "none"]
    apex = [float(r["apex (m)"]) for r in wired]
    best = max(range(len(apex)), key=apex.__getitem__)
    assert 0 < best < len(apex) - 1
    none = [r for r in rows if r["wire length (m)"] == "none"]
    assert none and apex[best] > float(none[0]["apex (m)"])
    released = [float(r["spring released (J)"]) for r in wired]
    assert max(released) - min(released) < 0.005 * max(released)
    length = out.number(r"best wire length ([\d.]+) m")
    jump = simulate_demo(build_demo_diagram(), length)
    assert out.number(r"best wire length [\d.]+ m: apex ([\d.]+) m") == pytest.approx(
        jump.numbers["apex_height_m"], abs=5e-5
    )


def check_08_subject(out: Executed) -> None:
    """The subject's set as printed (total mass 75 kg, the agonists' moments at F_max
    equal to the measured ones); the shipped trial's metrics as recomputed here, and
    its impulse height within 5 mm of the rise its header states; the optimisation
    within the fast budget; the model's impulse height within 5 mm of its simulated rise
    after take-off; the table and the difference as printed."""
    assert out.number(r"subject total mass ([\d.]+) kg") == pytest.approx(75.0, abs=5e-4)
    for joint, value in (("ankle", 300.0), ("knee", 420.0), ("hip", 500.0)):
        assert out.number(rf"{joint} ([\d.]+) N m") == pytest.approx(value, abs=0.05)
    path = DATA / "subject_trial.csv"
    m = analyse_trial(read_trial(path)).metrics
    impulse = out.number(r"athlete: height by impulse ([\d.]+) m")
    assert impulse == pytest.approx(m.jump_height_impulse_m, abs=5e-5)
    assert out.number(r"by flight time ([\d.]+) m") == pytest.approx(
        m.jump_height_flight_m, abs=5e-5
    )
    truth = float(re.search(r"rise from take-off to apex ([\d.]+) m", path.read_text()).group(1))
    assert abs(m.jump_height_impulse_m - truth) < 0.005
    assert 0 < out.number(r"optimum after (\d+) jumps") <= FAST_BUDGET_BOUND
    model = out.number(r"model: height by impulse ([\d.]+) m")
    assert abs(model - out.number(r"rise after take-off ([\d.]+) m")) < 0.005
    rows = {r["trial"]: r for r in out.table("trial")}
    assert float(rows["athlete"]["height, impulse (m)"]) == pytest.approx(impulse, abs=5e-5)
    assert float(rows["model optimum"]["height, impulse (m)"]) == pytest.approx(model, abs=5e-5)
    difference = out.number(r"model minus athlete: ([+-][\d.]+) mm")
    assert difference == pytest.approx(1000 * (model - impulse), abs=0.15)


CHECKS = {
    "01_model": check_01_model,
    "02_one_jump": check_02_one_jump,
    "03_optimisation": check_03_optimisation,
    "04_strengthening": check_04_strengthening,
    "05_manipulations": check_05_manipulations,
    "06_countermovement": check_06_countermovement,
    "07_demo_efficacy": check_07_demo_efficacy,
    "08_subject": check_08_subject,
}


# ----------------------------------------------------------------------------- tests


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 2


def test_every_notebook_has_a_check():
    assert sorted(p.stem for p in NOTEBOOKS) == sorted(CHECKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_clean(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, path.name


@pytest.mark.heavy
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_shows_the_right_numbers(path, tmp_path, monkeypatch):
    out = execute(path, tmp_path, monkeypatch)
    check = CHECKS.get(path.stem)
    if check is None:
        pytest.fail(f"{path.name}: no check of its numbers in CHECKS")
    check(out)
