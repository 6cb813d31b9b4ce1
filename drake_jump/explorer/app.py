"""The explorer's web app (Dash): the page, its callbacks, re-optimisation jobs, the server.

Dash (Plotly's) because it installs from PyPI as wheels, serves every script and style
sheet of its components from the local server, keeps the page's
state in the browser tab (each tab its own controls and stores), drops the response of
a callback overtaken by a newer request of the same callback, and runs inline in a
Jupyter notebook. The server is Werkzeug's threaded WSGI server (Flask's), bound to
127.0.0.1 unless told otherwise. The charts are SVG images written here
(:mod:`drake_jump.explorer.svg`), faster to show than Plotly's in a browser without a GPU.

Latest value wins: every change of a tab's controls takes a new generation number of
that tab; a request that waited behind an older one of its tab finds a newer
generation and is dropped before it simulates, so rapid input never queues stale work.

Re-optimisation runs in a thread per tab (one at a time per tab: a second press while
one runs is refused with a note in the page); the page polls its progress. A job whose
tab was closed runs out its small budget and its result is forgotten after
:data:`JOB_TTL_S`.
"""

from __future__ import annotations

import json
import math
import socket
import threading
import time
import uuid
from collections import OrderedDict
from typing import Any

import numpy as np

from drake_jump.analysis.report import write_report
from drake_jump.analysis.results import result_from_record
from drake_jump.control.switch_time import SwitchTimeVariables
from drake_jump.explorer import svg
from drake_jump.explorer.engine import (
    DEPTH,
    MUSCLES,
    ExploreState,
    JumpEngine,
    JumpView,
    check_state,
)
from drake_jump.ocp.backends.cmaes import CmaesSettings
from drake_jump.ocp.optimizer import optimize
from drake_jump.ocp.problem import OptimalControlProblem
from drake_jump.ocp.settings import OptimizerSettings
from drake_jump.sim.simulation import simulate
from drake_jump.util.errors import DrakeJumpError, InputError

COLORS = dict(
    zip(MUSCLES, ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"), strict=True)
)
FACTOR_KINDS = ("fmax", "lce_opt", "compliance")
MAX_TABS = 200
"""Tabs whose generation counters and jobs the server keeps (least recently used out)."""
JOB_TTL_S = 600.0
REOPT_MAX_EVALUATIONS = 240
REOPT_POPSIZE = 8
REOPT_SIGMA0 = 0.3
"""Re-optimisation: a small CMA-ES budget started at the page's control (warm start)."""
POLL_MS = 250
ARROW_M_PER_BW = 0.25
"""Length of the ground-reaction-force arrow per body weight, m."""


def reoptimise_settings():
    """The optimiser settings of the page's re-optimise button."""

    return OptimizerSettings(
        max_evaluations=REOPT_MAX_EVALUATIONS,
        cmaes=CmaesSettings(popsize=REOPT_POPSIZE, sigma0=REOPT_SIGMA0),
    )


def reoptimise(engine: JumpEngine, state: ExploreState, callback=None):
    """Optimise the switch times of ``state``'s model from its control (the button's run):
    the OptimizationResult."""

    model, posture = engine.simulation_model(state)
    variables = SwitchTimeVariables.create(
        initial_switch_times=state.switch_times, ramp_rate=state.ramp_rate
    )
    problem = OptimalControlProblem.create(model, variables=variables, posture=posture)
    return optimize(problem, reoptimise_settings(), workers=1, threads=1, callback=callback)


# ----------------------------------------------------------------------------- per-tab bookkeeping


class _Job:
    def __init__(self, start: ExploreState, start_apex: float | None) -> None:
        self.start = start
        self.start_apex = start_apex
        self.started = time.monotonic()
        self.progress: dict[str, Any] = {}
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self.start_payload: dict[str, Any] | None = None
        self.elapsed_s = math.nan
        self.done = threading.Event()


class _Tab:
    def __init__(self) -> None:
        self.generation = 0
        self.lock = threading.Lock()
        self.job: _Job | None = None
        self.seen = time.monotonic()


class Tabs:
    """Generation counters and re-optimisation jobs of the open tabs (bounded)."""

    def __init__(self) -> None:
        self._tabs: OrderedDict[str, _Tab] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, tab_id: str) -> _Tab:
        with self._lock:
            tab = self._tabs.get(tab_id)
            if tab is None:
                tab = self._tabs[tab_id] = _Tab()
            self._tabs.move_to_end(tab_id)
            tab.seen = time.monotonic()
            while len(self._tabs) > MAX_TABS:
                self._tabs.popitem(last=False)
            now = time.monotonic()
            for key in [k for k, t in self._tabs.items() if now - t.seen > JOB_TTL_S]:
                del self._tabs[key]
            return tab

    def __len__(self) -> int:
        return len(self._tabs)


