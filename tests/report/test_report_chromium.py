"""A tiny real run writes report.html; headless Chromium loads it offline with no errors and every
image and video decoded; ``hybridgen report`` rebuilds it, also for a run that has not finished."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from hybridgen.cli import main

pytestmark = [pytest.mark.sim, pytest.mark.slow]

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

# Runs first in <head>: records uncaught errors, failed resources and console.error, then (after load,
# once every video has its first frame or failed) writes what it found into the DOM for --dump-dom.
CHECKER = """<script>
window.__errors = [];
window.addEventListener('error', e => __errors.push(('error: ' + (e.message || (e.target && (e.target.currentSrc
  || e.target.src || e.target.tagName)))).slice(0, 160)), true);
const __ce = console.error; console.error = (...a) => { __errors.push('console.error: ' + a.join(' ')); __ce(...a); };
window.addEventListener('load', () => {
  const vids = [...document.querySelectorAll('video')];
  const ready = v => new Promise(r => { if (v.readyState >= 2 || v.error) r(); else {
    v.addEventListener('loadeddata', r, {once: true}); v.addEventListener('error', r, {once: true}); } });
  Promise.all(vids.map(ready)).then(() => {
    const out = document.createElement('pre'); out.id = '__check';
    out.textContent = JSON.stringify({errors: __errors,
      images: [...document.images].map(i => i.complete && i.naturalWidth > 0),
      videos: vids.map(v => v.readyState >= 2 && v.videoWidth > 0 && !v.error),
      svgs: document.querySelectorAll('svg').length});
    document.body.appendChild(out);
  });
});
</script>"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    rc = main(["run", "--task", "square_d0", "--out", str(out), "--sources", "2", "--stage1", "1", "--num", "1",
               "--progress", "false"])
    assert rc == 0
    return out


def _chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess:
    cmd = [CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox", "--no-first-run", "--disable-extensions",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90)


def test_run_writes_a_self_contained_report(run_dir):
    page = (run_dir / "report.html").read_text()
    for heading in ("Success over attempts", "Failures per subtask and cause", "End-effector paths",
                    "D/R labels on a timeline", "Keypoints", "Constraint program", "Planner statistics",
                    "Sample demos"):
        assert heading in page, heading
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)|url\(\s*["']?https?:|@import""", page)
    assert page.count("data:video/mp4;base64,") == 4 and page.count("data:image/png;base64,") == 1
    assert (run_dir / "report.html").stat().st_size < 2_000_000


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium package (.ci/run installs it)")
def test_chromium_loads_the_report_with_every_image_and_video(run_dir, tmp_path):
    checked = tmp_path / "checked.html"
    checked.write_text((run_dir / "report.html").read_text().replace("<head>", "<head>" + CHECKER, 1))
    proc = _chromium(["--virtual-time-budget=15000", "--dump-dom", checked.as_uri()], tmp_path / "profile")
    m = re.search(r'<pre id="__check">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"the checker did not report (rc {proc.returncode}): {proc.stderr[-2000:]}"
    found = json.loads(html.unescape(m.group(1)))
    console = [ln for ln in proc.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    assert found["errors"] == [] and console == [], (found["errors"], console)
    assert found["images"] and all(found["images"]), found["images"]
    assert len(found["videos"]) == 4 and all(found["videos"]), found["videos"]
    assert found["svgs"] >= 5
    shot = tmp_path / "report.png"
    _chromium(["--hide-scrollbars", "--window-size=1000,4600", "--virtual-time-budget=3000",
               f"--screenshot={shot}", (run_dir / "report.html").as_uri()], tmp_path / "profile")
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_command_rebuilds_it_for_an_unfinished_run(run_dir, tmp_path, capsys):
    live = tmp_path / "live"
    shutil.copytree(run_dir, live)
    (live / "run.json").unlink()
    (live / "report.html").unlink()
    assert main(["report", str(live), "--videos", "0"]) == 0
    page = (live / "report.html").read_text()
    assert "run not finished" in page and "Success over attempts" in page and "<video" not in page
    assert str(live / "report.html") in capsys.readouterr().out
