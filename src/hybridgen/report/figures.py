"""The report's figures: success over attempts, failures, end-effector paths, the D/R timeline."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .rundata import DemoTrace, StageFile
from .svg import (LEGEND_ROW, MUTED, GRID, Scale, Series, axes, esc, hbar_chart, legend, legend_rows, line, line_chart, polyline, rect,
                  svg_open, text, x_axis)

COLORS = {"source": "#4c72b0", "stage1": "#dd8452", "stage2": "#55a868", "mimicgen": "#c44e52"}
LABEL_COLORS = {"D": "#3d6fb0", "R": "#f2a541"}
STAGE_COLORS = ("#8172b3", "#937860", "#da8bc3", "#8c8c8c", "#ccb974", "#64b5cd")
MAX_POINTS = 150  # per drawn path: enough for a smooth curve, few bytes
_REASON = re.compile(r"^subtask (\d+) \(([^)]*)\) (.*)$")


def runs(seq: Sequence) -> list[tuple[int, int, object]]:
    """Maximal runs of equal values as (start, end exclusive, value)."""
    out: list[tuple[int, int, object]] = []
    for i, v in enumerate(seq):
        if out and out[-1][2] == v:
            out[-1] = (out[-1][0], i + 1, v)
        else:
            out.append((i, i + 1, v))
    return out


def success_curve(f: StageFile) -> Series:
    """Successes after n attempts, drawn through its change points: flat over failures, up by one per success."""
    n = int(f.stats.get("next_attempt", f.stats.get("attempts", 0)) or 0)
    xs, ys = [0.0], [0.0]
    for k, a in enumerate(f.attempts, 1):
        if a > xs[-1]:
            xs.append(float(a))
            ys.append(float(k - 1))
        xs.append(a + 1.0)
        ys.append(float(k))
    if n > xs[-1]:
        xs.append(float(n))
        ys.append(ys[-1])
    return Series(f.name, COLORS.get(f.name, MUTED), np.array(xs), np.array(ys))


def success_figure(files: list[StageFile]) -> str:
    series = [success_curve(f) for f in files]
    return line_chart(series, "attempts", "successful demos", "successes over attempts", integer=True)


@dataclass(frozen=True)
class Failure:
    stage: str
    subtask: int | None
    what: str  # the subtask's object and signal
    cause: str
    count: int


def failures(files: list[StageFile]) -> list[Failure]:
    """The generators' failure reasons split into subtask and cause (simulator errors as their own cause)."""
    out = []
    for f in files:
        for reason, count in sorted(f.stats.get("failure_reasons", {}).items(), key=lambda kv: -kv[1]):
            m = _REASON.match(reason)
            sub, what, cause = (int(m.group(1)), m.group(2), m.group(3)) if m else (None, "", reason)
            out.append(Failure(f.name, sub, what, cause, int(count)))
        if f.stats.get("sim_errors"):
            out.append(Failure(f.name, None, "", "simulator error (attempt retried)", int(f.stats["sim_errors"])))
    return out


def failure_figure(rows: list[Failure]) -> str:
    bars = [(f"{r.stage} · subtask {r.subtask if r.subtask is not None else '–'} · {r.cause}", float(r.count),
             COLORS.get(r.stage, MUTED)) for r in rows]
    return hbar_chart(bars, "failures per subtask and cause")


def _subsample(p: np.ndarray) -> np.ndarray:
    return p if len(p) <= MAX_POINTS else p[np.linspace(0, len(p) - 1, MAX_POINTS).astype(int)]


def _groups(files: list[StageFile]) -> list[tuple[str, str, list[np.ndarray]]]:
    return [(f.name, COLORS.get(f.name, MUTED), [_subsample(t.eef) for t in f.samples]) for f in files if f.samples]


def _fit(points: np.ndarray, w: float, h: float, pad: float) -> tuple[float, float, float]:
    """Uniform scale and offsets that fit 2-D ``points`` into a w x h box (equal aspect)."""
    lo, hi = points.min(0), points.max(0)
    span = np.maximum(hi - lo, 1e-6)
    s = min((w - 2 * pad) / span[0], (h - 2 * pad) / span[1])
    ox = pad + ((w - 2 * pad) - s * span[0]) / 2 - s * lo[0]
    oy = pad + ((h - 2 * pad) - s * span[1]) / 2 + s * hi[1]
    return s, ox, oy


