"""A few inline-SVG charts, so the report needs no plotting library and stays a small text file.

Each function returns one ``<svg>`` element as a string; every label passes through
:func:`esc`. Coordinates are rounded to 0.1 px to keep the markup short.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from html import escape

import numpy as np

FONT = 11
GRID = "#e3e6ea"
INK = "#333"
MUTED = "#888"


def esc(s: object) -> str:
    return escape(str(s), quote=True)


def _f(v: float) -> str:
    return f"{v:.1f}".rstrip("0").rstrip(".")


@dataclass(frozen=True)
class Scale:
    """Linear map from data [lo, hi] to pixels [a, b]."""

    lo: float
    hi: float
    a: float
    b: float

    def __call__(self, v: float) -> float:
        span = self.hi - self.lo
        return self.a + (self.b - self.a) * ((v - self.lo) / span if span else 0.5)


def nice_ticks(lo: float, hi: float, n: int = 5, integer: bool = False) -> list[float]:
    """About ``n`` round tick values covering [lo, hi] (whole numbers only for counts)."""
    if not math.isfinite(lo) or not math.isfinite(hi) or hi <= lo:
        return [lo]
    raw = max((hi - lo) / max(1, n), 1.0 if integer else 0.0)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    return [round(start + i * step, 10) for i in range(int((hi - start) / step + 1e-9) + 1)]


def _tick_label(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"


def svg_open(w: int, h: int, label: str) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" height="{h}" '
            f'role="img" aria-label="{esc(label)}" font-family="sans-serif" font-size="{FONT}">')


def text(x: float, y: float, s: object, anchor: str = "start", color: str = INK, size: int = FONT,
         extra: str = "") -> str:
    return (f'<text x="{_f(x)}" y="{_f(y)}" text-anchor="{anchor}" fill="{color}" font-size="{size}"{extra}>'
            f"{esc(s)}</text>")


def line(x1: float, y1: float, x2: float, y2: float, color: str = INK, width: float = 1, dash: str = "") -> str:
    d = f' stroke-dasharray="{dash}"' if dash else ""
    return f'<line x1="{_f(x1)}" y1="{_f(y1)}" x2="{_f(x2)}" y2="{_f(y2)}" stroke="{color}" stroke-width="{width}"{d}/>'


def polyline(xs: np.ndarray, ys: np.ndarray, color: str, width: float = 1.5, title: str = "",
             opacity: float = 1.0) -> str:
    pts = " ".join(f"{_f(x)},{_f(y)}" for x, y in zip(xs, ys))
    tip = f"<title>{esc(title)}</title>" if title else ""
    return (f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="{width}" '
            f'stroke-opacity="{opacity}" stroke-linejoin="round">{tip}</polyline>')


def rect(x: float, y: float, w: float, h: float, color: str, title: str = "") -> str:
    tip = f"<title>{esc(title)}</title>" if title else ""
    return f'<rect x="{_f(x)}" y="{_f(y)}" width="{_f(max(w, 0))}" height="{_f(max(h, 0))}" fill="{color}">{tip}</rect>'


LEGEND_ROW = 16


def _legend_width(label: str) -> float:
    return 28 + 6.2 * len(label)


def legend_rows(items: list[tuple[str, str]], x: float, max_x: float) -> int:
    """How many rows :func:`legend` needs between x and max_x."""
    rows, cx = 1, x
    for label, _ in items:
        if cx > x and cx + _legend_width(label) > max_x:
            rows, cx = rows + 1, x
        cx += _legend_width(label)
    return rows


def legend(items: list[tuple[str, str]], x: float, y: float, max_x: float = 1e9) -> str:
    """Colour swatches with labels from (x, y), wrapping to a new row before max_x."""
    out, cx, cy = [], x, y
    for label, color in items:
        if cx > x and cx + _legend_width(label) > max_x:
            cx, cy = x, cy + LEGEND_ROW
        out.append(rect(cx, cy - 8, 12, 8, color) + text(cx + 16, cy, label))
        cx += _legend_width(label)
    return "".join(out)


def axes(xs: Scale, ys: Scale, xlabel: str, ylabel: str, integer: bool = False) -> str:
    """Grid lines, tick labels and axis titles for a plot area."""
    out = []
    for v in nice_ticks(xs.lo, xs.hi, integer=integer):
        px = xs(v)
        out.append(line(px, ys.a, px, ys.b, GRID) + text(px, ys.a + 14, _tick_label(v), "middle", MUTED))
    for v in nice_ticks(ys.lo, ys.hi, integer=integer):
        py = ys(v)
        out.append(line(xs.a, py, xs.b, py, GRID) + text(xs.a - 5, py + 4, _tick_label(v), "end", MUTED))
    out.append(line(xs.a, ys.a, xs.b, ys.a, MUTED) + line(xs.a, ys.a, xs.a, ys.b, MUTED))
    out.append(text((xs.a + xs.b) / 2, ys.a + 30, xlabel, "middle"))
    out.append(text(14, (ys.a + ys.b) / 2, ylabel, "middle", extra=f' transform="rotate(-90 14 {_f((ys.a + ys.b) / 2)})"'))
    return "".join(out)


def x_axis(xs: Scale, y: float, label: str) -> str:
    """A bare horizontal axis at height ``y``: ticks, their values and a title."""
    out = [line(xs.a, y, xs.b, y, MUTED)]
    for v in nice_ticks(xs.lo, xs.hi, 8, integer=True):
        out.append(line(xs(v), y, xs(v), y + 4, MUTED) + text(xs(v), y + 15, _tick_label(v), "middle", MUTED))
    return "".join(out) + text((xs.a + xs.b) / 2, y + 30, label, "middle")


@dataclass(frozen=True)
class Series:
    label: str
    color: str
    x: np.ndarray
    y: np.ndarray
    dash: str = ""


def line_chart(series: list[Series], xlabel: str, ylabel: str, label: str, w: int = 460, h: int = 260,
               integer: bool = False) -> str:
    """Several series on shared axes (at least 0..1 on each), legend above."""
    xmax = max([1.0] + [float(np.max(s.x)) for s in series if len(s.x)])
    ymax = max([1.0] + [float(np.max(s.y)) for s in series if len(s.y)])
    xs, ys = Scale(0, xmax, 56, w - 16), Scale(0, ymax * 1.05, h - 42, 28)
    body = [axes(xs, ys, xlabel, ylabel, integer), legend([(s.label, s.color) for s in series], 56, 16)]
    for s in series:
        if len(s.x):
            pl = polyline(np.array([xs(v) for v in s.x]), np.array([ys(v) for v in s.y]), s.color, 2, s.label)
            body.append(pl.replace("<polyline ", f'<polyline stroke-dasharray="{s.dash}" ') if s.dash else pl)
    return svg_open(w, h, label) + "".join(body) + "</svg>"


def hbar_chart(rows: list[tuple[str, float, str]], label: str, w: int = 560, unit: str = "") -> str:
    """One horizontal bar per (label, value, colour); labels left, values right."""
    bar_h, top, left = 18, 8, min(330, 20 + 6 * max([10] + [len(r[0]) for r in rows]))
    h = top + bar_h * len(rows) + 8
    vmax = max([1.0] + [r[1] for r in rows])
    xs = Scale(0, vmax, left, w - 50)
    out = []
    for i, (name, value, color) in enumerate(rows):
        y = top + i * bar_h
        out.append(text(left - 6, y + 12, name, "end"))
        out.append(rect(left, y + 2, xs(value) - left, bar_h - 5, color, f"{name}: {value:g}{unit}"))
        out.append(text(xs(value) + 4, y + 12, f"{value:g}{unit}", color=MUTED))
    return svg_open(w, h, label) + "".join(out) + "</svg>"
