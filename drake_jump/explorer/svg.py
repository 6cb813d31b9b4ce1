"""The explorer's charts as SVG text, drawn on the server.

A change of a control redraws six panels of six curves and the stick figures; Plotly
took about 200 ms a change to draw them in a browser without a GPU, an SVG image of
polylines takes a few milliseconds to write here and to show there. The page shows
them as images (``data:`` URIs): no script, nothing fetched.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from html import escape

import numpy as np

FONT = "font-family='sans-serif' font-size='11'"
TITLE_FONT = "font-family='sans-serif' font-size='12'"


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    """About ``n`` round tick values spanning [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi <= lo:
        hi = lo + (abs(lo) or 1.0) * 0.1
    raw = (hi - lo) / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    return [round(first + k * step, 10) for k in range(int((hi - first) / step + 1e-9) + 1)]


def _label(v: float) -> str:
    return f"{v:g}" if abs(v) >= 1e-9 else "0"


class Panel:
    """One chart at (x0, y0) of size (w, h) px in an SVG canvas, with its data ranges."""

    def __init__(self, x0, y0, w, h, xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]):
        self.x0, self.y0, self.w, self.h = x0, y0, w, h
        allx = np.concatenate([np.asarray(x, float).ravel() for x in xs]) if xs else np.zeros(1)
        ally = np.concatenate([np.asarray(y, float).ravel() for y in ys]) if ys else np.zeros(1)
        allx, ally = allx[np.isfinite(allx)], ally[np.isfinite(ally)]
        self.xlo, self.xhi = (float(allx.min()), float(allx.max())) if allx.size else (0.0, 1.0)
        ylo, yhi = (float(ally.min()), float(ally.max())) if ally.size else (0.0, 1.0)
        pad = 0.05 * ((yhi - ylo) or 1.0)
        self.ylo, self.yhi = ylo - pad, yhi + pad
        if self.xhi <= self.xlo:
            self.xhi = self.xlo + 1.0

    def px(self, x) -> np.ndarray:
        return self.x0 + (np.asarray(x, float) - self.xlo) / (self.xhi - self.xlo) * self.w

    def py(self, y) -> np.ndarray:
        return self.y0 + self.h - (np.asarray(y, float) - self.ylo) / (self.yhi - self.ylo) * self.h

    def frame(self, title: str, xlabel: str) -> list[str]:
        out = [
            f"<rect x='{self.x0}' y='{self.y0}' width='{self.w}' height='{self.h}' "
            "fill='white' stroke='#bbb'/>",
            f"<text x='{self.x0}' y='{self.y0 - 6}' {TITLE_FONT}>{escape(title)}</text>",
        ]
        for t in nice_ticks(self.xlo, self.xhi):
            x = float(self.px(t))
            out.append(
                f"<line x1='{x:.1f}' y1='{self.y0}' x2='{x:.1f}' y2='{self.y0 + self.h}' "
                "stroke='#eee'/>"
                f"<text x='{x:.1f}' y='{self.y0 + self.h + 13}' {FONT} text-anchor='middle'>"
                f"{_label(t)}</text>"
            )
        for t in nice_ticks(self.ylo, self.yhi, 4):
            y = float(self.py(t))
            out.append(
                f"<line x1='{self.x0}' y1='{y:.1f}' x2='{self.x0 + self.w}' y2='{y:.1f}' "
                "stroke='#eee'/>"
                f"<text x='{self.x0 - 4}' y='{y + 4:.1f}' {FONT} text-anchor='end'>"
                f"{_label(t)}</text>"
            )
        if xlabel:
            out.append(
                f"<text x='{self.x0 + self.w / 2}' y='{self.y0 + self.h + 27}' {FONT} "
                f"text-anchor='middle'>{escape(xlabel)}</text>"
            )
        return out

    def polyline(self, x, y, color: str, width: float = 1.6, dash: str | None = None) -> str:
        pts = np.column_stack([self.px(x), self.py(y)])
        pts = np.round(pts[np.all(np.isfinite(pts), axis=1)], 1)
        text = " ".join(map(str, pts.ravel().tolist()))  # x y x y ...: SVG's point list
        extra = f" stroke-dasharray='{dash}'" if dash else ""
        return (
            f"<polyline points='{text}' fill='none' stroke='{color}' "
            f"stroke-width='{width}'{extra}/>"
        )


def document(width: int, height: int, body: list[str]) -> str:
    return (
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{height}' "
        f"viewBox='0 0 {width} {height}'>" + "".join(body) + "</svg>"
    )


def data_uri(svg: str) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg.encode("utf-8")).decode("ascii")
