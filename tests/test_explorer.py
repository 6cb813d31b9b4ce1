"""The live explorer (``drake-jump explore``): its checks and files without a browser, and
the page itself in Debian's Chromium driven by Playwright (as tests/test_pages.py does).

The app is served once for the module on a free port of 127.0.0.1 from a thread. Every
page blocks any request that is not to 127.0.0.1 (and the test fails if one was made)
and fails on console errors. The page's apex after a change is compared with
``drake_jump.simulate`` of the same model and control, and after re-optimising with
``optimize`` of that model (the page's small CMA-ES budget, warm-started at its control).
"""

from __future__ import annotations

import json
import math
import shutil
import socket
from dataclasses import replace
from pathlib import Path

import pytest

from drake_jump.cli.main import main
from drake_jump.explorer.app import (
    Server,
    create_app,
    reoptimise_settings,
    result_text,
    state_from_record,
    study_dict,
)
from drake_jump.explorer.engine import ExploreState, JumpEngine, check_state

CHROMIUM = next(
    (p for p in ("/usr/bin/chromium", shutil.which("chromium") or "") if p and Path(p).is_file()),
    None,
)
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
DISPLAYED_MM = 0.05
"""mm: half the last digit of the page's apex (0.1 mm)."""
ENGINES_MM = 0.02
"""mm: the compiled engine's apex against the Diagram's (0.010 mm over
benchmarks/bench_simulate.py's jumps; twice that here)."""
WAIT_MS = 60_000


@pytest.fixture(scope="module")
def engine():
    return JumpEngine()


# ----------------------------------------------------------------------------- without a browser


def test_values_out_of_range_are_refused_with_the_reason():
    values = {
        "fmax": ["1", "abc", "1", "9", "1", "1"],
        "switch_times": [0.1, 0.1, -0.2, 0.1, 0.1, 0.1],
        "posture": "depth",
        "depth": "2.5",
        "ramp_rate": "0",
    }
    state, errors = check_state(values)
    assert state is None
    text = "\n".join(errors)
    assert "GAS F_max factor: 'abc' is not a number" in text
    assert "RF F_max factor: 9 is out of range (allowed 0.25 to 4)" in text
    assert "VAS switch time (s): -0.2 is out of range" in text
    assert "squat depth: 2.5 is out of range" in text
    assert "STIM rise rate" in text
    assert len(errors) == 5


def test_a_state_is_its_manipulations_and_a_study_file_reads_them_back():
    state, errors = check_state(
        {
            "fmax": ["1", "1", "1.2", "1.2", "1", "1"],
            "compliance": [1, 1.5, 1, 1, 1, 1],
            "posture": "depth",
            "depth": "1.05",
            "ramp_rate": "40",
            "monoarticular_gas": True,
        }
    )
    assert not errors
    assert state.manipulations() == [
        "tendon-compliance:GAS:1.5",
        "strengthen:VAS:1.2",
        "strengthen:RF:1.2",
        "posture:depth=1.05",
        "monoarticular-gas",
        "ramp-rate:40",
    ]
    from drake_jump.studies.format import study_from_dict

    study = study_from_dict(study_dict(state))
    (condition,) = study.conditions
    assert list(condition.manipulations) == state.manipulations()
    assert condition.control.switch_times == state.switch_times


def test_the_recorded_jump_is_the_simulated_one(engine):
    import drake_jump

    state = ExploreState(fmax=(1.0, 1.0, 1.1, 1.0, 1.0, 1.0), ramp_rate=60.0)
    view = engine.jump(state)
    model, posture = engine.simulation_model(state)
    result = drake_jump.simulate(model, state.control(), posture=posture)
    s = result.summary
    assert view.apex_height_m == pytest.approx(s["apex_height_m"], abs=ENGINES_MM / 1000)
    assert view.takeoff_time_s == pytest.approx(s["takeoff_time_s"], abs=1e-4)
    assert view.efficacy_ratio == pytest.approx(s["efficacy_ratio"], abs=1e-3)
    for i, m in enumerate(drake_jump.MUSCLE_NAMES):
        assert view.mtc_work_J[i] == pytest.approx(s["mtc_work_J"][m], abs=0.05)
        assert view.ce_work_J[i] == pytest.approx(s["ce_work_J"][m], abs=0.05)
    # the series at take-off are the Diagram's there
    assert view.stim[-1] == pytest.approx(result.stim[-1], abs=1e-3)
    assert view.active_state[-1] == pytest.approx(result.active_state[-1], abs=1e-3)
    assert view.ce_force[-1] == pytest.approx(result.ce_force[-1], rel=1e-3, abs=1.0)
    assert view.time[-1] == pytest.approx(result.time[-1], abs=1e-4)
    assert view.frames["points"].shape == (8, 5, 2)


def test_a_result_file_loads_back_as_the_state_it_came_from(engine):
    state = ExploreState(
        fmax=(1.0, 1.0, 1.2, 1.2, 1.0, 1.0), compliance=(1.0, 1.3, 1.0, 1.0, 1.0, 1.0)
    )
    record = json.loads(result_text(engine, state))
    assert state_from_record(record) == state


