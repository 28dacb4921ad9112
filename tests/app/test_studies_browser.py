"""A study in a real browser (Debian's Chromium, headless, through Playwright): three people join through the
link in three browser contexts of their own and answer; the dashboard then shows the heat map, both plans on
their maps and everyone's share."""

from __future__ import annotations

import pytest

from tools.local_server import Server

from .conftest import ADMIN_TOKEN, DEMO_REGIONS
from .test_browser import assert_maps_rendered


def watched(pg, server: Server):
    """``pg``, recording from now on script errors and every request that leaves the test server."""
    pg.problems = []
    pg.on("pageerror", lambda e: pg.problems.append(f"page error: {e}"))
    pg.on("console", lambda m: pg.problems.append(f"console: {m.text}") if m.type == "error" else None)
    pg.on("request", lambda r: pg.problems.append(r.url) if not r.url.startswith((server.url, "data:")) else None)
    return pg


@pytest.mark.slow
def test_three_people_join_and_the_dashboard_shows_their_plan(server: Server, chromium) -> None:
    r = server.client(ADMIN_TOKEN).post(
        "/api/v1/studies",
        json={"scenario_id": "demo", "robots": 2, "questions": 2, "user_model": "noisy", "label": "Workshop"},
    )
    assert r.status_code == 201, r.text
    study = r.json()
    contexts = [chromium.new_context(viewport={"width": 1400, "height": 1000}) for _ in range(3)]
    try:
        for i, (ctx, choices) in enumerate(zip(contexts, ("AA", "BB", "AB"), strict=True)):
            pg = watched(ctx.new_page(), server)
            pg.goto(study["join_url"])
            assert pg.inner_text("[data-testid=join-title]") == "Workshop"
            pg.fill("input[name=label]", f"Scientist {i + 1}")
            pg.click("[data-testid=join]")
            for k, choice in enumerate(choices, start=1):
                pg.wait_for_selector(f"text=Question {k} of 2")
                pg.click(f"[data-testid=choose-{choice}]")
            pg.wait_for_selector("[data-testid=result-title]")
            assert pg.problems == []
        admin = contexts[0].new_page()
        admin.goto(server.url + "/admin")  # answered 401 until signed in
        admin.fill("input[name=token]", ADMIN_TOKEN)
        admin.click("button[type=submit]")
        admin.wait_for_selector("[data-testid=admin-studies]")
        watched(admin, server)
        admin.click(f"a[href='/admin/studies/{study['id']}']")
        admin.wait_for_selector("[data-testid=heat-map]")
        rows = admin.locator("[data-testid=participant]")
        assert rows.count() == 3
        assert [rows.nth(i).locator("td").first.inner_text().split()[:2] for i in range(3)] == [
            ["Scientist", "1"],
            ["Scientist", "2"],
            ["Scientist", "3"],
        ]
        assert rows.first.locator("td.cell").count() == DEMO_REGIONS
        assert "3 answered at least once" in admin.inner_text("[data-testid=progress]")
        # Shares as percentages (above 100 % where the group's plan beats the planner's own plan for someone).
        got = server.client(ADMIN_TOKEN).get(f"/api/v1/studies/{study['id']}").json()["sessions"]
        for testid, key in (("share", "share"), ("fair-share", "fair_share")):
            shares = admin.locator(f"[data-testid={testid}]").all_inner_texts()
            assert shares == [f"{100 * p[key]:.0f}%" for p in got], shares
        assert_maps_rendered(admin, 2)  # the consensus and the fair plan
        assert admin.locator("[data-testid=join-qr]").evaluate("img => img.naturalWidth") > 0
        assert admin.problems == []
    finally:
        for ctx in contexts:
            ctx.close()
