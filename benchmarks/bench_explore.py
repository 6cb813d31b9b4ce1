"""Speed and robustness of the explorer (``drake-jump explore``); prints its figures.

- the jump of a state on the engine: a new switch time, a new F_max factor (a new
  static equilibrium to solve), an F_max factor seen before;
- from a change typed into a control to the new apex in the page, and to the next
  painted frame (Chromium, Playwright), median and largest of N changes;
- rapid input: 20 changes a second for 10 s, then whether the page shows the jump of
  the last values; the server's memory (RSS) before and after 1,000 changes;
- re-optimising the default model after a 20 % VAS/RF strengthening (the page's
  budget, CMA-ES warm-started at the control): wall time and apex.

    .venv/bin/python benchmarks/bench_explore.py [--changes 20] [--no-browser] [--no-soak]

The server runs in this process on a free port of 127.0.0.1 and stops at the end.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time
from dataclasses import replace
from pathlib import Path

import psutil

from drake_jump.explorer.app import Server, create_app, reoptimise, warm_up
from drake_jump.explorer.engine import ExploreState, JumpEngine

CHROMIUM = "/usr/bin/chromium"
NEW_VALUE_OFFSET = random.Random().uniform(0.0001, 0.0049)
"""Added to the F_max factors measured as new: values no earlier run has solved."""
CHANGE_JS = """async ([sel, val]) => {
  const apex = document.querySelector('#apex'); const old = apex.textContent;
  const input = document.querySelector(sel);
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  const t0 = performance.now();
  setter.call(input, val); input.dispatchEvent(new Event('input', {bubbles: true}));
  await new Promise(r => { const o = new MutationObserver(() => {
    if (apex.textContent !== old) { o.disconnect(); r(); } });
    o.observe(apex, {childList: true, subtree: true, characterData: true}); });
  const t1 = performance.now();
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  return [t1 - t0, performance.now() - t0];
}"""
STREAM_JS = """async ([sel, values, gap]) => {
  const input = document.querySelector(sel);
  const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
  for (const v of values) {
    setter.call(input, v); input.dispatchEvent(new Event('input', {bubbles: true}));
    await new Promise(r => setTimeout(r, gap));
  }
}"""


def ms(seconds: float) -> str:
    return f"{1000 * seconds:.1f} ms"


def engine_figures(engine: JumpEngine, n: int) -> None:
    base = ExploreState()
    engine.jump(base)
    switch, new_fmax, seen_fmax, sim = [], [], [], []
    for k in range(n):
        t = list(base.switch_times)
        t[4] = 0.090 + 0.0005 * k
        t0 = time.perf_counter()
        view = engine.jump(replace(base, switch_times=tuple(t)))
        switch.append(time.perf_counter() - t0)
        sim.append(view.simulation_s)
    fresh = NEW_VALUE_OFFSET  # not solved in an earlier run (the equilibria are kept on disk)
    for k in range(n):
        f = (1.0, 1.0, round(1.0 + 0.01 * (k + 1) + fresh, 6), 1.0, 1.0, 1.0)
        t0 = time.perf_counter()
        engine.jump(replace(base, fmax=f))
        new_fmax.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        engine.jump(replace(base, fmax=f))
        seen_fmax.append(time.perf_counter() - t0)
    print("engine (one jump with its series and stick figures), median / largest:")
    print(f"  simulation alone            {ms(statistics.median(sim))} / {ms(max(sim))}")
    print(f"  a new switch time           {ms(statistics.median(switch))} / {ms(max(switch))}")
    print(
        f"  a new F_max factor          {ms(statistics.median(new_fmax))} / {ms(max(new_fmax))}"
        "  (its static equilibrium solved; kept on disk after)"
    )
    print(
        f"  an F_max factor seen before {ms(statistics.median(seen_fmax))} / {ms(max(seen_fmax))}"
    )


def browser_figures(server: Server, engine: JumpEngine, n: int, soak: bool) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(server.url)
        page.wait_for_function(
            "document.querySelector('#apex') && "
            "document.querySelector('#apex').textContent.includes('mm')",
            timeout=60_000,
        )
        page.wait_for_timeout(1000)
        for kind, values in (
            ("switch time", [f"{0.090 + 0.0005 * k:.4f}" for k in range(n)]),
            (
                "F_max factor",
                [f"{1.0 + 0.01 * (k + 1) + NEW_VALUE_OFFSET + 0.0031:.6f}" for k in range(n)],
            ),
        ):
            selector = "#switch-GLU" if kind == "switch time" else "#fmax-VAS"
            shown, painted = [], []
            for v in values:
                a, b = page.evaluate(CHANGE_JS, [selector, v])
                shown.append(a / 1000)
                painted.append(b / 1000)
            page.fill(selector, "0.0960" if kind == "switch time" else "1")
            page.wait_for_timeout(500)
            print(
                f"page, a new {kind}: apex shown {ms(statistics.median(shown))} median, "
                f"{ms(max(shown))} largest; painted {ms(statistics.median(painted))} / "
                f"{ms(max(painted))} ({n} changes)"
            )
        # rapid input: 20 a second for 10 s
        values = [f"{0.085 + 0.0001 * (k % 200):.4f}" for k in range(200)]
        page.evaluate(STREAM_JS, ["#switch-GLU", values, 50])
        page.wait_for_timeout(1500)
        last = replace(
            ExploreState(), switch_times=(0.111, 0.109, 0.098, 0.101, float(values[-1]), 0.088)
        )
        expected = 1000 * engine.jump(last).apex_height_m
        shown = page.text_content("#apex")
        print(
            f"rapid input, 200 changes in 10 s: the page shows {shown}, the last values' jump "
            f"{expected:.1f} mm ({'the latest' if shown == f'{expected:.1f} mm' else 'STALE'})"
        )
        if soak:
            process = psutil.Process()
            rss0 = process.memory_info().rss
            values = [f"{0.085 + 0.0001 * (k % 300):.4f}" for k in range(1000)]
            t0 = time.perf_counter()
            page.evaluate(STREAM_JS, ["#switch-GLU", values, 50])
            page.wait_for_timeout(1500)
            rss1 = process.memory_info().rss
            print(
                f"1,000 changes in {time.perf_counter() - t0:.0f} s: server RSS "
                f"{rss0 / 2**20:.0f} MiB before, {rss1 / 2**20:.0f} MiB after "
                f"({(rss1 - rss0) / 2**20:+.1f} MiB)"
            )
        browser.close()


def reoptimise_figures(engine: JumpEngine) -> None:
    stronger = replace(ExploreState(), fmax=(1.0, 1.0, 1.2, 1.2, 1.0, 1.0))
    before = engine.jump(stronger).apex_height_m
    for run in range(2):
        t0 = time.perf_counter()
        result = reoptimise(engine, stronger)
        wall = time.perf_counter() - t0
        print(
            f"re-optimise after VAS/RF x1.2 (run {run + 1}): {wall:.2f} s in all, the optimiser "
            f"{result.wall_time_s:.2f} s, {result.evaluations} jumps ({result.status}, CMA-ES "
            f"on the compiled engine); apex {1000 * before:.1f} -> "
            f"{1000 * result.apex_height_m:.1f} mm"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--changes", type=int, default=20)
    parser.add_argument("--no-browser", action="store_true")
    parser.add_argument("--no-soak", action="store_true", help="skip the 1,000 changes")
    args = parser.parse_args()
    engine = JumpEngine()
    t0 = time.perf_counter()
    warm_up(engine)
    print(f"warm-up (skeleton, compiled jump, start): {time.perf_counter() - t0:.1f} s")
    engine_figures(engine, args.changes)
    reoptimise_figures(engine)
    if args.no_browser or not Path(CHROMIUM).is_file():
        print("page figures: skipped (--no-browser or no Chromium)")
        return
    server = Server(create_app("revised", engine), "127.0.0.1", 0).start()
    try:
        browser_figures(server, engine, args.changes, not args.no_soak)
    finally:
        server.stop()


if __name__ == "__main__":
    main()
