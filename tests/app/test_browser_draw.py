"""Drawing a scenario and printing the plan in a real browser (Debian's Chromium through Playwright, as in
test_browser.py): two regions drawn by mouse, a robot with its own start and end beside one at the depot,
planned and shown; a bad drawing named on the page and given back; the result page in print media."""

from __future__ import annotations

import pytest

from tools.local_server import Server


def click_map(pg, fx: float, fy: float) -> None:
    """Click the drawing map at a fraction of its width and height."""
    box = pg.locator("[data-testid=draw-map]").bounding_box()
    pg.mouse.click(box["x"] + fx * box["width"], box["y"] + fy * box["height"])


def draw_region(pg, corners: list[tuple[float, float]]) -> None:
    pg.click("[data-testid=draw-region]")
    for fx, fy in corners:
        click_map(pg, fx, fy)
    pg.click("[data-testid=draw-finish]")


@pytest.mark.slow
def test_a_mixed_fleet_drawn_by_mouse_is_planned_and_printable(server: Server, page) -> None:
    page.goto(server.url + "/")
    page.locator("#draw-form").scroll_into_view_if_needed()
    # The coast under the drawing (clipped for the view on the server), credited in the map's corner.
    page.wait_for_selector("#draw-map .leaflet-land-pane path", timeout=60_000)
    assert "GSHHG" in page.inner_text("#draw-map .leaflet-control-attribution")
    draw_region(page, [(0.55, 0.30), (0.65, 0.30), (0.65, 0.40), (0.55, 0.40)])
    draw_region(page, [(0.40, 0.60), (0.50, 0.58), (0.48, 0.70)])
    assert page.locator("[data-testid=draw-regions] li").count() == 2
    page.fill("[data-testid=region-name-1]", "Outer shoal")
    page.click("[data-testid=draw-depot]")
    click_map(page, 0.45, 0.45)
    assert "Depot: 1" in page.inner_text("[data-testid=draw-depot-at]")
    page.click("[data-testid=draw-add-robot]")
    page.check("[data-testid=robot-own-2]")
    page.click("[data-testid=robot-start-2]")
    click_map(page, 0.70, 0.55)
    page.click("[data-testid=robot-end-2]")
    click_map(page, 0.72, 0.35)
    page.fill("[data-testid=robot-budget-1]", "250")
    page.fill("[data-testid=robot-budget-2]", "250")
    # 4 + 3 corners, the depot and robot 2's two points are on the map
    assert page.locator("#draw-map .leaflet-overlay-pane path").count() >= 2 + 3
    page.fill("#draw-form input[name=questions]", "2")
    page.select_option("#draw-form select[name=travel]", "air")  # where the clicks fall, land or sea, is not the test
    page.click("[data-testid=draw-start]")
    page.wait_for_selector("[data-testid=progress]")
    assert page.inner_text("[data-testid=progress]") == "Question 1 of 2"
    assert page.locator(".folium-map.leaflet-container").count() == 2

    url = page.url
    tours = page.request.get(url + "/download/tours.geojson").json()
    lines = {  # each robot's stops (a line also has points along each leg's great circle)
        f["properties"]["robot"]: [f["geometry"]["coordinates"][i] for i in f["properties"]["stops"]]
        for f in tours["features"]
        if f["properties"]["kind"] == "tour"
    }
    assert lines[1][0] == lines[1][-1]  # robot 1 at the depot, a closed tour
    assert lines[2][0] != lines[1][0] and lines[2][0] != lines[2][-1]  # robot 2 from its own start to its own end
    assert len(lines[1]) > 2 and len(lines[2]) > 2  # both robots visit the regions
    scen = page.request.get(url + "/download/scenario.geojson").json()
    assert [f["properties"].get("name") for f in scen["features"][:2]] == ["Outer shoal", "Region 2"]

    page.goto(url + "/result")
    page.wait_for_selector("[data-testid=field-plan]")
    for k in (1, 2):
        rows = page.locator(f"[data-testid=waypoints-{k}] tbody tr")
        assert rows.count() == len(lines[k])
        first = rows.nth(0).locator("td")
        assert [first.nth(2).inner_text(), first.nth(3).inner_text()] == [f"{x:.5f}" for x in lines[k][0]]
    assert page.locator(".folium-map").first.is_visible()
    page.emulate_media(media="print")
    # printed: the plan alone (no map, chart or page header), with its tables
    assert page.locator("[data-testid=field-plan]").is_visible()
    assert page.locator("[data-testid=waypoints-2]").is_visible()
    assert not page.locator(".folium-map").first.is_visible()
    assert not page.locator("[data-testid=importance-chart]").is_visible()
    assert not page.locator("header.top").is_visible()
    assert not page.locator("[data-testid=print-plan]").is_visible()
    page.emulate_media(media="screen")
    assert page.problems == []


@pytest.mark.slow
def test_a_bad_drawing_is_named_and_given_back(server: Server, page) -> None:
    page.goto(server.url + "/")
    page.locator("#draw-form").scroll_into_view_if_needed()
    # a bow tie: its edges cross
    draw_region(page, [(0.40, 0.40), (0.60, 0.60), (0.60, 0.40), (0.40, 0.60)])
    page.click("[data-testid=draw-depot]")
    click_map(page, 0.3, 0.3)
    page.fill("[data-testid=robot-budget-1]", "77")
    page.click("[data-testid=draw-start]")
    page.wait_for_selector("[data-testid=draw-error]")
    assert "crosses itself" in page.inner_text("[data-testid=draw-error]")
    # the drawing is back on the map and in the list, the depot with it
    assert page.locator("[data-testid=draw-regions] li").count() == 1
    assert "Depot: 1" in page.inner_text("[data-testid=draw-depot-at]")
    assert page.input_value("[data-testid=robot-budget-1]") == "77"
    # the refused post is the page's 422 (Chromium logs it); nothing else went wrong
    assert [p for p in page.problems if "status of 422" not in p] == []
