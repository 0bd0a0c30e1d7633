"""The HTML report opens in a real browser (headless Chromium): no console error, no network, a drawn 3D view.

Chromium is Debian's package (``apt-get install chromium``, done by .ci/run);
it is driven with Playwright's Python client against that binary (no
``playwright install``).  The test is skipped only when the binary is absent.
"""

from __future__ import annotations

import json
import re
import shutil
import struct
import subprocess
import tempfile
import tomllib
from importlib.resources import files
from pathlib import Path

import pytest

from cgaplan.planner.plan import solve
from cgaplan.outputs.report import CANVAS_PX, viewer_js, write_run_report
from cgaplan.scenario import load_scenario

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary (Debian package 'chromium')")

# counts canvas pixels that differ from the view's background (#fafafa)
CANVAS_PIXELS_JS = """() => Array.from(document.querySelectorAll('.view')).map(v => {
  const c = v.querySelector('canvas');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (Math.abs(d[i] - 250) > 8 || Math.abs(d[i + 1] - 250) > 8 || Math.abs(d[i + 2] - 250) > 8) n++;
  }
  return {view: v.dataset.view, frames: Number(v.dataset.frames), drawn: n, total: c.width * c.height};
})"""


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


def check_in_browser(page_path: Path, screenshot: Path, n_views: int) -> dict:
    """Open the page, fail on console errors or requests off the file, check canvases and screenshot."""
    from playwright.sync_api import sync_playwright

    problems: list[str] = []
    requests: list[str] = []
    with sync_playwright() as pw, tempfile.TemporaryDirectory(prefix="cgaplan-chromium-") as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=FLAGS[1:],
            viewport={"width": 1400, "height": 1000}, timeout=60_000)  # generous: CI machines are shared
        try:
            page = ctx.new_page()
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}")
                    if m.type in ("error", "warning") else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url[:80]}"))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(page_path.resolve().as_uri(), wait_until="load", timeout=60_000)
            page.wait_for_function(
                f"Array.from(document.querySelectorAll('.view')).filter(v => Number(v.dataset.frames) > 2)"
                f".length >= {n_views}", timeout=30_000)
            views = page.evaluate(CANVAS_PIXELS_JS)
            images = page.evaluate("() => Array.from(document.images).map(i => [i.complete, i.naturalWidth])")
            # drag on the first view: the rotation must redraw without error
            box = page.locator(".view canvas").first.bounding_box()
            page.mouse.move(box["x"] + 200, box["y"] + 200)
            page.mouse.down()
            page.mouse.move(box["x"] + 320, box["y"] + 150, steps=5)
            page.mouse.up()
            page.wait_for_timeout(200)
            page.screenshot(path=str(screenshot), full_page=False)
        finally:
            ctx.close()
    assert not problems, problems
    off_file = [u for u in requests if not u.startswith(("file:", "data:"))]
    assert not off_file, f"the page reached for the network: {off_file[:3]}"
    assert len(views) == n_views
    for v in views:
        assert v["frames"] > 2, v
        # the arm, the spheres, the paths and the grid: far more than a blank canvas
        assert v["drawn"] > 0.01 * v["total"], v
    assert images and all(ok and w > 0 for ok, w in images), "an inline figure did not decode"
    shot = screenshot.read_bytes()
    w, h = png_size(shot)
    assert (w, h) == (1400, 1000)
    assert len(shot) > 20_000, "the screenshot looks blank"
    return {"views": views, "images": len(images)}


def self_contained(text: str) -> None:
    # no resource from anywhere: every src/href is a data URI or an in-page anchor
    for m in re.finditer(r'(?:src|href)="([^"]*)"', text):
        assert m.group(1).startswith(("data:", "#")), m.group(1)[:60]
    assert "<link" not in text
    assert "@import" not in text


@needs_chromium
def test_run_report_opens_in_chromium(tmp_path):
    sc, base = load_scenario("puma-path2")
    problem = sc.compile(base)
    result = solve(problem, sc.config("default", max_generations=60, population=100), seed=1)
    page = tmp_path / "report.html"
    write_run_report(problem, result, page)
    text = page.read_text(encoding="utf-8")
    self_contained(text)
    assert 'id="cgaplan-data"' in text and "<canvas" in text
    out = check_in_browser(page, tmp_path / "screenshot.png", n_views=1)
    assert out["images"] >= 7  # solutions + the six run figures


def test_report_is_one_self_contained_file(tmp_path):
    sc, base = load_scenario("2r-path1")
    problem = sc.compile(base)
    result = solve(problem, sc.config("default", max_generations=20, population=60), seed=0)
    page = tmp_path / "sub" / "r.html"
    write_run_report(problem, result, page)
    text = page.read_text(encoding="utf-8")
    self_contained(text)
    assert text.count("data:image/png;base64,") >= 7
    assert f'width="{CANVAS_PX[0]}"' in text
    # the embedded data closes no script early
    data = text.split('id="cgaplan-data">', 1)[1].split("</script>", 1)[0]
    assert "<" not in data
    assert f"<script>{viewer_js()}</script>" in text  # the package's viewer, inline
    assert [p.name for p in page.parent.iterdir()] == ["r.html"]  # no temporary file left behind


def test_viewer_script_is_package_data():
    js = files("cgaplan.outputs").joinpath("viewer.js").read_text(encoding="utf-8")
    assert js == viewer_js() and "function Viewer(root, v)" in js
    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text(encoding="utf-8"))
    assert "outputs/viewer.js" in pyproject["tool"]["setuptools"]["package-data"]["cgaplan"]


@pytest.mark.skipif(shutil.which("node") is None, reason="no node binary to run the script")
def test_viewer_draws_the_pages_data_under_node(tmp_path):
    # without a browser: the page's own script and data, a stand-in DOM, a canvas that counts calls
    sc, base = load_scenario("puma-path2")
    problem = sc.compile(base)
    result = solve(problem, sc.config("default", max_generations=10, population=40, early_stop=False), seed=0)
    page = tmp_path / "r.html"
    write_run_report(problem, result, page)
    text = page.read_text(encoding="utf-8")
    data = text.split('id="cgaplan-data">', 1)[1].split("</script>", 1)[0]
    (tmp_path / "data.json").write_text(data, encoding="utf-8")
    (tmp_path / "viewer.js").write_text(text.split("<script>", 1)[1].split("</script>", 1)[0], encoding="utf-8")
    harness = Path(__file__).with_name("viewer_under_node.js")
    proc = subprocess.run(["node", str(harness), str(tmp_path / "viewer.js"), str(tmp_path / "data.json"), "run"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    drawn = json.loads(proc.stdout)["run"]
    assert drawn["frames"] == 1  # the first frame; the animation waits for requestAnimationFrame
    view = json.loads(data)["views"]["run"]
    n_links = len(view["links"])
    assert len(view["clearance"]) == len(view["chain"]) and view["safety_m"] == problem.safety_distance
    # one arc per sphere, two joint dots per link and the tool's dot; a stroke per link, path and grid line
    assert drawn["calls"]["arc"] == len(problem.obstacle_radii) + 2 * n_links + 1
    assert drawn["calls"]["stroke"] > n_links and drawn["calls"]["fillText"] >= 3
