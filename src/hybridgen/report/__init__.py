"""``report.html`` beside a run's datasets: what was generated, how often it failed and why, and what it looks like.

It sits above generation (it reads what a run wrote; generation never imports it), so the CLI
writes it after ``run_pipeline`` returns, and ``hybridgen report DIR`` rebuilds it.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError
from .page import PageInputs, build_page
from .program import parse_stored
from .rundata import RunData, load_run
from .video import render_clips

REPORT_NAME = "report.html"


def write_report(run_dir: str | os.PathLike, videos: int = 4, size: int = 128) -> Path:
    """Write (or rewrite) ``run_dir/report.html``; ``videos`` 0 leaves the sample videos out."""
    if videos < 0 or size < 16:
        raise ConfigError(f"report: videos={videos}, size={size}: expected videos >= 0 and size >= 16 pixels")
    data = load_run(run_dir, with_states=2 if videos else 0)
    clips, note = render_clips(data, videos, size) if videos else ([], "")
    program, error = parse_stored(data.run_dir / "source.hdf5") if data.program_text is not None else (None, "")
    html = build_page(data, PageInputs(clips, note, program, error))
    out = data.run_dir / REPORT_NAME
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(html, encoding="utf-8")
    os.replace(tmp, out)
    return out


__all__ = ["REPORT_NAME", "RunData", "load_run", "write_report"]
