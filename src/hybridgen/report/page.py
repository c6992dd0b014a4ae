"""The report page: one self-contained HTML file (inline SVG and CSS, data-URI image and videos, no script)."""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass

from ..constraints.program import ConstraintProgram
from ..errors import TaskError
from ..tasks import TaskSpec, get_task
from .figures import (COLORS, Failure, TimelineRow, failure_figure, failures, paths_3d, paths_top, success_figure,
                      timeline)
from .program import ConstraintRow, active_stages, constraint_rows
from .rundata import RunData, StageFile
from .svg import esc
from .video import Clip

TIMELINE_DEMOS = 3  # per file

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#222;background:#f6f7f9}
main{max-width:980px;margin:0 auto;padding:16px 20px 40px}
h1{font-size:22px;margin:8px 0 2px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #dde;padding-bottom:4px}
.sub{color:#666;font-size:13px}section{background:#fff;border:1px solid #e2e4e8;border-radius:6px;padding:4px 16px 14px;
margin-top:14px}.cards{display:flex;gap:10px;flex-wrap:wrap;margin-top:12px}.card{background:#fff;border:1px solid #e2e4e8;
border-left:5px solid var(--c);border-radius:6px;padding:8px 14px;min-width:150px}.card b{font-size:20px;display:block}
.card span{color:#666;font-size:12px}table{border-collapse:collapse;font-size:13px;margin:6px 0}
td,th{border-bottom:1px solid #eceef1;padding:3px 10px 3px 0;text-align:left;vertical-align:top}th{color:#555;font-weight:600}
td.n,th.n{text-align:right}.row{display:flex;gap:12px;flex-wrap:wrap}.note{color:#666;font-size:12px;max-width:900px}
pre{background:#fafbfc;border:1px solid #eceef1;padding:8px;font-size:12px;overflow:auto;line-height:1.35}
summary{cursor:pointer;font-size:13px;color:#444;margin-top:8px}.row>div{flex:1;min-width:300px}
pre .on{background:#fff3d6}pre .ln{color:#aaa;display:inline-block;width:3em;user-select:none}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(150px,1fr));gap:10px}figure{margin:0}
figcaption{font-size:12px;color:#555}video,img.kp{display:block;max-width:100%;image-rendering:auto;border:1px solid #ddd}
video{width:128px;height:128px}img.kp{width:384px}
"""


@dataclass(frozen=True)
class PageInputs:
    """What the page shows beyond the run's files."""

    clips: list[Clip]
    video_note: str = ""
    program: ConstraintProgram | None = None
    program_error: str = ""


def data_uri(mime: str, payload: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(payload).decode('ascii')}"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _table(head: list[str], rows: list[list[object]], numeric: set[int] = frozenset()) -> str:
    th = "".join(f'<th class="{"n" if i in numeric else ""}">{esc(h)}</th>' for i, h in enumerate(head))
    body = "".join("<tr>" + "".join(f'<td class="{"n" if i in numeric else ""}">{esc(v)}</td>' for i, v in enumerate(r))
                   + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _task(data: RunData) -> TaskSpec | None:
    try:
        return get_task(data.task)
    except TaskError:
        return None


def header(data: RunData) -> str:
    cfg = data.summary.get("config", {})
    bits = [f"method {cfg.get('method', 'hybridgen')}", f"analysis {cfg.get('vlm', '?')}",
            f"sources {cfg.get('sources', '?')}", f"stage 1 {cfg.get('stage1', '?')}", f"wanted {cfg.get('num', '?')}",
            f"seed {cfg.get('seed', '?')}"]
    ex = data.summary.get("execution") or {}
    extras = [k for k, v in ex.items() if v not in (None, 0, 0.0, False) and k not in ("catch_up_tol", "max_grasp_rot")]
    bits.append("execution " + (", ".join(extras) if extras else "paper (nothing added)"))
    state = "" if data.summary else " · run not finished (no run.json yet): live stats"
    spec = _task(data)
    return (f"<h1>hybridgen run: {esc(data.task)}</h1><div class='sub'>{esc(spec.description if spec else '')}</div>"
            f"<div class='sub'>{esc(' · '.join(bits))}{esc(state)}</div>"
            f"<div class='sub'>{esc(data.run_dir.resolve())} · report built {esc(time.strftime('%Y-%m-%d %H:%M'))}</div>")


def cards(data: RunData) -> str:
    out = []
    for f in data.files:
        if f.name == "source":
            line = f"{f.total} demos"
        else:
            a = int(f.stats.get("attempts", 0))
            line = f"{f.total} demos · {a} attempts · {_pct(f.total / a) if a else '–'}"
        out.append(f"<div class='card' style='--c:{COLORS.get(f.name, '#888')}'><span>{esc(f.name)}</span>"
                   f"<b>{f.total}</b><span>{esc(line)}</span></div>")
    return f"<div class='cards'>{''.join(out)}</div>"


def success_section(gen: list[StageFile]) -> str:
    if not gen:
        return ""
    rows = [[f.name, f.stats.get("attempts", 0), f.total, _pct(float(f.stats.get("success_rate", 0.0))),
             f"{float(f.stats.get('seconds_per_attempt', 0.0)):.2f}", f"{float(f.stats.get('env_steps_per_second', 0.0)):.0f}",
             f.stats.get("sim_errors", 0)] for f in gen]
    tab = _table(["file", "attempts", "successes", "rate", "s / attempt", "env steps / s", "sim errors"], rows,
                 {1, 2, 3, 4, 5, 6})
    return (f"<section><h2>Success over attempts</h2><div class='row'>{success_figure(gen)}<div>{tab}"
            "<p class='note'>Each step of a curve is one successful attempt (its index is stored on the demo as "
            "<code>attempt</code>); flat stretches are failed attempts.</p></div></div></section>")


def _subtask_name(spec: TaskSpec | None, r: Failure) -> str:
    if r.subtask is None:
        return "–"
    if spec is not None and r.subtask < len(spec.subtasks):
        s = spec.subtasks[r.subtask]
        return f"{r.subtask}: {s.description or s.object_ref}"
    return f"{r.subtask}: {r.what}"


def failure_section(data: RunData) -> str:
    gen = data.generated
    if not gen:
        return ""
    rows = failures(gen)
    if not rows:
        return "<section><h2>Failures per subtask and cause</h2><p>No failed attempts.</p></section>"
    spec = _task(data)
    attempts = {f.name: int(f.stats.get("attempts", 0)) or 1 for f in gen}
    tab = _table(["file", "subtask", "cause", "attempts", "share"],
                 [[r.stage, _subtask_name(spec, r), r.cause, r.count, _pct(r.count / attempts[r.stage])] for r in rows],
                 {3, 4})
    return f"<section><h2>Failures per subtask and cause</h2>{tab}{failure_figure(rows)}</section>"


def paths_section(data: RunData) -> str:
    a, b = paths_3d(data.files), paths_top(data.files)
    if not a:
        return ""
    n = ", ".join(f"{len(f.samples)} {f.name}" for f in data.files if f.samples)
    return (f"<section><h2>End-effector paths: source vs generated</h2><div class='row'>{a}{b}</div>"
            f"<p class='note'>The first demos of each file ({esc(n)}); dots mark where a path starts, crosses (top "
            "view) where each demo's objects stood at its first step.</p></section>")


def _timeline_rows(data: RunData, program: ConstraintProgram | None) -> list[TimelineRow]:
    rows = []
    for f in data.files:
        for t in f.samples[:TIMELINE_DEMOS]:
            st = active_stages(t, program) if program is not None and f.name == "stage1" else None
            rows.append(TimelineRow(f"{f.name} {t.name}", t, st))
    return rows


def labels_section(data: RunData, program: ConstraintProgram | None) -> str:
    rows = _timeline_rows(data, program)
    if not rows:
        return ""
    used = sorted({s for r in rows if r.stages for s in r.stages if s is not None})
    paths = {s.index: len(s.paths) for s in program.stages} if program is not None else {}
    stages = {s: f"stage {s} ({paths.get(s, 0)} path constraint{'' if paths.get(s, 0) == 1 else 's'})" for s in used}
    return (f"<section><h2>D/R labels on a timeline</h2>{timeline(rows, stages)}<p class='note'>D: expert-dependent "
            "steps, the source's poses transformed to the new scene; R: replannable steps (stage 1 replans them under "
            "the program's path constraints, stage 2 transforms them). Triangles: subtask signals firing. The "
            "coloured strip under stage-1 rows: the program stage whose path constraints the planner used (inferred "
            "from the gripper).</p></section>")


def keypoint_section(data: RunData) -> str:
    if data.keypoint_png is None and not data.keypoints:
        return ""
    img = (f"<img class='kp' alt='keypoints' src='{data_uri('image/png', data.keypoint_png)}'>"
           if data.keypoint_png else "")
    rows = [[k.get("index"), k.get("object", ""), k.get("body", ""),
             " ".join(f"{v:.3f}" for v in k.get("world", []))] for k in data.keypoints]
    tab = _table(["#", "object", "body", "world (m)"], rows, {0}) if rows else ""
    named = [[k.get("index"), k.get("name", ""), k.get("object", ""), " ".join(f"{v:.3f}" for v in k.get("world", []))]
             for k in data.bundled_keypoints]
    if named:
        tab += ("<p class='note'>Named keypoints of the task family, placed in this scene: the indices the bundled "
                "(offline) program uses.</p>" + _table(["#", "name", "object", "world (m)"], named, {0}))
    return f"<section><h2>Keypoints</h2><div class='row'>{img}<div>{tab}</div></div></section>"


def function_lines(text: str, first: int) -> set[int]:
    """Line numbers of the top-level function starting at line ``first`` (1-based), up to its last indented line."""
    lines = text.splitlines()
    last = first
    for i in range(first, len(lines)):
        if lines[i].strip() and not lines[i][0].isspace():
            break
        if lines[i].strip():
            last = i + 1
    return set(range(first, last + 1))


def _code(text: str, lines_on: set[int]) -> str:
    out = []
    for i, ln in enumerate(text.splitlines(), 1):
        cls = " class='on'" if i in lines_on else ""
        out.append(f"<span{cls}><span class='ln'>{i}</span>{esc(ln)}</span>")
    return (f"<details open><summary>program source ({len(out)} lines)</summary><pre>" + "\n".join(out)
            + "</pre></details>")


def _constraint_table(rows: list[ConstraintRow]) -> str:
    def used(r: ConstraintRow) -> str:
        runs = f"{r.runs} R run{'' if r.runs == 1 else 's'}"
        if r.kind == "path":
            return f"{r.steps} steps in {runs}" if r.runs else "never (no R run in its stage)"
        return f"its stage: {runs}" if r.runs else "–"

    body = [[r.stage, r.kind, r.name, r.doc, r.line, used(r)] for r in rows]
    return _table(["stage", "kind", "function", "what it asks", "line", "active in stage 1"], body, {0, 4})


def program_section(data: RunData, program: ConstraintProgram | None, error: str) -> str:
    if data.program_text is None:
        return ""
    note = f"<p class='note'>The program did not load here: {esc(error)}</p>" if error else ""
    table, on = "", set()
    if program is not None:
        s1 = data.file("stage1")
        rows = constraint_rows(program, s1.samples if s1 else [])
        table = _constraint_table(rows)
        on = {n for r in rows if r.kind == "path" and r.steps for n in function_lines(data.program_text, r.line)}
        n = len(s1.samples) if s1 else 0
        note += (f"<p class='note'>Counted over {n} stage-1 demo{'' if n == 1 else 's'} (the file's first). The planner optimises the path "
                 "constraints of one stage per R run; sub-goal constraints pick the stage of a free-hand run. "
                 "Highlighted in the code: the path constraints that applied.</p>")
    return (f"<section><h2>Constraint program</h2><div class='sub'>origin {esc(data.program_origin or '?')}</div>"
            f"{table}{note}{_code(data.program_text, on)}</section>")


PLANNER_KEYS = ("solver", "max_iter", "max_starts", "w_path", "w_collision", "w_length", "w_ik", "sdf_backend")


def planner_section(data: RunData) -> str:
    gen = [f for f in data.generated if f.stats]
    if not gen:
        return ""
    rows = []
    for f in gen:
        calls, fails, secs = (int(f.stats.get("planner_calls", 0)), int(f.stats.get("planner_failures", 0)),
                              float(f.stats.get("planner_seconds", 0.0)))
        rows.append([f.name, calls, fails, _pct(fails / calls) if calls else "–", f"{secs:.2f}",
                     f"{1000 * secs / calls:.0f}" if calls else "–",
                     _pct(secs / float(f.stats["seconds"])) if f.stats.get("seconds") else "–"])
    tab = _table(["file", "planner calls", "failed (fell back)", "failure rate", "seconds", "ms / call",
                  "share of run time"], rows, {1, 2, 3, 4, 5, 6})
    cfg = data.summary.get("config", {}).get("planner", {})
    conf = ", ".join(f"{k} {cfg[k]}" for k in PLANNER_KEYS if k in cfg)
    why = [[f.name, reason, int(n)] for f in gen
           for reason, n in sorted(f.stats.get("planner_failure_reasons", {}).items(), key=lambda kv: -kv[1])]
    why_tab = _table(["file", "why a plan failed (quarantined programs included)", "count"], why, {2}) if why else ""
    return (f"<section><h2>Planner statistics</h2>{tab}{why_tab}<p class='note'>One call per replanned R run; a "
            f"failed plan falls back to the transformed source poses of that run. {esc(conf)}</p></section>")


def video_section(clips: list[Clip], note: str) -> str:
    if not clips and not note:
        return ""
    figs = "".join(f"<figure><video src='{data_uri('video/mp4', c.mp4)}' autoplay loop muted playsinline>"
                   f"</video><figcaption>{esc(c.label)} ({c.steps} steps, {c.speedup:.0f}× speed)</figcaption>"
                   "</figure>"
                   for c in clips)
    extra = f"<p class='note'>{esc(note)}</p>" if note else ""
    return f"<section><h2>Sample demos</h2><div class='grid'>{figs}</div>{extra}</section>"


def files_section(data: RunData) -> str:
    rows = [[f.path.name, f.task, f.total, f"{f.path.stat().st_size / 1e6:.1f} MB"] for f in data.files]
    return f"<section><h2>Files</h2>{_table(['file', 'task', 'demos', 'size'], rows, {2, 3})}</section>"


def build_page(data: RunData, extra: PageInputs) -> str:
    """The whole report as one HTML string."""
    parts = [header(data), cards(data), success_section(data.generated), failure_section(data),
             paths_section(data), labels_section(data, extra.program), keypoint_section(data),
             program_section(data, extra.program, extra.program_error), planner_section(data),
             video_section(extra.clips, extra.video_note), files_section(data)]
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
            f"content='width=device-width, initial-scale=1'><title>hybridgen report: {esc(data.task)}</title><link rel='icon' href='data:,'>"
            f"<style>{CSS}</style></head><body><main>{''.join(parts)}</main></body></html>\n")
