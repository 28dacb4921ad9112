"""The pages in a real browser: Debian's Chromium, headless, driven by Playwright (no browser download).

A 3-question session completed by clicking and by the keys A and B; both maps and the result page render
(Leaflet draws the regions and tours as SVG paths); user text is shown as text, never run.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from app.local_server import Server
from tests.conftest import require_tool

from .conftest import DEMO_REGIONS, small_upload

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SHOTS = Path(os.environ.get("TOURPREF_SCREENSHOTS", "")) if os.environ.get("TOURPREF_SCREENSHOTS") else None


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    require_tool(CHROMIUM.is_file(), f"Debian's chromium is not installed at {CHROMIUM}")

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    problems: list[str] = []
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    pg.on("console", lambda m: problems.append(f"console: {m.text}") if m.type == "error" else None)
    pg.on("dialog", lambda d: (problems.append(f"dialog: {d.message}"), d.dismiss()))
    # Nothing may come from outside the app (no CDN): every request must go to the test server.
    pg.problems = problems
    yield pg
    ctx.close()


def shot(page, name: str) -> None:
    if SHOTS is not None:
        SHOTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)


def assert_maps_rendered(page, n: int) -> None:
    maps = page.locator(".folium-map.leaflet-container")
    assert maps.count() == n
    for i in range(n):
        m = maps.nth(i)
        assert m.bounding_box()["height"] > 300
        # regions, tours and markers are SVG paths in Leaflet's overlay pane
        assert m.locator(".leaflet-overlay-pane path").count() > 5


def test_three_question_session_by_clicks_and_keys(server: Server, page) -> None:
    outside: list[str] = []
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith((server.url, "data:")) else None)
    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=demo]")
    page.fill("input[name=questions]", "3")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    assert page.inner_text("[data-testid=progress]") == "Question 1 of 3"
    assert_maps_rendered(page, 2)
    shot(page, "question-1")

    page.click("[data-testid=choose-A]")
    page.wait_for_selector("text=Question 2 of 3")
    assert_maps_rendered(page, 2)
    # Undo brings question 1 back, then key B answers it.
    page.click("[data-testid=undo]")
    page.wait_for_selector("text=Question 1 of 3")
    page.keyboard.press("b")
    page.wait_for_selector("text=Question 2 of 3")
    page.keyboard.press("a")
    page.wait_for_selector("text=Question 3 of 3")
    # The busy indicator shows as soon as an answer is sent (recorded in sessionStorage, which survives the
    # navigation that follows however fast the server is).
    page.evaluate("""() => { const b = document.getElementById('busy');
        new MutationObserver(() => { if (!b.hidden && getComputedStyle(b).display !== 'none')
            sessionStorage.setItem('busySeen', '1'); }).observe(b, {attributes: true}); }""")
    page.keyboard.press("B")
    page.wait_for_selector("[data-testid=result-title]")
    assert page.evaluate("sessionStorage.getItem('busySeen')") == "1"
    assert page.inner_text("[data-testid=result-title]") == "What you value"
    assert_maps_rendered(page, 1)
    bars = page.locator("[data-testid=importance-chart] li")
    assert bars.count() == DEMO_REGIONS
    assert page.locator("[data-testid=dl-tours-gpx]").is_visible()
    shot(page, "result")
    # The session URL resumes: back at /s/<id> a finished session shows its result.
    page.goto(page.url.rsplit("/result", 1)[0])
    page.wait_for_selector("[data-testid=result-title]")
    assert outside == [] and page.problems == []


def test_gbr_attribution_is_shown(server: Server, page) -> None:
    from core.io import geojson as G

    if not G.GBR_17.is_file():
        pytest.skip(f"shared GBR data not found at {G.GBR_17}")
    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", "2")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    assert page.inner_text("[data-testid=attribution]") == G.GBR_ATTRIBUTION
    assert_maps_rendered(page, 2)
    shot(page, "question-gbr")
    assert page.problems == []


def test_hostile_region_names_render_as_text(server: Server, page, tmp_path: Path) -> None:
    name = "<img src=x onerror=alert(1)><script>alert(2)</script>${alert(3)}"
    f = tmp_path / "regions.geojson"
    data = small_upload(name=name)
    data.pop("depot")
    f.write_text(json.dumps(data))
    page.goto(server.url + "/")
    page.set_input_files("#upload-file", str(f))
    # Placing the depot by clicking the preview map fills the two fields.
    page.wait_for_selector("#upload-map.leaflet-container")
    page.click("#upload-map", position={"x": 300, "y": 160})
    assert page.input_value("#depot-lon") != "" and page.input_value("#depot-lat") != ""
    page.fill("#depot-lon", "146.0")
    page.fill("#depot-lat", "-18.0")
    page.fill("#upload-form input[name=name]", name)
    page.click("[data-testid=upload]")
    page.wait_for_url("**/?scenario=*")
    assert name in page.inner_text("#start-form")  # the name shown literally
    page.fill("input[name=questions]", "1")
    page.fill("input[name=robots]", "1")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    assert f"{name} 0" in page.inner_text("table.visits")
    # Point at the first region of map A (the first path Leaflet draws: the regions layer comes first). The
    # event goes to that path itself, whatever tour or point is drawn above its middle.
    first_map = page.locator(".folium-map").first
    first_map.locator(".leaflet-overlay-pane path").first.dispatch_event("mouseover")
    tooltip = first_map.locator(".leaflet-tooltip")
    tooltip.wait_for(state="visible")
    # folium's tooltip shows the region's name as text: the markup in it is characters, not elements.
    assert tooltip.inner_text().strip() == f"{name} 0"
    assert tooltip.locator("img, script").count() == 0
    page.keyboard.press("a")
    page.wait_for_selector("[data-testid=result-title]")
    assert page.problems == []  # no alert dialog, no script error


def test_openapi_page_renders_offline(server: Server, page) -> None:
    outside: list[str] = []
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith((server.url, "data:")) else None)
    page.goto(server.url + "/docs")
    page.wait_for_selector(".swagger-ui .info .title")
    assert "TourPref" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path[data-path='/api/v1/sessions/{session_id}/answers']")
    assert outside == [] and page.problems == []


def test_key_s_answers_about_the_same(server: Server, page) -> None:
    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=demo]")
    page.fill("input[name=questions]", "2")
    page.click("[data-testid=start]")
    page.wait_for_selector("text=Question 1 of 2")
    assert page.locator("[data-testid=choose-same]").is_visible()
    page.keyboard.press("s")
    page.wait_for_selector("text=Question 2 of 2")
    page.click("[data-testid=choose-same]")
    page.wait_for_selector("[data-testid=result-title]")
    assert page.locator("text=about the same (kept the current plan)").count() == 2
    assert page.problems == []
