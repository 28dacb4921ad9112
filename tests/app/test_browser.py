"""The pages in a real browser: Debian's Chromium, headless, driven by Playwright (no browser download).

A 3-question session completed by clicking and by the keys A and B; both maps and the result page render
(Leaflet draws the regions and tours as SVG paths); user text is shown as text, never run.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tools.local_server import Server

from .conftest import DEMO_REGIONS, small_upload


def assert_maps_rendered(page, n: int) -> None:
    # Leaflet marks a map's container and draws its paths when the page's map script has run, which can be
    # after the page's text is there: wait for both (30 s, for a loaded machine) instead of counting at once.
    from playwright.sync_api import expect  # imported with the browser (the page fixture skips without it)

    maps = page.locator(".folium-map.leaflet-container")
    expect(maps).to_have_count(n, timeout=30_000)
    for i in range(n):
        m = maps.nth(i)
        # regions, tours and markers are SVG paths in Leaflet's overlay pane: more than 5 of them
        expect(m.locator(".leaflet-overlay-pane path").nth(5)).to_be_attached(timeout=30_000)
        assert m.bounding_box()["height"] > 300


@pytest.mark.slow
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
    # The session URL resumes: back at /s/<id> a finished session shows its result.
    page.goto(page.url.rsplit("/result", 1)[0])
    page.wait_for_selector("[data-testid=result-title]")
    assert outside == [] and page.problems == []


@pytest.mark.slow
def test_gbr_attribution_is_shown(server: Server, page) -> None:
    from core.io import geojson as G

    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", "2")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    assert page.inner_text("[data-testid=attribution]") == G.GBR_ATTRIBUTION
    assert_maps_rendered(page, 2)
    assert page.problems == []


@pytest.mark.slow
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
    page.select_option("#upload-form select[name=travel]", "air")  # the regions lie partly on land near Ingham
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
    tooltip = first_map.locator(".leaflet-tooltip:not(.region-name)")  # the hover tooltip, not a name label
    tooltip.wait_for(state="visible")
    # folium's tooltip shows the region's name as text: the markup in it is characters, not elements.
    assert tooltip.inner_text().strip().removesuffix(" (the plans differ here)") == f"{name} 0"
    assert tooltip.locator("img, script").count() == 0
    page.keyboard.press("a")
    page.wait_for_selector("[data-testid=result-title]")
    assert page.problems == []  # no alert dialog, no script error


@pytest.mark.slow
def test_openapi_page_renders_offline(server: Server, page) -> None:
    outside: list[str] = []
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith((server.url, "data:")) else None)
    page.goto(server.url + "/docs")
    page.wait_for_selector(".swagger-ui .info .title")
    assert "TourPref" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path[data-path='/api/v1/sessions/{session_id}/answers']")
    assert outside == [] and page.problems == []


def start_gbr(page, url: str, questions: str = "2") -> None:
    page.goto(url + "/")
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", questions)
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")


#: Per map of the page: whether its land layer is drawn and lies within what the map shows, and its centre.
MAP_STATE = """() => [...document.querySelectorAll('.folium-map')].map(div => {
    const map = window[div.id];
    let land = null;
    map.eachLayer(l => { if (l.options && l.options.pane === 'land' && l.getBounds) land = l; });
    return {
        land: land !== null && div.querySelectorAll('.leaflet-land-pane path').length > 0,
        landInView: land !== null && map.getBounds().intersects(land.getBounds()),
        landCovers: land !== null && land.getBounds().contains(map.getBounds().getCenter()),
        centre: [map.getCenter().lat, map.getCenter().lng],
        zoom: map.getZoom(),
        pixel: (map.getBounds().getEast() - map.getBounds().getWest()) / div.clientWidth,
    };
})"""


@pytest.mark.slow
def test_land_is_drawn_under_both_maps_and_the_maps_move_together(server: Server, page) -> None:
    start_gbr(page, server.url)
    page.wait_for_function("() => document.querySelectorAll('.leaflet-land-pane path').length >= 2")
    state = page.evaluate(MAP_STATE)
    assert len(state) == 2 and all(m["land"] and m["landInView"] and m["landCovers"] for m in state)
    assert state[0]["centre"] == state[1]["centre"] and state[0]["zoom"] == state[1]["zoom"]  # one frame
    assert "GSHHG" in page.inner_text(".folium-map .leaflet-control-attribution")
    # Drag map A: map B follows; zoom map B with its button: map A follows.
    box = page.locator(".folium-map").first.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] / 2 - 120, box["y"] + box["height"] / 2 + 60, steps=8)
    page.mouse.up()
    moved = page.evaluate(MAP_STATE)
    assert moved[0]["centre"] != state[0]["centre"]
    # The same place, to within a pixel (Leaflet rounds positions to whole pixels).
    assert moved[1]["centre"] == pytest.approx(moved[0]["centre"], abs=1.5 * moved[0]["pixel"])
    page.locator(".folium-map").nth(1).locator(".leaflet-control-zoom-in").click()
    page.wait_for_function(
        "(z) => window[document.querySelector('.folium-map').id].getZoom() > z", arg=state[0]["zoom"]
    )
    zoomed = page.evaluate(MAP_STATE)
    assert zoomed[0]["zoom"] == zoomed[1]["zoom"] > state[0]["zoom"]
    assert page.problems == []


@pytest.mark.slow
def test_regions_where_the_plans_differ_are_highlighted_and_named(server: Server, page) -> None:
    start_gbr(page, server.url)
    differing = page.locator("table.visits tr.differs td:first-child .region-name").all_inner_texts()
    sentence = page.inner_text("[data-testid=differences]")
    names = page.locator("table.visits tbody td:first-child .region-name").all_inner_texts()
    if differing:
        assert sentence.startswith("Compared with plan A, plan B ")
        named = [n for n in names if n in sentence]
        assert named and set(named) <= set(differing)  # it names only regions whose visits differ
    else:
        assert sentence.startswith("Both plans visit every region the same number of times")
    # Each map outlines exactly those regions in dashes, and marks each with a dashed dot named beside it
    # (Leaflet writes the style onto the SVG path).
    for i in range(2):
        m = page.locator(".folium-map").nth(i)
        assert m.locator(".leaflet-overlay-pane path[stroke-dasharray='6 4']").count() == 2 * len(differing)
        assert sorted(m.locator(".leaflet-tooltip.region-name").all_inner_texts()) == sorted(differing)
    assert page.problems == []


@pytest.mark.slow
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
    from playwright.sync_api import expect

    # waited for, not counted at once: the answers list can be parsed after the title shows
    answers = page.locator("[data-testid=answers] li", has_text="about the same")
    expect(answers).to_have_count(2, timeout=30_000)
    assert page.problems == []