# ----------------------------------------------------------------------------- figures


PANELS = (
    ("stim", "time", "STIM"),
    ("active_state", "time", "active state"),
    ("ce_force", "time", "CE force (N)"),
    ("ce_velocity", "time", "CE velocity (m/s, + lengthening)"),
    ("ce_force", "length", "CE force (N) against CE length (cm)"),
    ("active_state", "length", "active state against CE length (cm)"),
)
"""The panels of :func:`panels_svg`: (series, against time or CE length, title)."""


def panels_svg(view: JumpView, pinned: JumpView | None = None) -> str:
    """STIM, active state, CE force and velocity per MTC against time, and CE force and
    active state against CE length (the seed's Fig. 7): six panels of one SVG image (a
    data URI); a pinned jump dotted beneath."""

    width, height = 900, 690
    body: list[str] = []
    shown = [v for v in (pinned, view) if v is not None]
    for k, (what, against, title) in enumerate(PANELS):
        row, col = divmod(k, 2)
        xs, ys = [], []
        for v in shown:
            values = getattr(v, what)
            for i in range(len(MUSCLES)):
                xs.append(v.time if against == "time" else v.ce_length[:, i] * 100.0)
                ys.append(values[:, i])
        panel = svg.Panel(60 + col * 450, 25 + row * 225, 375, 165, xs, ys)
        body += panel.frame(title, "time (s)" if against == "time" else "CE length (cm)")
        j = 0
        for v in shown:
            dotted = v is pinned and v is not view
            for m in MUSCLES:
                body.append(
                    panel.polyline(
                        xs[j], ys[j], COLORS[m], 1.0 if dotted else 1.6, "3,3" if dotted else None
                    )
                )
                j += 1
    return svg.data_uri(svg.document(width, height, body))


def stick_svg(view: JumpView) -> str:
    """Stick figures side by side from start to take-off, each with its vertical ground
    reaction force (red arrow from the toe, :data:`ARROW_M_PER_BW` m per body weight) and
    its CM (circle); one SVG image (a data URI), 1 m as long across as up."""

    width, height = 900, 250
    frames = view.frames
    if not frames:
        return svg.data_uri(svg.document(width, height, []))
    n = len(frames["time"])
    spacing = 0.45
    shifted = []
    for k in range(n):
        pts = np.asarray(frames["points"][k], float)
        dx = k * spacing - pts[0, 0]
        tip = float(frames["grf"][k]) / view.body_weight_N * ARROW_M_PER_BW
        cm = np.asarray(frames["cm"][k], float)
        shifted.append((pts + [dx, 0.0], (pts[0, 0] + dx, pts[0, 1], tip), cm + [dx, 0.0]))
    allx = np.concatenate([p[:, 0] for p, _, _ in shifted])
    ally = np.concatenate([p[:, 1] for p, _, _ in shifted] + [[t for _, (_, _, t), _ in shifted]])
    xlo, xhi = float(allx.min()) - 0.1, float(allx.max()) + 0.1
    ylo, yhi = min(0.0, float(ally.min())) - 0.05, max(float(ally.max()), 0.0) + 0.05
    scale = min((width - 20) / (xhi - xlo), (height - 40) / (yhi - ylo))

    def px(x):
        return 10 + (np.asarray(x, float) - xlo) * scale

    def py(y):
        return height - 10 - (np.asarray(y, float) - ylo) * scale

    floor = float(py(0.0))
    body = [
        f"<line x1='0' y1='{floor:.1f}' x2='{width}' y2='{floor:.1f}' stroke='#888'/>",
        f"<text x='6' y='14' {svg.TITLE_FONT}>the push-off to take-off ({n} "
        f"instants, the last at take-off); red: vertical ground reaction force "
        f"({ARROW_M_PER_BW} m per body weight); circles: the CM</text>",
    ]
    for k, (pts, (tx, ty, tip), cm) in enumerate(shifted):
        color = "#222" if k == n - 1 else "#999"
        xy = zip(px(pts[:, 0]), py(pts[:, 1]), strict=True)
        points = " ".join(f"{a:.1f},{b:.1f}" for a, b in xy)
        body.append(
            f"<polyline points='{points}' fill='none' stroke='{color}' stroke-width='3' "
            "stroke-linejoin='round'/>"
        )
        body.append(
            f"<line x1='{float(px(tx)):.1f}' y1='{float(py(ty)):.1f}' x2='{float(px(tx)):.1f}' "
            f"y2='{float(py(ty + tip)):.1f}' stroke='#d62728' stroke-width='2'/>"
        )
        body.append(
            f"<circle cx='{float(px(cm[0])):.1f}' cy='{float(py(cm[1])):.1f}' r='4' "
            "fill='white' stroke='black'/>"
        )
    return svg.data_uri(svg.document(width, height, body))


