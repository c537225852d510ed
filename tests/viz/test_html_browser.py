"""The HTML pages in a real headless browser: Debian's Chromium driven by Playwright.

No browser is downloaded: Playwright launches the system ``chromium`` (``.ci/run`` installs the
Debian package when it is missing), in a context that is offline and aborts every request that
is not a ``file:`` URL, so a page that needed the network would fail. For a single-flight
report, a comparison of two tables and a campaign index: no console or page error, every plot
container holds Plotly's drawn graph with data, a hover on the status timeline shows a frame
number, zooming one time panel zooms the status timeline too, a legend click hides an
estimator, and the screenshot is not blank (many distinct pixel values). The campaign index's
run link opens that run's page (a report with ``--source``: its thumbnails decoded, with
``naturalWidth`` > 0) from the index, by its relative path. Screenshots go to
``$VISLOG_ARTIFACTS`` (kept by CI) or else the test's temporary folder. With ``CI`` set, a
missing chromium or Playwright is a failure, not a skip.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _cli import CliRunner, app_with
from _report_pages import FAILED, write_case, write_video_and_tracks

from vislog.cli.report import register

CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
#: Software WebGL (SwiftShader) for the 3-D view; no sandbox as root in containers.
ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
#: A busy 2-core runner parses the 4.8 MB of plotly.js slowly.
LOAD_TIMEOUT_MS = 240_000

_DRAWN = """() => Array.from(document.querySelectorAll('.plotly-graph-div')).map(d => ({
  id: d.id,
  traces: (d._fullData || []).length,
  points: (d._fullData || []).reduce((n, t) => n + (t.x ? t.x.length : 0), 0),
  svg: d.querySelectorAll('.main-svg').length,
  drawn: d.querySelectorAll('.scatterlayer .trace, .gl-container canvas').length,
}))"""

#: Viewport coordinates of the middle point of the status timeline's first trace.
_STATUS_POINT = """() => {
  const wrap = document.querySelector('[data-status-subplot]');
  const gd = wrap.querySelector('.plotly-graph-div');
  const n = wrap.dataset.statusSubplot.match(/^x(\\d*)y/)[1];
  const xa = gd._fullLayout['xaxis' + n], ya = gd._fullLayout['yaxis' + n];
  const tr = gd._fullData.find(t => t.xaxis === 'x' + n && t.name.startsWith('status'));
  const k = Math.floor(tr.x.length / 2);
  let box = gd.getBoundingClientRect();
  window.scrollBy(0, box.top + ya._offset + ya.d2p(tr.y[k]) - window.innerHeight / 2);
  box = gd.getBoundingClientRect();
  return [box.left + xa._offset + xa.d2p(tr.x[k]), box.top + ya._offset + ya.d2p(tr.y[k])];
}"""


def _unavailable(why: str) -> None:
    if CI:
        pytest.fail(f"{why}: CI needs it for the browser tests (.ci/run installs chromium)")
    pytest.skip(why)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """One Chromium for every browser test."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed")
    if not Path(CHROMIUM).is_file():
        _unavailable(f"no chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    where = os.environ.get("VISLOG_ARTIFACTS")
    path = Path(where) if where else tmp_path_factory.mktemp("artifacts")
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def pages(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A single-flight page (smoothed-like: 1σ bands), a comparison page, a page with the
    thumbnails of a video's frames, and a campaign index whose first run links to its page
    (``pages/r0/index.html``, a copy of the page with thumbnails)."""
    from vislog.cli.runs_html import write_campaign_index

    d = tmp_path_factory.mktemp("pages")
    truth, a = write_case(d, name="a", seed=1)
    _, b = write_case(d, name="b", seed=2)
    video, tracks = write_video_and_tracks(d)
    runner, app = CliRunner(), app_with(register)
    for args in ([a, "-t", truth, "-o", d / "one", "--html-only"],
                 [a, b, "-t", truth, "-o", d / "two", "--no-plots"],
                 [a, "-t", truth, "-o", d / "vid", "--html-only", "--source", video,
                  "--tracks", tracks]):  # fmt: skip
        res = runner.invoke(app, ["report", *map(str, args)])
        assert res.exit_code == 0, res.stderr
    summaries, rows = [], []
    for c, (label, ok) in enumerate((("noise_px=1", 5), ("noise_px=4", 2))):
        summaries.append({"condition": label, "runs": 6, "successes": ok, "ci_low": 0.1 * ok / 2,
                          "ci_high": min(1.0, 0.2 + ok / 6)})  # fmt: skip
        for seed in range(6):
            rows.append({"condition": c, "seed": seed, "noise_px": [1.0, 4.0][c],
                         "success": seed < ok, "position_x_m": 0.05 * seed - 0.1 * c,
                         "position_y_m": 0.03 * seed * (-1) ** seed, "reason": ""})  # fmt: skip
    (d / "camp" / "pages" / "r0").mkdir(parents=True)
    shutil.copy(d / "vid" / "index.html", d / "camp" / "pages" / "r0" / "index.html")
    links = ["pages/r0/index.html"] + [None] * (len(rows) - 1)
    write_campaign_index(d / "camp", summaries, rows, ["seed", "noise_px", "success",
                         "position_x_m", "position_y_m", "reason"], radius_m=0.2,
                         links=links)  # fmt: skip
    return {"one": d / "one" / "index.html", "two": d / "two" / "index.html",
            "campaign": d / "camp" / "index.html"}  # fmt: skip


_PLOTS_READY = (
    "() => typeof Plotly !== 'undefined' && Array.from("
    "document.querySelectorAll('.plotly-graph-div')).every(d => d._fullLayout)"
)


def _open(browser: Any, path: Path) -> tuple[Any, list[str], list[str]]:
    """The page loaded offline and drawn; its console/page errors and refused requests."""
    ctx = browser.new_context(offline=True, viewport={"width": 1400, "height": 900})
    refused: list[str] = []
    ctx.route(re.compile(r"^(?!file:)"), lambda r: (refused.append(r.request.url), r.abort()))
    page = ctx.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri(), wait_until="domcontentloaded", timeout=LOAD_TIMEOUT_MS)
    page.wait_for_function(_PLOTS_READY, timeout=LOAD_TIMEOUT_MS)
    return page, errors, refused


def _check_drawn(page: Any, expected: set[str]) -> None:
    figs = page.evaluate(_DRAWN)
    assert {f["id"] for f in figs} == expected
    for f in figs:
        assert f["traces"] > 0 and f["points"] > 0 and f["svg"] > 0 and f["drawn"] > 0, f


def _screenshot_not_blank(page: Any, path: Path) -> None:
    from PIL import Image

    page.screenshot(path=str(path), full_page=True)
    with Image.open(path) as im:
        colors = im.convert("RGB").getcolors(maxcolors=1 << 24)
    assert colors is not None and len(colors) > 500, f"{path}: {len(colors or [])} colours"


def _hover_status(page: Any) -> str:
    x, y = page.evaluate(_STATUS_POINT)  # scrolled to the middle of the viewport
    page.mouse.move(x - 30, y - 30)
    page.mouse.move(x, y)
    page.wait_for_selector(".hoverlayer .hovertext", timeout=10_000)
    return str(page.locator(".hoverlayer .hovertext").first.text_content())


def _check_thumbnails(page: Any, artifacts: Path) -> None:
    """The page of a report with --source: every thumbnail is an image the browser decoded
    (natural size 160x120, the video's), the failed frames among them."""
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('figure.thumb img')).every(i => i.complete)",
        timeout=60_000,
    )
    imgs = page.evaluate("""() => Array.from(document.querySelectorAll('figure.thumb img'))
      .map(i => [Number(i.dataset.frame), i.naturalWidth, i.naturalHeight])""")
    assert len(imgs) == len(FAILED) + 8
    assert set(FAILED) <= {f for f, _, _ in imgs}
    assert all(w == 160 and h == 120 for _, w, h in imgs), imgs
    page.locator("div.thumbs").scroll_into_view_if_needed()
    page.locator("div.thumbs").screenshot(path=str(artifacts / "report_thumbnails.png"))


def test_single_flight_page(browser: Any, pages: dict[str, Path], artifacts: Path) -> None:
    page, errors, refused = _open(browser, pages["one"])
    try:
        assert errors == [] and refused == []
        _check_drawn(page, {"fig-trajectory", "fig-time", "fig-height"})
        text = _hover_status(page)
        assert re.search(r"frame \d+", text) and " s" in text and "ok" in text, text
        zoomed = page.evaluate("""() => {
          const wrap = document.querySelector('[data-status-subplot]');
          const gd = wrap.querySelector('.plotly-graph-div');
          const n = wrap.dataset.statusSubplot.match(/^x(\\d*)y/)[1];
          return Plotly.relayout(gd, {'xaxis.range': [1.0, 2.0]}).then(
            () => gd._fullLayout['xaxis' + n].range);
        }""")
        assert zoomed == [1.0, 2.0]  # one shared time axis
        _screenshot_not_blank(page, artifacts / "report_single.png")
        assert errors == []
    finally:
        page.context.close()


def test_comparison_page(browser: Any, pages: dict[str, Path], artifacts: Path) -> None:
    page, errors, refused = _open(browser, pages["two"])
    try:
        assert errors == [] and refused == []
        _check_drawn(page, {"fig-trajectory", "fig-time", "fig-height"})
        assert re.search(r"frame \d+", _hover_status(page))
        item = page.locator("#fig-time g.legend g.traces", has_text=re.compile(r"^b$")).first
        item.locator("rect.legendtoggle").click(force=True)  # the entry's click target
        hidden = """() => document.getElementById('fig-time').data
          .filter(t => t.legendgroup === 'b').every(t => t.visible === 'legendonly')"""
        page.wait_for_function(hidden, timeout=20_000)  # after Plotly's double-click delay
        shown = page.evaluate("""() => document.getElementById('fig-time').data
          .filter(t => t.legendgroup === 'a').map(t => t.visible)""")
        assert shown and all(v is None or v is True for v in shown), shown
        _screenshot_not_blank(page, artifacts / "report_comparison.png")
        assert errors == []
    finally:
        page.context.close()


def test_campaign_index(browser: Any, pages: dict[str, Path], artifacts: Path) -> None:
    page, errors, refused = _open(browser, pages["campaign"])
    try:
        assert errors == [] and refused == []
        _check_drawn(page, {"fig-success", "fig-touchdown"})
        first = "table.sortable tbody tr:first-child td:nth-child(2)"
        page.locator("table.sortable th", has_text="seed").first.click()
        page.locator("table.sortable th", has_text="seed").first.click()  # descending
        assert page.locator(first).text_content() == "5"
        _screenshot_not_blank(page, artifacts / "campaign_index.png")
        assert errors == []
        links = page.locator("table.sortable a", has_text="open")
        assert links.count() == 1
        with page.expect_navigation(wait_until="domcontentloaded", timeout=LOAD_TIMEOUT_MS):
            links.first.click()
        assert page.url == (pages["campaign"].parent / "pages" / "r0" / "index.html").as_uri()
        page.wait_for_function(_PLOTS_READY, timeout=LOAD_TIMEOUT_MS)
        _check_drawn(page, {"fig-trajectory", "fig-time", "fig-height"})
        _check_thumbnails(page, artifacts)
        _screenshot_not_blank(page, artifacts / "campaign_run_page.png")
        assert errors == [] and refused == []
    finally:
        page.context.close()
