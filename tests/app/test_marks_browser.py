"""Marks in a real browser (Debian's Chromium, headless): a region marked by a click on a map and another by
keyboard alone, each listed and drawn on both maps; axe-core finds nothing; the marks work at phone width."""

from __future__ import annotations

import pytest

from tools.local_server import Server

from .test_accessibility import tab_to
from .test_browser import assert_maps_rendered

#: Each map's drawing of region ``r``: its outline colour, width and dashes, as Leaflet set them on the SVG.
REGION_STYLE = """(r) => Array.from(document.querySelectorAll('.folium-map')).map((div) => {
  const found = [];
  window[div.id].eachLayer((l) => {
    if (l.feature && l.feature.id === r && l.getElement && l.getElement() && l.feature.geometry.type !== 'Point')
      found.push([l.getElement().getAttribute('stroke'), l.getElement().getAttribute('stroke-width'),
                  l.getElement().getAttribute('stroke-dasharray')]);
  });
  return found;
})"""


def marks_listed(page) -> dict[int, str]:
    items = page.locator("[data-testid=marks-list] li[data-region]")
    return {
        int(items.nth(i).get_attribute("data-region")): items.nth(i).get_attribute("data-mark")
        for i in range(items.count())
    }


@pytest.mark.slow
def test_a_region_marked_by_click_and_one_by_keyboard(server: Server, page) -> None:
    from axe_playwright_python.sync_playwright import Axe

    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=demo]")
    page.fill("input[name=questions]", "3")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    assert_maps_rendered(page, 2)
    assert page.locator("[data-testid=no-marks]").is_visible()
    session_url = page.url.split("?")[0]

    # A click on region 2's shape on plan B's map: it now matters (the first step of the cycle).
    page.evaluate(
        """() => { const div = document.querySelectorAll('.folium-map')[1];
          window[div.id].eachLayer((l) => { if (l.feature && l.feature.id === 2 && l.feature.geometry.type !== 'Point')
            l.getElement().setAttribute('data-test-region', '2'); }); }"""
    )
    with page.expect_navigation():
        page.locator("[data-test-region='2']").first.dispatch_event("click")
    page.wait_for_selector("[data-testid=marks-list] li[data-region='2']")
    assert marks_listed(page) == {2: "matters"}
    assert page.inner_text("[data-testid=notice]").startswith("Your marks are noted")
    assert_maps_rendered(page, 2)
    drawn = page.evaluate(REGION_STYLE, 2)
    assert len(drawn) == 2 and all(s == [["#5b2a86", "5", None]] for s in drawn), drawn  # both maps
    assert page.locator("[data-testid=undo]").is_enabled()  # the mark can be taken back on question 1

    # By keyboard alone: the page came back with the focus on the marks; Tab to the region list, type a name,
    # Tab to "Not of interest" and press Enter.
    assert page.evaluate("() => document.activeElement.id") == "marks"
    tab_to(page, "[data-testid=mark-region]")
    page.keyboard.type("Low Isles")
    tab_to(page, "[data-testid=mark-not-of-interest]")
    with page.expect_navigation():
        page.keyboard.press("Enter")
    page.wait_for_selector("[data-testid=marks-list] li[data-region='4']")
    assert marks_listed(page) == {2: "matters", 4: "not-of-interest"}
    assert_maps_rendered(page, 2)
    drawn = page.evaluate(REGION_STYLE, 4)
    assert len(drawn) == 2 and all(s == [["#6b6b6b", "2", "1 5"]] for s in drawn), drawn
    # The visits table shows them too (row i is region i).
    rows = page.locator("table.visits tbody tr")
    assert "marked-matters" in rows.nth(2).get_attribute("class")
    assert "marked-not-of-interest" in rows.nth(4).get_attribute("class")

    violations = Axe().run(page).response["violations"]
    assert violations == [], [(v["id"], v["impact"], [n["target"] for n in v["nodes"]][:3]) for v in violations]

    # At phone width the marks fit the screen, and a tap on a row of the visits table cycles its mark.
    page.set_viewport_size({"width": 390, "height": 844})
    page.goto(session_url)
    assert_maps_rendered(page, 2)
    box = page.locator("[data-testid=marks]").bounding_box()
    assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= 390
    for sel in ("[data-testid=mark-region]", "[data-testid=mark-matters]", "[data-testid=mark-clear]"):
        b = page.locator(sel).bounding_box()
        assert b is not None and b["x"] + b["width"] <= 390, sel
    with page.expect_navigation():
        page.locator("table.visits tbody tr").nth(4).click()  # not of interest -> no mark
    page.wait_for_selector("[data-testid=marks-list]")
    assert marks_listed(page) == {2: "matters"}
    assert page.problems == []