def view_payload(view: JumpView) -> dict:
    """What a tab keeps of a jump (to pin it, compare it, export it): small."""
    return {
        "state": view.state.to_dict(),
        "summary": view.summary(),
    }


def fmt_mm(value: float) -> str:
    return f"{1000.0 * value:.1f} mm"


# ----------------------------------------------------------------------------- the app


def create_app(
    parameter_set: str = "revised",
    engine: JumpEngine | None = None,
    meshcat_url: str | None = None,
    meshcat_view: Any = None,
):
    """The Dash app of the explorer (not started)."""
    import dash
    from dash import Input, Output, State, ctx, dcc, html, no_update
    from dash.exceptions import PreventUpdate

    engine = engine or JumpEngine(extra_sets=[parameter_set])
    tabs = Tabs()
    default = ExploreState(parameter_set=parameter_set)
    postures = engine.postures(parameter_set)

    app = dash.Dash(
        __name__,
        title="drake-jump explorer",
        serve_locally=True,
        update_title=None,
        suppress_callback_exceptions=True,
    )
    app.explorer_engine = engine
    app.explorer_tabs = tabs

    cell = {"padding": "2px 6px"}
    box = {"width": "70px"}

    def factor_row(m: str, i: int) -> html.Tr:
        cells = [html.Td(html.B(m, style={"color": COLORS[m]}), style=cell)]
        for kind in FACTOR_KINDS:
            cells.append(
                html.Td(
                    dcc.Input(
                        id=f"{kind}-{m}",
                        type="text",
                        inputMode="decimal",
                        value=f"{getattr(default, kind)[i]:g}",
                        style=box,
                    ),
                    style=cell,
                )
            )
        cells.append(
            html.Td(
                dcc.Input(
                    id=f"switch-{m}",
                    type="text",
                    inputMode="decimal",
                    value=f"{default.switch_times[i]:.4f}",
                    style=box,
                ),
                style=cell,
            )
        )
        return html.Tr(cells)

    controls = html.Div(
        [
            html.H3("drake-jump explorer", style={"margin": "4px 0"}),
            html.Div(
                f"Squat jump of the {parameter_set} set (Bobbert 2009). Factors multiply the "
                "set's values; a value out of its range is refused here with the reason.",
                style={"fontSize": "12px", "color": "#555"},
            ),
            html.Table(
                [
                    html.Thead(
                        html.Tr(
                            [
                                html.Th("MTC"),
                                html.Th("F_max ×"),
                                html.Th("l_CE,opt ×"),
                                html.Th("SE compliance ×"),
                                html.Th("switch (s)"),
                            ]
                        )
                    ),
                    html.Tbody([factor_row(m, i) for i, m in enumerate(MUSCLES)]),
                ],
                style={"fontSize": "13px"},
            ),
            html.Div(
                [
                    html.Label("parameter set "),
                    dcc.RadioItems(
                        id="parameter-set",
                        options=list(engine.parameter_sets),
                        value=parameter_set,
                        inline=True,
                    ),
                ]
            ),
            html.Div(
                [
                    html.Label("start posture "),
                    dcc.RadioItems(
                        id="posture",
                        options=[*postures, DEPTH],
                        value=default.posture if default.posture in postures else postures[0],
                        inline=True,
                    ),
                    html.Label(" squat depth "),
                    dcc.Input(id="depth", type="text", value="1", style=box),
                ]
            ),
            html.Div(
                [
                    html.Label("STIM rise rate (1/s, empty: instant) "),
                    dcc.Input(id="ramp-rate", type="text", value="", style=box),
                ]
            ),
            dcc.Checklist(
                id="options",
                options=[
                    {"label": " monoarticular GAS", "value": "monoarticular_gas"},
                    {"label": " one leg", "value": "one_leg"},
                ],
                value=[],
                inline=True,
            ),
            html.Div(id="messages", style={"color": "#b00020", "fontSize": "13px"}),
            html.Hr(),
            html.Button("Re-optimise", id="reoptimise", n_clicks=0),
            html.Button("Pin this state", id="pin", n_clicks=0, style={"marginLeft": "6px"}),
            html.Button("Unpin", id="unpin", n_clicks=0, style={"marginLeft": "6px"}),
            html.Div(id="reopt-progress", style={"fontSize": "13px", "margin": "4px 0"}),
            html.Div(id="compare", style={"fontSize": "13px"}),
            html.Hr(),
            html.Div(
                [
                    html.Button("Export study file", id="export-study", n_clicks=0),
                    html.Button(
                        "Export result file",
                        id="export-result",
                        n_clicks=0,
                        style={"marginLeft": "6px"},
                    ),
                    html.Button(
                        "Export report folder (zip)",
                        id="export-report",
                        n_clicks=0,
                        style={"marginLeft": "6px"},
                    ),
                    dcc.Download(id="download"),
                    dcc.Upload(
                        html.Button("Load result file…"),
                        id="load-result",
                        style={"display": "inline-block", "marginLeft": "6px"},
                    ),
                ]
            ),
        ],
        style={"flex": "0 0 460px", "padding": "8px"},
    )
    readout = {"display": "inline-block", "marginRight": "18px", "fontSize": "15px"}
    shows = html.Div(
        [
            html.Div(
                [
                    html.Span(["apex ", html.B("–", id="apex")], style=readout),
                    html.Span(["rise ", html.B("–", id="rise")], style=readout),
                    html.Span(["take-off ", html.B("–", id="takeoff")], style=readout),
                    html.Span(["efficacy ", html.B("–", id="efficacy")], style=readout),
                    html.Span(id="note", style={"color": "#b00020"}),
                ]
            ),
            html.Img(id="stick", alt="stick figures", style={"width": "100%"}),
            html.Div(
                [
                    html.Span(f"■ {m} ", style={"color": COLORS[m], "marginRight": "8px"})
                    for m in MUSCLES
                ],
                style={"fontSize": "13px"},
            ),
            html.Img(
                id="panels",
                alt="STIM, active state, CE force and velocity",
                style={"width": "100%"},
            ),
            html.Div(id="work-table"),
            html.Iframe(
                src=meshcat_url,
                id="meshcat",
                style={"width": "100%", "height": "420px", "border": "1px solid #ccc"},
            )
            if meshcat_url
            else html.Div(),
        ],
        style={"flex": "1 1 auto", "padding": "8px", "minWidth": "0"},
    )

    def layout():
        return html.Div(
            [
                dcc.Store(id="tab-id", data=uuid.uuid4().hex),
                dcc.Store(id="current"),
                dcc.Store(id="pinned"),
                dcc.Interval(id="poll", interval=POLL_MS, disabled=True),
                html.Div([controls, shows], style={"display": "flex"}),
            ],
            style={"fontFamily": "sans-serif"},
        )

    app.layout = layout

    factor_inputs = [Input(f"{k}-{m}", "value") for k in FACTOR_KINDS for m in MUSCLES]
    switch_inputs = [Input(f"switch-{m}", "value") for m in MUSCLES]
    other_inputs = [
        Input("parameter-set", "value"),
        Input("posture", "value"),
        Input("depth", "value"),
        Input("ramp-rate", "value"),
        Input("options", "value"),
    ]
    n6 = len(MUSCLES)

    def raw_values(values: list) -> dict[str, Any]:
        f = values[: 3 * n6]
        s = values[3 * n6 : 4 * n6]
        pset, posture, depth, rate, options = values[4 * n6 :]
        return {
            "fmax": f[:n6],
            "lce_opt": f[n6 : 2 * n6],
            "compliance": f[2 * n6 :],
            "switch_times": s,
            "parameter_set": pset,
            "posture": posture,
            "depth": depth,
            "ramp_rate": rate,
            "monoarticular_gas": "monoarticular_gas" in (options or []),
            "one_leg": "one_leg" in (options or []),
        }

    outputs = [
        Output("messages", "children"),
        Output("apex", "children"),
        Output("rise", "children"),
        Output("takeoff", "children"),
        Output("efficacy", "children"),
        Output("note", "children"),
        Output("stick", "src"),
        Output("panels", "src"),
        Output("work-table", "children"),
        Output("current", "data"),
    ]

    @app.callback(
        outputs,
        [*factor_inputs, *switch_inputs, *other_inputs, Input("pinned", "data")],
        State("tab-id", "data"),
    )
    def update(*args):
        *values, pinned, tab_id = args
        tab = tabs.get(tab_id or "")
        with tabs._lock:
            tab.generation += 1
            generation = tab.generation
        state, errors = engine.check(raw_values(values))
        if state is None:
            return [html.Ul([html.Li(e) for e in errors])] + [no_update] * (len(outputs) - 1)
        with tab.lock:  # one jump at a time per tab; an overtaken request is dropped
            if tab.generation != generation:
                raise PreventUpdate
            try:
                view = engine.jump(state)
            except Exception as err:  # a state the model refuses: the reason, in the page
                what = (
                    "the model refuses this state"
                    if isinstance(err, DrakeJumpError)
                    else (f"this state failed ({type(err).__name__})")
                )
                return [f"{what}: {err}"] + [no_update] * (len(outputs) - 1)
        if meshcat_view is not None:
            meshcat_view.show(view)
        pin = None
        if pinned and pinned.get("summary"):
            try:  # the pinned jump again (its start is cached): dotted in the panels
                pin = engine.jump(ExploreState.from_dict(pinned["state"]))
            except Exception:
                pin = None
        return [
            "",
            fmt_mm(view.apex_height_m),
            fmt_mm(view.rise_m),
            f"{1000 * view.takeoff_time_s:.1f} ms" if view.took_off else "none",
            f"{view.efficacy_ratio:.3f}",
            view.note,
            stick_svg(view),
            panels_svg(view, pin),
            work_table(view),
            view_payload(view),
        ]

    def work_table(view: JumpView):
        head = html.Tr([html.Th("work (J)"), *[html.Th(m) for m in MUSCLES], html.Th("sum")])
        rows = [head]
        for label, values in (
            ("CE", view.ce_work_J),
            ("SE", view.se_work_J),
            ("MTC total", view.mtc_work_J),
        ):
            rows.append(
                html.Tr(
                    [html.Td(label)]
                    + [html.Td(f"{v:.1f}", style={"textAlign": "right"}) for v in values]
                    + [html.Td(f"{values.sum():.1f}", style={"textAlign": "right"})]
                )
            )
        return html.Table(rows, id="work", style={"fontSize": "13px", "borderSpacing": "8px 2px"})

    # ------------------------------------------------------------------ pin / compare

    @app.callback(
        Output("pinned", "data"),
        Input("pin", "n_clicks"),
        Input("unpin", "n_clicks"),
        State("current", "data"),
        prevent_initial_call=True,
    )
    def pin(_pin, _unpin, current):
        if ctx.triggered_id == "unpin":
            return None
        return current or no_update

    @app.callback(Output("compare", "children"), Input("pinned", "data"), Input("current", "data"))
    def compare(pinned, current):
        if not pinned or not current:
            return html.Div("Compare: pin a state to see the current one beside it.")
        return compare_table(pinned, current)

    # ------------------------------------------------------------------ re-optimise

    switch_outputs = [Output(f"switch-{m}", "value", allow_duplicate=True) for m in MUSCLES]

    @app.callback(
        Output("reopt-progress", "children"),
        Output("poll", "disabled"),
        Input("reoptimise", "n_clicks"),
        [State(f"{k}-{m}", "value") for k in FACTOR_KINDS for m in MUSCLES]
        + [State(f"switch-{m}", "value") for m in MUSCLES]
        + [
            State("parameter-set", "value"),
            State("posture", "value"),
            State("depth", "value"),
            State("ramp-rate", "value"),
            State("options", "value"),
        ],
        State("tab-id", "data"),
        State("current", "data"),
        prevent_initial_call=True,
    )
    def start_reoptimise(n_clicks, *args):
        *values, tab_id, current = args
        tab = tabs.get(tab_id or "")
        state, errors = engine.check(raw_values(values))
        if state is None:
            return "Not re-optimised: " + "; ".join(errors), no_update
        with tabs._lock:
            if tab.job is not None and not tab.job.done.is_set():
                return "A re-optimisation of this tab is running: wait for it.", False
            start_apex = (current or {}).get("summary", {}).get("apex_height_m")
            job = tab.job = _Job(state, start_apex)
        try:
            same = current is not None and ExploreState.from_dict(current["state"]) == state
        except Exception:
            same = False
        job.start_payload = current if same else None

        def progress(entry: dict[str, Any]) -> None:
            job.progress = dict(entry)

        def run() -> None:
            try:
                result = reoptimise(engine, state, progress)
                job.result = {
                    "switch_times": [float(v) for v in result.switch_times_s],
                    "apex_height_m": float(result.apex_height_m),
                    "evaluations": int(result.evaluations),
                    "wall_time_s": float(result.wall_time_s),
                    "status": result.status,
                }
            except Exception as err:  # shown in the page; the server goes on
                job.error = f"{type(err).__name__}: {err}"
            finally:
                job.elapsed_s = time.monotonic() - job.started
                job.done.set()

        threading.Thread(target=run, name="reoptimise", daemon=True).start()
        return "Re-optimising…", False

    @app.callback(
        Output("reopt-progress", "children", allow_duplicate=True),
        Output("poll", "disabled", allow_duplicate=True),
        Output("pinned", "data", allow_duplicate=True),
        *switch_outputs,
        Input("poll", "n_intervals"),
        State("tab-id", "data"),
        State("pinned", "data"),
        prevent_initial_call=True,
    )
    def poll(_n, tab_id, pinned):
        tab = tabs.get(tab_id or "")
        job = tab.job
        nothing = [no_update] * n6
        if job is None:
            return no_update, True, no_update, *nothing
        if not job.done.is_set():
            p = job.progress
            text = f"Re-optimising… {time.monotonic() - job.started:.1f} s"
            if p:
                text += (
                    f", {p.get('evaluations', 0)} jumps, best apex "
                    f"{fmt_mm(p.get('best_apex_m', float('nan')))}"
                )
            return html.Div(text, id="reopt-running"), False, no_update, *nothing
        # the finished job stays: the page may drop this answer for a later poll's
        # (Dash keeps the latest answer of a callback), which must then say the same
        if job.error is not None:
            return f"Re-optimisation failed: {job.error}", True, no_update, *nothing
        r = job.result
        start = job.start_payload
        pin = no_update
        if not pinned and start is not None:  # a pin of the user's own stays
            pin = {**start, "label": "the control it started from"}
        text = (
            f"Re-optimised in {job.elapsed_s:.2f} s (the optimiser {r['wall_time_s']:.2f} s, "
            f"{r['evaluations']} jumps, {r['status']}): apex {fmt_mm(r['apex_height_m'])}"
            + (f", from {fmt_mm(job.start_apex)}" if job.start_apex is not None else "")
            + "."
        )
        head = html.Tr([html.Th("switch (ms)"), *[html.Th(m) for m in MUSCLES], html.Th("apex")])
        before = [1000 * v for v in job.start.switch_times]
        after = [1000 * v for v in r["switch_times"]]
        table = html.Table(
            [
                head,
                html.Tr(
                    [html.Td("started from"), *[html.Td(f"{v:.1f}") for v in before]]
                    + [html.Td(fmt_mm(job.start_apex) if job.start_apex is not None else "")]
                ),
                html.Tr(
                    [html.Td("optimised"), *[html.Td(f"{v:.1f}") for v in after]]
                    + [html.Td(fmt_mm(r["apex_height_m"]))]
                ),
            ],
            id="reopt-table",
            style={"borderSpacing": "6px 1px"},
        )
        return (
            html.Div([html.Div(text, id="reopt-done"), table]),
            True,
            pin,
            *[f"{v:.6f}" for v in r["switch_times"]],
        )

    # ------------------------------------------------------------------ export / load

    @app.callback(
        Output("download", "data"),
        Input("export-study", "n_clicks"),
        Input("export-result", "n_clicks"),
        Input("export-report", "n_clicks"),
        State("current", "data"),
        State("pinned", "data"),
        prevent_initial_call=True,
    )
    def export(_s, _r, _f, current, pinned):
        if not current:
            raise PreventUpdate
        state = ExploreState.from_dict(current["state"])
        if ctx.triggered_id == "export-study":
            return {"content": study_text(state), "filename": "explorer_study.yaml"}
        if ctx.triggered_id == "export-report":
            states = {"current": state}
            if pinned and pinned.get("state"):
                states["pinned"] = ExploreState.from_dict(pinned["state"])
            return {
                "content": report_zip(engine, states),
                "filename": "explorer_report.zip",
                "base64": True,
            }
        return {"content": result_text(engine, state), "filename": "explorer_result.json"}

    @app.callback(
        Output("messages", "children", allow_duplicate=True),
        *[Output(f"{k}-{m}", "value", allow_duplicate=True) for k in FACTOR_KINDS for m in MUSCLES],
        *switch_outputs,
        Output("posture", "value", allow_duplicate=True),
        Output("depth", "value", allow_duplicate=True),
        Output("ramp-rate", "value", allow_duplicate=True),
        Output("options", "value", allow_duplicate=True),
        Input("load-result", "contents"),
        State("load-result", "filename"),
        prevent_initial_call=True,
    )
    def load(contents, filename):

        n_out = 1 + 4 * n6 + 4
        try:
            state = state_from_result_upload(contents, filename or "result")
        except (DrakeJumpError, ValueError) as err:
            return [f"not loaded: {err}"] + [no_update] * (n_out - 1)
        options = [k for k in ("monoarticular_gas", "one_leg") if getattr(state, k)]
        return [
            f"loaded {filename}",
            *[f"{getattr(state, k)[i]:g}" for k in FACTOR_KINDS for i in range(n6)],
            *[f"{v:.6f}" for v in state.switch_times],
            state.posture,
            f"{state.depth:g}",
            "" if math.isinf(state.ramp_rate) else f"{state.ramp_rate:g}",
            options,
        ]

    return app