def _project(p: np.ndarray, az: float, el: float) -> np.ndarray:
    """Orthographic view from azimuth ``az``, elevation ``el`` (radians): (N, 3) -> (N, 2), y up."""
    right = np.array([-math.sin(az), math.cos(az), 0.0])
    up = np.array([-math.cos(az) * math.sin(el), -math.sin(az) * math.sin(el), math.cos(el)])
    return np.stack([p @ right, p @ up], axis=1)


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """The 12 edges of an axis-aligned box as (a, b, axis along)."""
    edges = []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        for bits in ((0, 0), (0, 1), (1, 0), (1, 1)):
            a, b = lo.copy(), lo.copy()
            b[axis] = hi[axis]
            for k, bit in zip(others, bits):
                a[k] = b[k] = hi[k] if bit else lo[k]
            edges.append((a, b, axis))
    return edges


def paths_3d(files: list[StageFile], w: int = 440, h: int = 360, az_deg: float = 35, el_deg: float = 25) -> str:
    """End-effector paths in an orthographic 3-D view inside their bounding box, starts dotted."""
    groups = _groups(files)
    if not groups:
        return ""
    allp = np.concatenate([p for _, _, ps in groups for p in ps])
    lo, hi = allp.min(0), allp.max(0)
    az, el = math.radians(az_deg), math.radians(el_deg)
    edges = _box_edges(lo, hi)
    corners = _project(np.array([e[0] for e in edges] + [e[1] for e in edges]), az, el)
    s, ox, oy = _fit(corners, w, h - 24, 44)

    def to_px(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = _project(np.atleast_2d(p), az, el)
        return ox + s * q[:, 0], 24 + oy - s * q[:, 1]

    out = [legend([(g, c) for g, c, _ in groups], 10, 14)]
    for a, b, axis in edges:
        (x1, x2), (y1, y2) = to_px(np.stack([a, b]))
        out.append(line(x1, y1, x2, y2, GRID))
    out += _axis_labels(edges, lo, hi, to_px)
    for name, color, paths in groups:
        for i, p in enumerate(paths):
            x, y = to_px(p)
            out.append(polyline(x, y, color, 1.4, f"{name} demo {i}", 0.85))
            out.append(f'<circle cx="{x[0]:.1f}" cy="{y[0]:.1f}" r="2.5" fill="{color}"/>')
    return svg_open(w, h, "end-effector paths, 3-D") + "".join(out) + "</svg>"


def _outer_edge(edges: list[tuple[np.ndarray, np.ndarray, int]], axis: int, lo: np.ndarray, to_px) -> np.ndarray:
    """Midpoint of the edge along ``axis`` on the box's outline: x and y on the floor nearest the
    viewer (lowest on screen), z the leftmost vertical edge."""
    cands = [(a + b) / 2 for a, b, ax in edges if ax == axis and (axis == 2 or a[2] == lo[2])]
    px = [tuple(float(v[0]) for v in to_px(m)) for m in cands]
    key = (lambda i: px[i][0]) if axis == 2 else (lambda i: -px[i][1])
    return cands[min(range(len(cands)), key=key)]


def _axis_labels(edges: list[tuple[np.ndarray, np.ndarray, int]], lo: np.ndarray, hi: np.ndarray, to_px) -> list[str]:
    """Name and range of x, y, z beside an outer edge of the box, pushed away from its centre, clear of the paths."""
    cx, cy = (float(v[0]) for v in to_px((lo + hi) / 2))
    out = []
    for axis, name in enumerate("xyz"):
        x, y = (float(v[0]) for v in to_px(_outer_edge(edges, axis, lo, to_px)))
        d = math.hypot(x - cx, y - cy) or 1.0
        lx, ly = x + 14 * (x - cx) / d, y + 14 * (y - cy) / d
        anchor = "end" if lx < cx - 20 else ("start" if lx > cx + 20 else "middle")
        out.append(text(lx, ly + 4, f"{name} {lo[axis]:.2f}…{hi[axis]:.2f} m", anchor, MUTED))
    return out


def paths_top(files: list[StageFile], w: int = 440, h: int = 360) -> str:
    """Top view (x right, y up, equal aspect) of the paths, with each demo's objects at step 0 as crosses."""
    groups = _groups(files)
    if not groups:
        return ""
    objs = [(f.name, n, p) for f in files for t in f.samples for n, p in t.objects_start.items()]
    pts = np.concatenate([p[:, :2] for _, _, ps in groups for p in ps] + [np.array([o[2][:2] for o in objs])]
                         if objs else [p[:, :2] for _, _, ps in groups for p in ps])
    lo, hi = pts.min(0), pts.max(0)
    pad = 0.08 * float(max(hi - lo))
    xs_, ys_ = _equal_scales(lo - pad, hi + pad, Scale(0, 1, 56, w - 16), Scale(0, 1, h - 42, 28))
    out = [axes(xs_, ys_, "x (m)", "y (m)"), legend([(g, c) for g, c, _ in groups] + [("objects at start", MUTED)], 56, 16)]
    for name, color, paths in groups:
        for i, p in enumerate(paths):
            out.append(polyline(np.array([xs_(v) for v in p[:, 0]]), np.array([ys_(v) for v in p[:, 1]]),
                                color, 1.4, f"{name} demo {i}", 0.85))
    for stage, obj, p in objs:
        x, y = xs_(float(p[0])), ys_(float(p[1]))
        out.append(f'<path d="M{x - 3:.1f},{y - 3:.1f}L{x + 3:.1f},{y + 3:.1f}M{x - 3:.1f},{y + 3:.1f}L{x + 3:.1f},'
                   f'{y - 3:.1f}" stroke="{COLORS.get(stage, MUTED)}" stroke-width="1.5"><title>{esc(stage)}: '
                   f"{esc(obj)}</title></path>")
    return svg_open(w, h, "end-effector paths, top view") + "".join(out) + "</svg>"


def _equal_scales(lo: np.ndarray, hi: np.ndarray, px: Scale, py: Scale) -> tuple[Scale, Scale]:
    """Data ranges widened so one metre is as long on x as on y."""
    span = hi - lo
    per = max(span[0] / abs(px.b - px.a), span[1] / abs(py.b - py.a))
    cx, cy = (lo + hi) / 2
    hx, hy = per * abs(px.b - px.a) / 2, per * abs(py.b - py.a) / 2
    return Scale(cx - hx, cx + hx, px.a, px.b), Scale(cy - hy, cy + hy, py.a, py.b)


@dataclass(frozen=True)
class TimelineRow:
    label: str
    trace: DemoTrace
    stages: list[int | None] | None = None  # per step, the program stage whose path constraints applied


def _signal_marks(t: DemoTrace, x: Scale, y: float) -> list[str]:
    out = []
    for name, sig in t.signals.items():
        on = np.flatnonzero(np.asarray(sig) > 0)
        if len(on):
            px = x(float(on[0]))
            out.append(f'<path d="M{px:.1f},{y:.1f}l-4,-6h8z" fill="#333"><title>{esc(name)} fires at step '
                       f"{int(on[0])}</title></path>")
    return out


def _row(r: TimelineRow, x: Scale, y: float) -> list[str]:
    t = r.trace
    out = [text(x.a - 8, y + 12, r.label, "end")]
    for a, b, v in runs(t.labels or "?" * len(t)):
        out.append(rect(x(a), y, x(b) - x(a), 14, LABEL_COLORS.get(str(v), GRID), f"{v} steps {a}–{b - 1}"))
    for a, b, v in runs(list(t.closed)):
        if v:
            out.append(rect(x(a), y + 16, x(b) - x(a), 3, "#555", f"gripper closed, steps {a}–{b - 1}"))
    if r.stages is not None:
        for a, b, v in runs(r.stages):
            if v is not None:
                out.append(rect(x(a), y + 21, x(b) - x(a), 4, STAGE_COLORS[(int(v) - 1) % len(STAGE_COLORS)],
                                f"planned in program stage {v}, steps {a}–{b - 1}"))
    return out + _signal_marks(t, x, y)


def timeline(rows: list[TimelineRow], stage_names: dict[int, str], w: int = 900) -> str:
    """One bar per demo: D/R labels, gripper closed below, where the planner's constraints applied, signals."""
    if not rows:
        return ""
    row_h = 32
    x = Scale(0, max(len(r.trace) for r in rows), 150, w - 12)
    items = [("D (kept from source)", LABEL_COLORS["D"]), ("R (replannable)", LABEL_COLORS["R"]),
             ("gripper closed", "#555")]
    items += [(name, STAGE_COLORS[(s - 1) % len(STAGE_COLORS)]) for s, name in sorted(stage_names.items())]
    top = 14 + LEGEND_ROW * legend_rows(items, 150, w) + 4
    h = top + row_h * len(rows) + 40
    out = [legend(items, 150, 14, w)]
    for i, r in enumerate(rows):
        out += _row(r, x, top + i * row_h)
    base = top + row_h * len(rows)
    out.append(x_axis(x, base + 2, "step (control rate, 20 Hz)"))
    return svg_open(w, h, "D/R labels over time") + "".join(out) + "</svg>"
