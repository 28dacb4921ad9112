"""Every page at a desktop (1440x900) and a phone (390x844, touch) size in a real browser (Debian's Chromium):
nothing wider than the screen, no serious or critical axe-core finding, and on the question page the answers
on the first screen, plan A and plan B at one frame, no key advice on a touch screen and maps framed on the
tours.

The sessions, the study and its participant are made once for the module through the REST API; each test
opens one page in a context of the size it checks (the browser's cookies carry the session and admin keys).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from tools.local_server import Server

from .conftest import ADMIN_TOKEN, axe_problems, small_upload

#: name -> (viewport, phone): the two screens every page is checked at.
SIZES: dict[str, tuple[dict[str, int], bool]] = {
    "desktop": ({"width": 1440, "height": 900}, False),
    "phone": ({"width": 390, "height": 844}, True),
}

#: A page's map has drawn its regions and tours (Leaflet's SVG paths): one in view, since a region outside the
#: frame is an empty path.
MAP_DRAWN = ".folium-map.leaflet-container .leaflet-overlay-pane path >> visible=true"


@dataclass
class Site:
    """What the module made: the server, a session at its first question, a finished one, a study."""

    server: Server
    question: tuple[str, str]  # (session id, token)
    finished: tuple[str, str]
    study: dict[str, Any]


def _answer(server: Server, session_id: str, token: str, choice: str) -> None:
    c = server.client(token)
    q = c.get(f"/api/v1/sessions/{session_id}/query").json()
    r = c.post(f"/api/v1/sessions/{session_id}/answers", json={"query_id": q["query_id"], "choice": choice})
    assert r.status_code == 201, r.text


def _session(server: Server, **body: Any) -> tuple[str, str]:
    r = server.client().post("/api/v1/sessions", json={"user_model": "noisy", **body})
    assert r.status_code == 201, r.text
    return r.json()["id"], r.json()["token"]


@pytest.fixture(scope="module")
def site(server: Server) -> Site:
    question = _session(server, scenario_id="gbr17", robots=2, questions=3)
    finished = _session(server, scenario_id="gbr17", robots=2, questions=2)
    _answer(server, *finished, "A")
    _answer(server, *finished, "same")
    admin = server.client(ADMIN_TOKEN)
    made = admin.post("/api/v1/studies", json={"scenario_id": "demo", "questions": 1, "label": "Layout check"})
    assert made.status_code == 201, made.text
    study = made.json()
    joined = server.client().post(f"/api/v1/studies/{study['id']}/sessions", json={"label": "Dr Reef"})
    assert joined.status_code == 201, joined.text
    _answer(server, joined.json()["id"], joined.json()["token"], "B")
    server.client().post(f"/api/v1/studies/{study['id']}/sessions", json={})  # a participant with no label
    # An upload with a long name: the admin's scenarios table gets a row with a publish button, whose hidden
    # label once widened the page of a phone.
    name = "Hinchinbrook Channel and Missionary Bay seagrass monitoring sites, wet season"
    made = server.client().post("/api/v1/scenarios", json={**small_upload(name=name), "name": name})
    assert made.status_code == 201, made.text
    return Site(server, question, finished, study)


@pytest.fixture
def open_page(site: Site, chromium) -> Iterator[Any]:
    """``open_page(size, path, keys=True)``: a tab of that size holding the module's session and admin keys
    (unless ``keys`` is false), at ``path``; ``tab.problems`` lists script errors."""
    contexts = []

    def open_(size: str, path: str, keys: bool = True) -> Any:
        viewport, phone = SIZES[size]
        ctx = chromium.new_context(viewport=viewport, is_mobile=phone, has_touch=phone)
        contexts.append(ctx)
        if keys:
            host = site.server.url.split("//", 1)[1].split(":")[0]
            cookies = [
                {"name": "tourpref_session", "value": tok, "domain": host, "path": f"/s/{sid}"}
                for sid, tok in (site.question, site.finished)
            ]
            cookies.append({"name": "tourpref_admin", "value": ADMIN_TOKEN, "domain": host, "path": "/admin"})
            ctx.add_cookies(cookies)
        tab = ctx.new_page()
        tab.problems = []
        tab.on("pageerror", lambda e: tab.problems.append(f"page error: {e}"))
        tab.on("console", lambda m: tab.problems.append(f"console: {m.text}") if m.type == "error" else None)
        tab.goto(site.server.url + path)
        return tab

    yield open_
    for ctx in contexts:
        ctx.close()


def _path(site: Site, name: str) -> tuple[str, bool, str]:
    """(path, with the keys, a selector the page shows once it is drawn) of each page."""
    q, done, study = site.question[0], site.finished[0], site.study["id"]
    return {
        "start": ("/", True, "#start-form"),
        "draw": ("/#draw-form", True, "#draw-map.leaflet-container"),
        "question": (f"/s/{q}", True, MAP_DRAWN),
        "result": (f"/s/{done}/result", True, MAP_DRAWN),
        "resume": (f"/s/{q}", False, "[data-testid=resume-help]"),
        "join": (f"/join/{study}", True, "[data-testid=join]"),
        "study": (f"/admin/studies/{study}", True, MAP_DRAWN),
        "admin": ("/admin", True, "[data-testid=admin-sessions]"),
    }[name]


PAGES = ("start", "draw", "question", "result", "resume", "join", "study", "admin")


@pytest.mark.slow
@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("name", PAGES)
def test_page_fits_the_screen_and_passes_axe(site: Site, open_page, name: str, size: str) -> None:
    path, keys, ready = _path(site, name)
    tab = open_page(size, path, keys)
    tab.wait_for_selector(ready, timeout=60_000)
    if name == "draw":
        for _ in range(3):  # four robots: the robots table at its widest (a start and an end of its own each)
            tab.click("[data-testid=draw-add-robot]")
        tab.locator("#draw-robots input[type=checkbox]").nth(3).check()
    # A phone's browser widens its layout viewport to a page that is too wide (and shrinks it to fit), so the
    # window's width must be the screen's as well as the page no wider than the window.
    widths = tab.evaluate("() => [document.documentElement.scrollWidth, window.innerWidth]")
    assert widths[0] <= widths[1] == SIZES[size][0]["width"], f"{name} at {size}: {widths} px (page, window)"
    if name == "study":
        # Region names whole (wrapped, not cut) and, on a desktop, the shares in view without scrolling the table.
        cut = tab.evaluate(
            "() => [...document.querySelectorAll('th.region')].filter(th => th.scrollWidth > th.clientWidth).length"
        )
        assert cut == 0
        if size == "desktop":
            share = tab.locator("[data-testid=fair-share]").first.bounding_box()
            assert share["x"] + share["width"] <= widths[1]
    assert axe_problems(tab) == []
    # The resume page answers 401 (the browser has no key), which the console reports; nothing else may fail.
    assert [p for p in tab.problems if not (name == "resume" and "401" in p)] == []


def _answers_box(tab) -> list[dict[str, float]]:
    return [tab.locator(f"[data-testid=choose-{c}]").bounding_box() for c in ("A", "B", "same")]


@pytest.mark.slow
@pytest.mark.parametrize("size", SIZES)
def test_the_three_answers_are_on_the_first_screen(site: Site, open_page, size: str) -> None:
    tab = open_page(size, f"/s/{site.question[0]}")
    tab.wait_for_selector(MAP_DRAWN)
    height = SIZES[size][0]["height"]
    assert tab.evaluate("() => window.scrollY") == 0
    for box in _answers_box(tab):
        assert box is not None and box["y"] >= 0 and box["y"] + box["height"] <= height, box
    # Both maps show on a desktop's first screen too, above the answers.
    if size == "desktop":
        maps = [tab.locator(".folium-map").nth(i).bounding_box() for i in range(2)]
        assert all(m["y"] + 0.8 * m["height"] <= height for m in maps), maps
    # Scrolled to the foot of the page, the answers stay within reach.
    tab.evaluate("() => window.scrollTo(0, document.body.scrollHeight)")
    tab.wait_for_function("() => window.scrollY > 0")
    for box in _answers_box(tab):
        assert box["y"] >= 0 and box["y"] + box["height"] <= height, box


#: Each question map's centre and zoom, whether it is visible, and whether every point of its tours lies in view.
MAP_FRAMES = """() => [...document.querySelectorAll('.folium-map')].map(div => {
    const map = window[div.id], view = map.getBounds();
    let inView = true, points = 0;
    map.eachLayer(l => { if (l instanceof L.Polyline && !(l instanceof L.Polygon)) {
        l.getLatLngs().forEach(p => { points += 1; inView = inView && view.contains(p); }); } });
    return {centre: [map.getCenter().lat, map.getCenter().lng], zoom: map.getZoom(), inView, points,
            visible: getComputedStyle(div.closest('.option')).visibility === 'visible', width: div.clientWidth};
})"""


#: The names beside the regions where the plans differ that reach past their map's edge (and are cut off by it).
NAMES_OUTSIDE = """() => [...document.querySelectorAll('.leaflet-tooltip.region-name')].filter(t => {
    const r = t.getBoundingClientRect(), m = t.closest('.folium-map').getBoundingClientRect();
    return r.left < m.left || r.right > m.right || r.top < m.top || r.bottom > m.bottom; }).map(t => t.textContent)"""


@pytest.mark.slow
def test_phone_shows_one_plan_at_a_time_at_one_frame_without_key_advice(site: Site, open_page) -> None:
    tab = open_page("phone", f"/s/{site.question[0]}")
    tab.wait_for_selector(MAP_DRAWN)
    frames = tab.evaluate(MAP_FRAMES)
    assert [f["visible"] for f in frames] == [True, False]
    assert frames[0]["width"] >= 300  # the map takes the phone's width, not half of it
    show_b = tab.locator("[data-testid=show-B]")
    assert show_b.get_attribute("aria-pressed") == "false"
    show_b.click()
    assert show_b.get_attribute("aria-pressed") == "true"
    frames = tab.evaluate(MAP_FRAMES)
    assert [f["visible"] for f in frames] == [False, True]
    assert frames[0]["centre"] == frames[1]["centre"] and frames[0]["zoom"] == frames[1]["zoom"]
    assert tab.evaluate(NAMES_OUTSIDE) == []  # a phone's narrow map leaves the least room for them
    # A touch screen has no keys A, B and S: no advice about them is shown.
    shown = tab.evaluate("() => [...document.querySelectorAll('kbd, .key-advice')].filter(e => e.offsetParent)")
    assert shown == []
    assert "keys" not in tab.inner_text(".lead")
    assert tab.problems == []


@pytest.mark.slow
def test_desktop_maps_are_framed_on_the_tours_and_show_the_keys(site: Site, open_page) -> None:
    tab = open_page("desktop", f"/s/{site.question[0]}")
    tab.wait_for_selector(MAP_DRAWN)
    frames = tab.evaluate(MAP_FRAMES)
    assert [f["visible"] for f in frames] == [True, True]
    assert all(f["points"] > 0 and f["inView"] for f in frames)
    assert frames[0]["centre"] == frames[1]["centre"] and frames[0]["zoom"] == frames[1]["zoom"]
    # Framed on the tours, not on all 17 zones: the GBR zones span more than the 2-robot tours do, so the
    # map is zoomed in further than a frame on every region would be.
    all_regions = tab.evaluate(
        """() => { const map = window[document.querySelector('.folium-map').id]; let b = null;
        map.eachLayer(l => { if (l.feature && l.feature.geometry && l.feature.geometry.type !== 'Point'
            && l.getBounds) b = b ? b.extend(l.getBounds()) : L.latLngBounds(l.getBounds().getSouthWest(),
            l.getBounds().getNorthEast()); });
        return map.getBoundsZoom(b); }"""
    )
    assert frames[0]["zoom"] > all_regions, (frames[0]["zoom"], all_regions)
    assert tab.locator("kbd").first.is_visible()  # a keyboard's keys are advised on a desktop
    assert tab.evaluate(NAMES_OUTSIDE) == []
    # Two robots' lines are told apart where they overlap: every robot after the first is dashed.
    dashes = tab.evaluate(
        """() => { const map = window[document.querySelector('.folium-map').id], out = [];
        map.eachLayer(l => { if (l instanceof L.Polyline && !(l instanceof L.Polygon))
            out.push([l.options.color, l.options.dashArray || null]); }); return out; }"""
    )
    assert len(dashes) == 2 and dashes[0][1] is None and dashes[1][1], dashes
    assert tab.problems == []


@pytest.mark.slow
def test_a_refused_upload_keeps_the_file_and_an_accepted_one_says_what_was_read(
    site: Site, open_page, tmp_path
) -> None:
    import json

    data = small_upload(name="Kept")
    f = tmp_path / "regions.geojson"
    f.write_text(json.dumps({k: v for k, v in data.items() if k != "depot"}))
    tab = open_page("desktop", "/")
    tab.set_input_files("#upload-file", str(f))
    tab.wait_for_selector("#upload-map.leaflet-container")
    tab.fill("#depot-lon", "east")  # refused: the depot is not a number
    tab.fill("#depot-lat", "-18.0")
    tab.select_option("#upload-form select[name=travel]", "air")
    tab.click("[data-testid=upload]")
    tab.wait_for_selector("[data-testid=upload-error]")
    assert "place the depot" in tab.inner_text("[data-testid=upload-error]")
    # The page was not left: the chosen file, its preview and what was typed are all still there.
    assert tab.url == site.server.url + "/"
    assert tab.evaluate("() => document.getElementById('upload-file').files[0].name") == "regions.geojson"
    assert tab.locator("#upload-map .leaflet-overlay-pane path").count() >= 3
    assert tab.input_value("#depot-lat") == "-18.0"
    tab.fill("#depot-lon", "146.0")
    tab.click("[data-testid=upload]")
    tab.wait_for_url("**/?scenario=*")
    said = tab.inner_text("[data-testid=uploaded]")
    assert said.startswith("Read “regions.geojson”: 4 regions, ") and "km per robot" in said
    assert "lie on land" in tab.inner_text("[data-testid=land-warning]")  # two squares are on the coast
    # The refusal's 422 is the one failed request the console reports; no script failed.
    assert [p for p in tab.problems if "422" not in p] == []