def compare_table(pinned: dict, current: dict):
    """The pinned and the current state's readouts and work side by side, with differences."""
    from dash import html

    if not pinned.get("summary"):
        return html.Div("Pinned: a state without a jump.")
    a, b = pinned["summary"], current["summary"]
    rows = [html.Tr([html.Th(""), html.Th("pinned"), html.Th("current"), html.Th("difference")])]

    def row(label: str, x: float, y: float, scale: float = 1.0, spec: str = ".1f", unit: str = ""):
        rows.append(
            html.Tr(
                [
                    html.Td(label),
                    html.Td(f"{scale * x:{spec}}{unit}"),
                    html.Td(f"{scale * y:{spec}}{unit}"),
                    html.Td(f"{scale * (y - x):+{spec}}{unit}"),
                ]
            )
        )

    row("apex", a["apex_height_m"], b["apex_height_m"], 1000, ".1f", " mm")
    row("rise", a["rise_m"], b["rise_m"], 1000, ".1f", " mm")
    row("take-off", a["takeoff_time_s"], b["takeoff_time_s"], 1000, ".1f", " ms")
    row("efficacy", a["efficacy_ratio"], b["efficacy_ratio"], 1, ".3f")
    row("MTC work", a["total_mtc_work_J"], b["total_mtc_work_J"], 1, ".1f", " J")
    for m in MUSCLES:
        row(f"{m} MTC work", a["mtc_work_J"][m], b["mtc_work_J"][m], 1, ".1f", " J")
    sa, sb = pinned["state"], current["state"]
    for i, m in enumerate(MUSCLES):
        row(f"{m} switch", sa["switch_times"][i], sb["switch_times"][i], 1000, ".1f", " ms")
    changed = [
        f"{k}" for k in ("fmax", "lce_opt", "compliance", "posture", "depth", "ramp_rate",
                         "monoarticular_gas", "one_leg", "parameter_set")
        if sa.get(k) != sb.get(k)
    ]  # fmt: skip
    label = pinned.get("label", "pinned")
    return html.Div(
        [
            html.Div(f"Compare ({label}); changed: {', '.join(changed) or 'the control only'}"),
            html.Table(rows, id="compare-table", style={"borderSpacing": "8px 1px"}),
        ]
    )