def test_a_port_in_use_is_one_line_and_exit_2(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["explore", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"port {port} on 127.0.0.1 is in use" in err


# ----------------------------------------------------------------------------- in Chromium


@pytest.fixture(scope="module")
def served(engine):
    app = create_app("revised", engine)
    server = Server(app, "127.0.0.1", 0).start()
    try:
        yield server, app
    finally:
        server.stop()


@pytest.fixture(scope="module")
def browser(served):
    if CHROMIUM is None:
        pytest.skip("no Chromium installed (apt-get install chromium; make test does it as root)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright for Python is not installed (test extra)"
    )
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


class Page:
    """A tab of the explorer, its console errors and the requests it tried off 127.0.0.1."""

    def __init__(self, browser, url: str) -> None:
        self.page = browser.new_page(viewport={"width": 1400, "height": 1000})
        self.errors: list[str] = []
        self.outside: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.route("**/*", self._route)
        self.page.goto(url)
        self.wait_apex_changed("–")

    def _route(self, route) -> None:
        url = route.request.url
        if url.startswith("http://127.0.0.1:") or url.startswith("data:"):  # data: is no request
            route.continue_()
        else:
            self.outside.append(route.request.url)
            route.abort()

    def text(self, selector: str) -> str:
        return self.page.text_content(selector) or ""

    def apex_mm(self) -> float:
        return float(self.text("#apex").split()[0])

    def wait_apex_changed(self, old: str) -> None:
        self.page.wait_for_function(
            "old => { const a = document.querySelector('#apex');"
            " return a && a.textContent.includes('mm') && a.textContent !== old; }",
            arg=old,
            timeout=WAIT_MS,
        )

    def set(self, selector: str, value: str) -> None:
        """Type ``value`` into a control and wait until the page has answered."""
        self.page.fill(selector, value)
        self.page.wait_for_function(
            "() => !document.querySelector('[data-dash-is-loading=\"true\"]')", timeout=WAIT_MS
        )
        self.page.wait_for_timeout(200)
        self.page.wait_for_function(
            "() => !document.querySelector('[data-dash-is-loading=\"true\"]')", timeout=WAIT_MS
        )

    def check_clean(self) -> None:
        assert not self.errors, self.errors
        assert not self.outside, self.outside


def _url(served) -> str:
    return served[0].url


def _simulated_apex_mm(engine, state: ExploreState) -> float:
    import drake_jump

    model, posture = engine.simulation_model(state)
    return (
        1000 * drake_jump.simulate(model, state.control(), posture=posture).summary["apex_height_m"]
    )


def _optimised_apex_mm(engine, state: ExploreState) -> float:
    from drake_jump.control.switch_time import SwitchTimeVariables
    from drake_jump.ocp.optimizer import optimize
    from drake_jump.ocp.problem import OptimalControlProblem

    model, posture = engine.simulation_model(state)
    variables = SwitchTimeVariables.create(initial_switch_times=state.switch_times)
    problem = OptimalControlProblem.create(model, variables=variables, posture=posture)
    result = optimize(problem, reoptimise_settings(), workers=1, threads=1)
    return 1000 * result.apex_height_m


def _wait_reoptimised(tab: Page) -> None:
    tab.page.wait_for_selector("#reopt-done", timeout=WAIT_MS)


@pytest.mark.heavy
def test_vas_fmax_and_reoptimise_show_what_simulate_and_optimize_give(served, browser, engine):
    tab = Page(browser, _url(served))
    state = ExploreState()
    assert tab.apex_mm() == pytest.approx(
        _simulated_apex_mm(engine, state), abs=DISPLAYED_MM + ENGINES_MM
    )
    before = tab.text("#apex")
    tab.set("#fmax-VAS", "1.2")
    tab.wait_apex_changed(before)
    stronger = replace(state, fmax=(1.0, 1.0, 1.2, 1.0, 1.0, 1.0))
    assert tab.apex_mm() == pytest.approx(
        _simulated_apex_mm(engine, stronger), abs=DISPLAYED_MM + ENGINES_MM
    )
    assert tab.page.locator("#work tr").count() == 4  # head, CE, SE, MTC total
    # pin, re-optimise: the optimised jump beside the pinned one
    tab.page.click("#pin")
    before = tab.text("#apex")
    tab.page.click("#reoptimise")
    _wait_reoptimised(tab)
    tab.wait_apex_changed(before)
    optimised = _optimised_apex_mm(engine, stronger)
    assert tab.apex_mm() == pytest.approx(optimised, abs=DISPLAYED_MM + 1e-6)
    assert "optimised" in tab.text("#reopt-table")
    compare = tab.text("#compare-table")
    assert "pinned" in compare and "difference" in compare
    tab.check_clean()
    tab.page.close()


def test_bad_values_are_refused_in_the_page_and_it_stays_usable(served, browser, engine):
    tab = Page(browser, _url(served))
    shown = tab.text("#apex")
    for bad, reason in (("abc", "is not a number"), ("-1", "out of range"), ("", "not a number")):
        tab.set("#fmax-GAS", bad)
        assert reason in tab.text("#messages"), (bad, tab.text("#messages"))
        assert tab.text("#apex") == shown  # nothing was sent to the model
    tab.set("#fmax-GAS", "1.1")
    tab.wait_apex_changed(shown)
    assert tab.text("#messages") == ""
    state = replace(ExploreState(), fmax=(1.0, 1.1, 1.0, 1.0, 1.0, 1.0))
    assert tab.apex_mm() == pytest.approx(
        _simulated_apex_mm(engine, state), abs=DISPLAYED_MM + ENGINES_MM
    )
    tab.check_clean()
    tab.page.close()


def test_rapid_input_shows_the_latest_values_and_tabs_keep_their_own(served, browser, engine):
    first, second = Page(browser, _url(served)), Page(browser, _url(served))
    untouched = second.text("#apex")
    times = [0.096 + 0.0005 * k for k in range(20)]
    for t in times:  # no waiting: the latest value must win
        first.page.fill("#switch-GLU", f"{t:.4f}")
    first.page.wait_for_timeout(300)
    first.set("#switch-GLU", f"{times[-1]:.4f}")
    last = replace(ExploreState(), switch_times=(0.111, 0.109, 0.098, 0.101, times[-1], 0.088))
    assert first.apex_mm() == pytest.approx(
        _simulated_apex_mm(engine, last), abs=DISPLAYED_MM + ENGINES_MM
    )
    assert second.text("#apex") == untouched
    assert len(served[1].explorer_tabs) >= 2
    first.check_clean()
    second.check_clean()
    first.page.close()
    second.page.close()


def test_a_second_reoptimise_and_a_closed_tab_leave_the_server_running(served, browser):
    tab = Page(browser, _url(served))
    tab.page.evaluate(
        "() => { window.seen = []; const p = document.querySelector('#reopt-progress');"
        " new MutationObserver(() => window.seen.push(p.textContent))"
        ".observe(p, {childList: true, subtree: true, characterData: true}); }"
    )
    tab.page.click("#reoptimise")
    tab.page.click("#reoptimise")  # while the first runs (about a second)
    _wait_reoptimised(tab)
    seen = tab.page.evaluate("window.seen")
    assert any("is running: wait for it" in t for t in seen), seen
    tab.check_clean()
    # a tab closed while its re-optimisation runs
    closing = Page(browser, _url(served))
    closing.page.click("#reoptimise")
    closing.page.wait_for_selector("#reopt-running, #reopt-done", timeout=WAIT_MS)
    closing.page.close()
    after = Page(browser, _url(served))
    shown = after.text("#apex")
    after.set("#fmax-SOL", "0.9")
    after.wait_apex_changed(shown)
    assert math.isfinite(after.apex_mm())
    after.check_clean()
    after.page.close()
    tab.page.close()


def test_drake_jump_explore_serves_the_page_from_a_thread_and_stops():
    import urllib.request

    import drake_jump

    server = drake_jump.explore(port=0)
    try:
        assert server.url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(server.url, timeout=30).read().decode()
        assert "<title>drake-jump explorer</title>" in page
    finally:
        server.stop()
    with pytest.raises(OSError):
        urllib.request.urlopen(server.url, timeout=5)


def test_the_web_library_is_imported_only_when_the_explorer_starts():
    import subprocess
    import sys

    code = (
        "import sys, drake_jump, drake_jump.explorer, drake_jump.explorer.engine\n"
        "from drake_jump.cli.main import main\n"
        "try:\n"
        "    main(['explore', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'dash', 'flask', 'plotly'}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_export_a_study_and_a_result_and_load_the_result_back(served, browser, tmp_path):
    import yaml

    tab = Page(browser, _url(served))
    shown = tab.text("#apex")
    tab.set("#fmax-RF", "1.15")
    tab.wait_apex_changed(shown)
    tab.set("#compliance-GAS", "1.2")
    with tab.page.expect_download() as download:
        tab.page.click("#export-study")
    study = yaml.safe_load(Path(download.value.path()).read_text())
    (condition,) = study["conditions"]
    assert condition["manipulations"][:2] == ["tendon-compliance:GAS:1.2", "strengthen:RF:1.15"]
    with tab.page.expect_download(timeout=WAIT_MS) as download:
        tab.page.click("#export-result")
    result = tmp_path / "explorer_result.json"
    download.value.save_as(result)
    record = json.loads(result.read_text())
    apex_mm = 1000 * record["apex_height_m"]
    assert tab.apex_mm() == pytest.approx(apex_mm, abs=DISPLAYED_MM + ENGINES_MM)
    # a new tab takes the file's controls and shows its jump
    other = Page(browser, _url(served))
    before = other.text("#apex")
    other.page.set_input_files("#load-result input[type=file]", str(result))
    other.wait_apex_changed(before)
    assert other.page.input_value("#fmax-RF") == "1.15"
    assert other.page.input_value("#compliance-GAS") == "1.2"
    assert other.text("#apex") == tab.text("#apex")
    for t in (tab, other):
        t.check_clean()
        t.page.close()
