"""Accessibility in a real browser (Debian's Chromium): axe-core finds no serious or critical violation on any
page, and a whole session can be started, answered and read by keyboard alone.
"""

from __future__ import annotations

import pytest

from tools.local_server import Server

from .conftest import ADMIN_TOKEN, axe_problems


def tab_to(page, selector: str, limit: int = 60) -> None:
    """Press Tab until the element ``selector`` has the focus (as a keyboard user moves through a page)."""
    for _ in range(limit):
        page.keyboard.press("Tab")
        if page.evaluate("(sel) => document.activeElement && document.activeElement.matches(sel)", selector):
            return
    raise AssertionError(f"{selector} was not reached with {limit} presses of Tab")


def focus_is_visible(page) -> bool:
    return page.evaluate("() => getComputedStyle(document.activeElement).outlineStyle !== 'none'")


@pytest.mark.slow
def test_every_page_has_no_serious_or_critical_axe_violation(server: Server, page, chromium) -> None:
    found: dict[str, list[str]] = {}
    page.goto(server.url + "/")
    found["start"] = axe_problems(page)
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", "1")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    page.wait_for_selector(".leaflet-land-pane path")
    found["question"] = axe_problems(page)
    session_url = page.url
    page.click("[data-testid=choose-A]")
    page.wait_for_selector("[data-testid=result-title]")
    page.wait_for_selector(".leaflet-land-pane path")
    found["result"] = axe_problems(page)
    assert page.problems == []
    page.goto(server.url + "/")
    page.fill("input[name=budget_km]", "far")  # the server names the problem on the page
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=error]")
    found["start with an error"] = axe_problems(page)
    page.goto(server.url + "/admin")
    found["admin sign-in"] = axe_problems(page)
    page.fill("#admin-token", ADMIN_TOKEN)
    page.click("[data-testid=admin-sign-in]")
    page.wait_for_selector("[data-testid=admin-sessions]")
    found["admin"] = axe_problems(page)
    # A study: its join page (a participant's first page), then its dashboard once someone has answered.
    made = server.client(ADMIN_TOKEN).post(
        "/api/v1/studies", json={"scenario_id": "demo", "questions": 1, "label": "Axe"}
    )
    assert made.status_code == 201, made.text
    study = made.json()
    joiner = chromium.new_context().new_page()
    joiner.goto(study["join_url"])
    found["study join"] = axe_problems(joiner)
    joiner.click("[data-testid=join]")
    joiner.wait_for_selector("[data-testid=progress]")
    joiner.click("[data-testid=choose-B]")
    joiner.wait_for_selector("[data-testid=result-title]")
    joiner.context.close()
    page.goto(f"{server.url}/admin/studies/{study['id']}")
    page.wait_for_selector("[data-testid=heat-map]")
    page.wait_for_selector(".leaflet-land-pane path")
    found["study dashboard"] = axe_problems(page)
    other = chromium.new_context().new_page()  # another browser: the session asks for its key
    other.goto(session_url)
    other.wait_for_selector("[data-testid=resume-help]")
    found["resume"] = axe_problems(other)
    other.fill("#resume-key", "not the key")
    other.click("[data-testid=resume]")
    other.wait_for_selector("[data-testid=resume-message]")
    found["resume with a wrong key"] = axe_problems(other)
    other.context.close()
    assert {name: problems for name, problems in found.items() if problems} == {}


@pytest.mark.slow
def test_a_whole_session_by_keyboard_alone(server: Server, page) -> None:
    page.goto(server.url + "/")
    tab_to(page, "input[name=scenario_id]")
    page.keyboard.press("ArrowDown")  # radio buttons move with the arrows: the second scenario
    assert page.is_checked("input[name=scenario_id][value=gbr17]")
    tab_to(page, "input[name=questions]")
    page.keyboard.press("Control+a")
    page.keyboard.type("3")
    tab_to(page, "[data-testid=start]")
    assert focus_is_visible(page)
    page.keyboard.press("Enter")
    page.wait_for_selector("text=Question 1 of 3")
    # Past the maps by the skip link, a button reached by Tab and pressed with Enter; then the keys B and A.
    tab_to(page, "[data-testid=skip-maps]")
    assert focus_is_visible(page)
    page.keyboard.press("Enter")
    tab_to(page, "[data-testid=choose-A]", limit=3)
    assert focus_is_visible(page)
    page.keyboard.press("Enter")
    page.wait_for_selector("text=Question 2 of 3")
    page.keyboard.press("b")
    page.wait_for_selector("text=Question 3 of 3")
    # The maps are reachable by Tab too, and the arrow keys pan them (Leaflet's keyboard handler).
    tab_to(page, ".folium-map")
    before = page.evaluate("() => window[document.activeElement.id].getCenter().lng")
    page.keyboard.press("ArrowRight")
    page.wait_for_function(
        "(lng) => window[document.activeElement.id].getCenter().lng !== lng", arg=before, timeout=5000
    )
    page.keyboard.press("a")
    page.wait_for_selector("[data-testid=result-title]")
    tab_to(page, "[data-testid=dl-tours-gpx]")
    assert focus_is_visible(page)
    assert page.problems == []