# ----------------------------------------------------------------------------- files


def study_dict(state: ExploreState, name: str = "explorer") -> dict[str, Any]:
    """A study file of one condition: this state's model and control."""
    return {
        "name": name,
        "description": "A state of the drake-jump explorer.",
        "model": state.parameter_set,
        "conditions": [
            {
                "name": "explored",
                "manipulations": state.manipulations(),
                "control": {"switch_times": [float(v) for v in state.switch_times]},
            }
        ],
    }


def study_text(state: ExploreState) -> str:
    import yaml

    return yaml.safe_dump(study_dict(state), sort_keys=False)


def result_text(engine: JumpEngine, state: ExploreState) -> str:
    """The result file (JSON record, as ``drake-jump simulate --json``) of ``state``'s jump,
    simulated on the Diagram."""

    model, posture = engine.simulation_model(state)
    result = simulate(model, state.control(), posture=posture)
    return json.dumps(result.record())


def report_zip(engine: JumpEngine, states: dict[str, ExploreState]) -> str:
    """A report folder (``drake-jump report``'s, PNG figures, no animation or replay) of
    the jumps of ``states`` simulated on the Diagram, zipped, base64."""
    import base64
    import io
    import tempfile
    import zipfile
    from pathlib import Path

    results, models = {}, {}
    for name, state in states.items():
        model, posture = engine.simulation_model(state)
        results[name] = simulate(model, state.control(), posture=posture)
        models[name] = model
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report"
        write_report(
            results,
            out,
            models=models,
            title="drake-jump explorer",
            formats=("png",),
            animation=False,
            replay=False,
        )
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(out.rglob("*")):
                if path.is_file():
                    z.write(path, Path("report") / path.relative_to(out))
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def state_from_record(record: Any, where: str = "result") -> ExploreState:
    """The explorer state of a result record (its manipulations and switch times)."""

    loaded = result_from_record(record, where)
    result = loaded.result
    strings = list(getattr(result, "manipulations", ()) or ())
    values: dict[str, Any] = {
        "switch_times": [float(v) for v in result.switch_times],
        "fmax": [1.0] * 6,
        "lce_opt": [1.0] * 6,
        "compliance": [1.0] * 6,
    }
    name = str(getattr(result, "model", "revised"))
    values["parameter_set"] = "original" if name.startswith("original") else "revised"
    rate = getattr(result, "ramp_rate", math.inf)
    values["ramp_rate"] = None if rate is None or math.isinf(rate) else rate
    for s in strings:
        kind, _, rest = s.partition(":")
        if kind in ("strengthen", "tendon-compliance"):
            muscles, _, factor = rest.rpartition(":")
            key = "fmax" if kind == "strengthen" else "compliance"
            for m in muscles.split(","):
                for i in range(6) if m == "ALL" else [MUSCLES.index(m)]:
                    values[key][i] *= float(factor)
        elif kind == "scale" and rest.startswith("muscles.") and ".optimal_ce_length=" in rest:
            m = rest.split(".")[1]
            values["lce_opt"][MUSCLES.index(m)] *= float(rest.rpartition("=")[2])
        elif kind == "posture":
            if rest.startswith("depth="):
                values["posture"], values["depth"] = DEPTH, float(rest[6:])
            elif "," not in rest:
                values["posture"] = rest
            else:
                raise InputError(f"{where}: explicit posture angles are not an explorer control")
        elif kind == "monoarticular-gas":
            values["monoarticular_gas"] = True
        elif kind == "one-leg":
            values["one_leg"] = True
        elif kind == "ramp-rate":
            values["ramp_rate"] = float(rest)
        else:
            raise InputError(f"{where}: manipulation {s!r} is not an explorer control")
    state, errors = ExploreState(), []

    state, errors = check_state(values)
    if state is None:
        raise InputError(f"{where}: " + "; ".join(errors))
    return state


