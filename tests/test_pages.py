"""The HTML pages a study writes, opened in a real browser, and the 3-D replays.

A small study (three conditions, one optimised in fast mode; a named comparison with a
report of its pair; the GIF and the Meshcat replays on) is run once. Its pages (the
study's ``index.html``, the report's, the comparison pair's report) are opened offline
(``file://``) in Chromium from the system's packages, driven by Playwright for Python
(no browser download: ``executable_path``), and checked: no console errors, no request
leaves the machine, every image loads, every link resolves to a file, tables are
``<table>`` elements, and nothing is wider than a 1400 px window. The replays are
checked for their condition label, the flight to the apex, and, under SwiftShader's
WebGL, for a scene that renders and an animation that plays.

The browser tests are skipped with the reason when Chromium or Playwright is missing
(``make test`` installs Chromium with apt-get where it can).
"""

from __future__ import annotations

import io
import logging
import re
import shutil
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import psutil
import pytest
from PIL import Image

from drake_jump.analysis import figures, report
from drake_jump.model.skeleton import GRAVITY
from drake_jump.studies.format import study_from_dict
from drake_jump.studies.runner import StudyOptions, run_study
from drake_jump.util.pages import markdown_page

RUN_A_TIMES = [0.111, 0.109, 0.098, 0.101, 0.096, 0.088]
STUDY = {
    "name": "pages",
    "description": "A study of two conditions for the browser test: **bold** and `code`.",
    "fast": {"max_evaluations": 16, "popsize": 8},
    "conditions": [
        {"name": "opt", "control": "optimise"},
        {"name": "given", "control": {"switch_times": RUN_A_TIMES}},
        {
            "name": "stronger",
            "manipulations": ["strengthen:VAS,RF:1.2"],
            "control": {"reuse": "given"},
        },
    ],
    "comparisons": [
        ["given", "stronger"],
        {
            "name": "strength",
            "keys": ["apex_height_m", "total_mtc_work_J"],
            "report": True,
            "pairs": [{"baseline": "given", "condition": "stronger", "label": "x1.2"}],
        },
    ],
}
WIDTH = 1400
MOVE_WAIT_S = 20.0
"""s: how long the replay test looks for a moved frame before calling the replay still."""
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
WEBGL_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _listening_ports() -> set[int]:
    return {c.laddr.port for c in psutil.Process().net_connections("tcp") if c.status == "LISTEN"}


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The study folder, the drake log messages of its run and the ports left open."""
    out = tmp_path_factory.mktemp("pages") / "pages"
    before = _listening_ports()
    records = _Records()
    drake_log = logging.getLogger("drake")
    drake_log.addHandler(records)
    try:
        outcome = run_study(
            study_from_dict(STUDY),
            out,
            StudyOptions.fast(
                workers=1, progress=False, command="test", animation=True, replay=True
            ),
        )
    finally:
        drake_log.removeHandler(records)
    assert all(c.status == "ok" for c in outcome.conditions.values())
    return out, outcome, records.messages, _listening_ports() - before


# ----------------------------------------------------------------------------- without a browser


def test_markdown_page_renders_tables_links_and_images():
    page = markdown_page(
        "T <1>",
        "# Head\n\nSome **bold** text, [a link](report/index.html).\n\n"
        "| a | b |\n|---|---|\n| 1 | 2 |\n\n![fig](fig.png)\n\n<script>alert(1)</script>\n",
    )
    assert page.startswith("<!DOCTYPE html>") and "<title>T &lt;1&gt;</title>" in page
    assert "<table>" in page and "<td>1</td>" in page and "|---|" not in page
    assert "<strong>bold</strong>" in page and '<a href="report/index.html">' in page
    assert '<img src="fig.png" alt="fig"' in page
    assert "<script>" not in page  # raw HTML in the Markdown is shown as text
    assert "overflow-x:auto" in page  # wide tables scroll inside their box


@pytest.mark.heavy
def test_study_pages_are_rendered_markdown_with_links_up_and_down(study):
    out, *_ = study
    index = (out / "index.html").read_text()
    assert "<pre>" not in index and "<table>" in index and "| ---" not in index
    assert '<a href="report/index.html">' in index
    assert "<strong>bold</strong>" in index
    page = (out / "report" / "index.html").read_text()
    assert '<a href="../index.html">' in page  # back up to the study
    assert "<table>" in page
    pair = (out / "comparisons" / "strength" / "x1.2" / "index.html").read_text()
    assert '<a href="../../../index.html">' in pair


def test_a_study_run_leaves_no_meshcat_server_and_logs_none(study):
    out, outcome, messages, opened = study
    assert list((out / "report").glob("replay_*.html"))
    assert not [m for m in messages if "Meshcat" in m], messages
    assert not opened, f"ports still listening after the study: {opened}"


def test_replay_motion_continues_to_the_apex(study):
    _, outcome, *_ = study
    result = outcome.conditions["given"].result
    shown, q, offset = figures.replay_motion(result, slow_motion=10.0, frames_per_second=64.0)
    t_to = float(result.time[-1])
    vx, vz = result.cm_velocity[-1]
    t_apex = t_to + vz / GRAVITY
    assert shown[-1] == pytest.approx(10.0 * t_apex, abs=1.0 / 64.0)
    assert np.all(np.diff(shown) > 0)
    # to take-off: the recorded positions, no translation
    push = shown / 10.0 <= t_to
    np.testing.assert_allclose(offset[push], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[0], result.q[0], atol=1e-12)
    # in flight: rigid in the take-off posture, the CM on its parabola up to the apex
    np.testing.assert_allclose(q[~push], np.tile(result.q[-1], (int((~push).sum()), 1)))
    top = result.cm_position[-1, 1] + offset[-1, 1]
    assert top == pytest.approx(result.summary["apex_height_m"], abs=1e-6)
    assert offset[-1, 0] == pytest.approx(vx * (t_apex - t_to), abs=1e-6)
    assert np.all(np.diff(offset[:, 1]) >= -1e-12)  # rising all the way


def test_replay_page_names_its_condition(study):
    out, outcome, *_ = study
    for name in outcome.conditions:
        page = (out / "report" / report.replay_file_name(name)).read_text()
        title = re.search(r"<title>(.*?)</title>", page).group(1)
        assert "Drake MeshCat" not in title and name in title
        label = re.search(r'<div id="condition-label"[^>]*>(.*?)</div>', page)
        assert label and label.group(1) == name


# ----------------------------------------------------------------------------- in Chromium


@pytest.fixture(scope="module")
def playwright():
    if CHROMIUM is None:
        pytest.skip("no Chromium installed (apt-get install chromium; make test does it as root)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright for Python is not installed (test extra)"
    )
    with sync_api.sync_playwright() as p:
        yield p


def _open(browser, path: Path, width: int = WIDTH):
    """A page at ``path`` with its console errors and every request not to a file."""
    page = browser.new_page(viewport={"width": width, "height": 900})
    errors: list[str] = []
    outside: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith("file://"):
            r.continue_()
        else:
            outside.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(path.as_uri(), wait_until="load")
    return page, errors, outside


def test_study_pages_in_chromium(study, playwright):
    out, *_ = study
    pages = sorted(p for p in out.rglob("*.html") if not p.name.startswith("replay_"))
    assert {out / "index.html", out / "report" / "index.html"} <= set(pages)
    browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    try:
        for path in pages:
            where = path.relative_to(out)
            page, errors, outside = _open(browser, path)
            images = page.evaluate(
                "Array.from(document.images).map(i => [i.getAttribute('src'),"
                " i.complete && i.naturalWidth > 0])"
            )
            assert images and all(ok for _, ok in images), (where, images)
            links = page.evaluate("Array.from(document.links).map(a => a.href)")
            assert links, where
            if path == out / "index.html":  # down to the report, and back up from it
                assert (out / "report" / "index.html").as_uri() in links
            if path.parent.name == "report":
                assert (out / "index.html").as_uri() in links
            for link in links:
                url = urlparse(link)
                assert url.scheme == "file", (where, link)
                assert Path(unquote(url.path)).is_file(), (where, link)
            assert page.locator("table").count() >= 1, where
            text = page.inner_text("body")
            assert "|---" not in text and "| ---" not in text and "**" not in text, where
            width = page.evaluate("document.documentElement.scrollWidth")
            assert width <= WIDTH, (where, width)
            assert not errors, (where, errors)
            assert not outside, (where, outside)
            page.close()
    finally:
        browser.close()


def _screenshot(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.locator("canvas").first.screenshot())))


@pytest.mark.heavy
def test_replay_renders_and_plays_in_chromium(study, playwright):
    out, outcome, *_ = study
    browser = playwright.chromium.launch(
        executable_path=CHROMIUM, args=[*CHROMIUM_ARGS, *WEBGL_ARGS]
    )
    try:
        name = "given"
        page, errors, outside = _open(browser, out / "report" / report.replay_file_name(name))
        if not page.evaluate("!!document.createElement('canvas').getContext('webgl')"):
            pytest.skip("no WebGL in this Chromium (SwiftShader unavailable)")
        assert name in page.title()
        assert page.locator("#condition-label").is_visible()
        assert name in page.inner_text("#condition-label")
        page.wait_for_timeout(1500)
        first = _screenshot(page)
        # the scene renders: the picture is not one colour
        assert first.reshape(-1, first.shape[-1]).std(axis=0).max() > 5
        # and moves: a later screenshot differs somewhere. Software WebGL on a loaded
        # machine may draw few frames a second, so look again for up to MOVE_WAIT_S.
        deadline = time.monotonic() + MOVE_WAIT_S
        while True:
            page.wait_for_timeout(500)
            second = _screenshot(page)
            changed = np.any(np.abs(first.astype(int) - second.astype(int)) > 16, axis=-1)
            if changed.mean() > 0.001 or time.monotonic() > deadline:
                break
        assert changed.mean() > 0.001, changed.mean()
        assert not errors, errors
        assert not outside, outside
    finally:
        browser.close()