def state_from_result_upload(contents: str, filename: str) -> ExploreState:
    import base64

    if not contents or "," not in contents:
        raise InputError("empty upload")
    data = base64.b64decode(contents.split(",", 1)[1])
    try:
        record = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{filename}: not a JSON result file ({err})") from None
    return state_from_record(record, filename)


# ----------------------------------------------------------------------------- serving


def check_port(host: str, port: int) -> None:
    """InputError (one line) when ``host:port`` cannot be bound (in use, or not ours)."""

    if not 0 < int(port) < 65536:
        raise InputError(f"--port: {port} is not a port number (1 to 65535)")
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            s.bind((host, int(port)))
    except OSError as err:
        reason = "in use" if err.errno in (98, 48) else err.strerror
        raise InputError(f"port {port} on {host} is {reason}: choose another with --port") from None


class Server:
    """The explorer's threaded WSGI server on ``host:port`` (``port`` 0: a free one)."""

    def __init__(self, app, host: str = "127.0.0.1", port: int = 8050) -> None:
        import logging

        from werkzeug.serving import make_server

        logging.getLogger("werkzeug").setLevel(logging.ERROR)
        if port:
            check_port(host, port)
        self.server = make_server(host, port, app.server, threaded=True)
        self.host, self.port = host, self.server.server_port
        self._thread: threading.Thread | None = None
        self.meshcat = None
        """The :class:`~drake_jump.explorer.meshcat_view.MeshcatView` to close with it."""

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def serve_forever(self) -> None:
        self.server.serve_forever()

    def start(self) -> Server:
        """Serve from a daemon thread (tests, notebooks, :func:`explore` in a script)."""
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:  # serving from a thread: end its loop first
            self.server.shutdown()
        self.server.server_close()
        if self._thread is not None:
            self._thread.join(5)
            self._thread = None
        if self.meshcat is not None:
            self.meshcat.close()
            self.meshcat = None


def warm_up(engine: JumpEngine, state: ExploreState | None = None) -> JumpView:
    """Build the default skeleton, load its compiled jump and solve the start (a few s once)."""
    return engine.jump(state or ExploreState())
