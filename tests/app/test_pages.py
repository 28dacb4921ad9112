"""The HTML pages (app/routes/pages.py): forms, cookies, downloads, escaping, admin. In process
(``tests.inprocess``: TestClient): what a page says and sets is the app's, no server behaviour is at stake
(tests/app/test_browser.py drives the pages of a real server in a browser)."""

from __future__ import annotations

import csv
import io
import json
import re
import xml.etree.ElementTree as ET

import httpx
import pytest

from core.io import geojson as G
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN, DEMO_FEATURES, DEMO_REGIONS, sea_upload, small_upload

HOSTILE = '<script>alert("x")</script>${alert(1)}`'
HOSTILE_LABEL = "<img src=x onerror=alert(2)>"


@pytest.fixture(scope="module")
def server(module_app_server: InProcessServer) -> InProcessServer:
    """This module's app: in process."""
    return module_app_server


def browser(srv: InProcessServer) -> httpx.Client:
    return srv.new_client()  # a cookie jar of its own


def start(c: httpx.Client, **form) -> str:
    form = {"scenario_id": "demo", "robots": "2", "questions": "3", "user_model": "noisy", **form}
    r = c.post("/start", data=form)
    assert r.status_code == 303, r.text
    assert r.headers["location"].startswith("/s/")
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "Path=/s/" in cookie and "samesite=lax" in cookie.lower()
    return r.headers["location"]


def current_form(html: str) -> str:
    return re.search(r'name="query_id" value="([0-9a-f]+)"', html).group(1)


def test_start_page_offers_both_builtins_with_the_gbr_attribution(server: InProcessServer) -> None:
    html = server.get("/").text
    assert 'value="demo"' in html and 'value="gbr17"' in html and "Upload" in html
    assert G.GBR_ATTRIBUTION in html


def test_question_flow_with_undo_stale_notice_and_result(server: InProcessServer) -> None:
    c = browser(server)
    url = start(c, questions="3", label="Field trip")
    page = c.get(url)
    assert page.status_code == 200
    html = page.text
    assert "Question 1 of 3" in html and html.count('class="folium-map"') == 2
    assert 'data-testid="choose-A"' in html and 'data-testid="choose-B"' in html
    assert "Field trip" in html and "/vendor/leaflet/leaflet.js" in html and "cdn" not in html.lower()
    q1 = current_form(html)
    assert c.post(url + "/answer", data={"query_id": q1, "choice": "A"}).headers["location"] == url
    html = c.get(url).text
    assert "Question 2 of 3" in html
    # The same form posted again (a double click, an old tab): nothing recorded, a notice instead.
    r = c.post(url + "/answer", data={"query_id": q1, "choice": "B"})
    assert r.headers["location"] == url + "?notice=stale"
    html = c.get(r.headers["location"]).text
    assert "Question 2 of 3" in html and "nothing was recorded" in html
    # Undo returns to question 1.
    assert c.post(url + "/undo").headers["location"] == url + "?notice=undone"
    html = c.get(url).text
    assert "Question 1 of 3" in html
    for _ in range(3):
        html = c.get(url).text
        c.post(url + "/answer", data={"query_id": current_form(html), "choice": "B"})
    r = c.get(url)
    assert r.status_code == 303 and r.headers["location"] == url + "/result"
    html = c.get(url + "/result").text
    assert "What you value" in html and html.count('class="folium-map"') == 1
    assert 'data-testid="importance-chart"' in html and html.count('<li><span class="bar-label">') == DEMO_REGIONS
    assert "method default" in html and "the average of the weights your" in html  # posterior mean, not a centre


def test_downloads(server: InProcessServer) -> None:
    c = browser(server)
    url = start(c, questions="1")
    c.post(url + "/answer", data={"query_id": current_form(c.get(url).text), "choice": "B"})
    w = c.get(url + "/download/weights.json")
    assert w.status_code == 200 and "attachment" in w.headers["content-disposition"]
    weights = json.loads(w.text)["weights"]
    assert len(weights) == DEMO_FEATURES and sum(x["weight"] for x in weights) == pytest.approx(1.0)
    rows = list(csv.DictReader(io.StringIO(c.get(url + "/download/weights.csv").text)))
    assert [float(r["weight"]) for r in rows] == pytest.approx([x["weight"] for x in weights], rel=1e-8)
    fc = json.loads(c.get(url + "/download/tours.geojson").text)
    tours = [f for f in fc["features"] if f["properties"]["kind"] == "tour"]
    assert len(tours) == 2
    gpx = ET.fromstring(c.get(url + "/download/tours.gpx").content)
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    visited = sum(len(t["properties"]["vertices"]) for t in tours)
    assert len(gpx.findall("g:wpt", ns)) == visited + 1  # + the depot
    assert len(gpx.findall("g:rte", ns)) == 2
    assert c.get(url + "/download/secrets.txt").status_code == 404
    assert server.get(url + "/download/weights.json").status_code == 401  # no cookie


def test_session_url_needs_its_cookie_and_resumes_with_the_key(server: InProcessServer) -> None:
    c = browser(server)
    url = start(c)
    other = browser(server)
    r = other.get(url)
    # The page speaks to a person: where the key is, and no word of HTTP headers or tokens.
    assert r.status_code == 401 and "Session key" in r.text and "Continue in another browser" in r.text
    assert "Authorization" not in r.text and "Bearer" not in r.text and "token" not in r.text.lower()
    first = c.get(url).text
    key = re.search(r'data-testid="session-key">([^<]+)<', first).group(1)
    assert re.search(r'<details class="card small resume-key" open>', first)  # shown at the start
    wrong = other.post(url + "/resume", data={"key": "wrong"})
    assert wrong.status_code == 404 and "That key does not open a session" in wrong.text
    assert "Bearer" not in other.get(url + "/download/weights.json").text  # a download link says the same
    r = other.post(url + "/resume", data={"key": key})
    assert r.status_code == 303
    assert "Question 1 of 3" in other.get(url).text


def test_user_text_is_escaped_on_every_page(server: InProcessServer) -> None:
    c = browser(server)
    r = c.post(
        "/upload",
        data={"depot_lon": "146.0", "depot_lat": "-18.0", "name": HOSTILE},
        files={"file": ("r.geojson", json.dumps(small_upload(name=HOSTILE)), "application/geo+json")},
    )
    assert r.status_code == 303, r.text
    scenario_id = r.headers["location"].split("scenario=")[1]
    pages = [c.get(r.headers["location"]).text]
    url = start(c, scenario_id=scenario_id, robots="1", questions="1", label=HOSTILE_LABEL)
    pages.append(c.get(url).text)
    c.post(url + "/answer", data={"query_id": current_form(pages[-1]), "choice": "A"})
    pages.append(c.get(url + "/result").text)
    for html in pages:
        assert '<script>alert("x")' not in html and "<img src=x" not in html
        for script in re.findall(r"<script>(.*?)</script>", html, flags=re.S):
            assert "${alert" not in script  # folium tooltips are template literals: no live ${...}
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt;" in pages[0]
    assert "&lt;img src=x onerror=alert(2)&gt;" in pages[1]


def test_bad_upload_form_shows_message_and_stores_nothing(server: InProcessServer) -> None:
    before = server.get("/api/v1/scenarios").json()
    c = browser(server)
    cases = [
        ({"depot_lon": "146", "depot_lat": "-18"}, b"this is not json", "not valid JSON"),
        ({"depot_lon": "", "depot_lat": ""}, json.dumps(small_upload()).encode(), "depot"),
        (
            {"depot_lon": "146", "depot_lat": "-18"},
            json.dumps({"type": "FeatureCollection", "features": []}).encode(),
            "no features",
        ),
        ({"depot_lon": "146", "depot_lat": "-18"}, b"", "empty"),
    ]
    for form, content, message in cases:
        r = c.post("/upload", data=form, files={"file": ("x.geojson", content, "application/json")})
        assert r.status_code == 422, r.text
        assert message in r.text and 'data-testid="upload-error"' in r.text
    assert server.get("/api/v1/scenarios").json() == before


def test_bad_start_form_shows_message(server: InProcessServer) -> None:
    c = browser(server)
    r = c.post("/start", data={"scenario_id": "demo", "robots": "two", "questions": "3", "user_model": "noisy"})
    assert r.status_code == 422 and "whole numbers" in r.text
    r = c.post(
        "/start",
        data={"scenario_id": "demo", "robots": "2", "budget_km": "far", "questions": "3", "user_model": "noisy"},
    )
    assert r.status_code == 422 and "budget" in r.text


def test_admin_page(server: InProcessServer, tmp_path) -> None:
    c = browser(server)
    start(c, label="Admin check <b>")
    r = c.get("/admin")
    assert r.status_code == 401 and "Admin token" in r.text and "Bearer" not in r.text
    wrong = c.post("/admin/login", data={"token": "nope"})
    assert wrong.status_code == 401 and "not the one this server was given" in wrong.text
    assert "Authorization" not in wrong.text and "Bearer" not in wrong.text
    r = c.post("/admin/login", data={"token": ADMIN_TOKEN})
    assert r.status_code == 303
    html = c.get("/admin").text
    assert "Admin check &lt;b&gt;" in html and ADMIN_TOKEN not in html
    assert json.loads(c.get("/admin/export.json").text)["sessions"]
    assert c.get("/admin/export.csv").text.startswith("session_id,")
    disabled = InProcessServer(tmp_path).start()
    try:
        r = disabled.get("/admin")
        assert r.status_code == 403 and "The admin page is switched off on this server" in r.text
    finally:
        disabled.stop()


def _upload(c: httpx.Client, data: dict, **form: str) -> httpx.Response:
    fields = {"depot_lon": str(data["depot"][0]), "depot_lat": str(data["depot"][1]), **form}
    body = {k: v for k, v in data.items() if k != "depot"}
    return c.post("/upload", data=fields, files={"file": ("regions.geojson", json.dumps(body), "application/geo+json")})


def test_an_upload_is_confirmed_with_what_was_read_and_points_on_land_are_named(server: InProcessServer) -> None:
    c = browser(server)
    r = _upload(c, small_upload(name="Ingham"), name="Ingham sites", travel="air")
    assert r.status_code == 303, r.text
    html = c.get(r.headers["location"]).text
    said = re.search(r'data-testid="uploaded">(.*?)</p>', html).group(1)
    info = c.get(f"/api/v1/scenarios/{r.headers['location'].split('scenario=')[1]}").json()  # its owner's
    assert said.startswith(f"Read “Ingham sites”: 4 regions, {info['vertices']} points to visit; ")
    assert f"{info['default_budget_m'] / 1000:.0f} km per robot unless you give a budget" in said
    assert "in straight lines" in said
    # Two of the squares lie on the coast near Ingham: flown to in straight lines, they are named as on land.
    warning = re.search(r'data-testid="land-warning">(.*?)</p>', html).group(1)
    assert "lie on land (" in warning and "Ingham 0" in warning and "Buoy" not in warning
    # By water the same page says so and warns of nothing (points on land are moved or refused instead).
    r = _upload(c, sea_upload(), name="Green Island")
    html = c.get(r.headers["location"]).text
    assert "travelling by water (100 m off land)" in html and 'data-testid="land-warning"' not in html
    # Another browser is told nothing about it.
    assert 'data-testid="uploaded"' not in browser(server).get(r.headers["location"]).text


def test_an_upload_far_inland_by_water_is_refused_naming_the_feature(server: InProcessServer) -> None:
    """Regions in the middle of Australia, 1,800 km from Cairns, sailed to from Cairns harbour."""
    before = server.get("/api/v1/scenarios").json()

    def square(x: float, y: float) -> dict:
        return {
            "type": "Polygon",
            "coordinates": [[[x, y], [x + 0.05, y], [x + 0.05, y + 0.05], [x, y + 0.05], [x, y]]],
        }

    inland = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"name": "Uluru"}, "geometry": square(131.0, -25.35)},
            {"type": "Feature", "properties": {"name": "Alice Springs"}, "geometry": square(133.87, -23.7)},
        ],
        "depot": [145.7806, -16.9211],
    }
    c = browser(server)
    r = _upload(c, inland, name="Outback", travel="water")
    assert r.status_code == 422
    error = re.search(r'data-testid="upload-error">(.*?)</p>', r.text).group(1)
    assert "feature 0 (&#39;Uluru&#39;)" in error and "is on land" in error and "travel &#39;air&#39;" in error
    assert 'value="Outback"' in r.text and 'value="145.7806"' in r.text  # what was typed comes back
    api = server.post("/api/v1/scenarios", json={**inland, "travel": "water"})
    assert api.status_code == 422 and "feature 0 ('Uluru')" in api.json()["detail"]
    assert server.get("/api/v1/scenarios").json() == before


def test_pages_speak_of_points_to_visit_budgets_in_km_and_plain_answers(server: InProcessServer) -> None:
    start_page = server.get("/").text
    for jargon in ("paper budget", "observation points", "sometimes uncertain", "(deterministic)", "paper rule"):
        assert jargon not in start_page
    assert "points to visit" in start_page and "How far each robot may travel on its tour" in start_page
    assert "Will you be sure of every answer?" in start_page and "one careless click misleads" in start_page
    c = browser(server)
    url = start(c, questions="2", robots="2")
    question = c.get(url).text
    assert "A visit is one robot stopping at one point of the region" in question
    assert question.count('class="key-advice"') == 4  # the lead and the three buttons, hidden on touch screens
    for choice in ("B", "same"):
        c.post(url + "/answer", data={"query_id": current_form(c.get(url).text), "choice": choice})
    result = c.get(url + "/result").text
    answers = re.findall(r"<li>(Question \d: .*?)</li>", result)
    assert [re.sub(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", "T", a) for a in answers] == [
        "Question 1: you preferred plan B, at T",
        "Question 2: about the same, at T",
    ]
    assert "took the new plan" not in result and "kept the current plan" not in result
    # The importance bars are split by decay, as their caption says, with the decays named in words.
    assert 'data-testid="decay-key"' in result and "each visit worth half the one before" in result
    bar = re.search(r'<span class="bar" role="img".*?</span></span>', result, flags=re.S).group(0)
    assert bar.count('class="part"') == len(G.demo().gammas)


def test_the_study_form_takes_budgets_and_the_dashboard_names_its_participants(server: InProcessServer) -> None:
    c = browser(server)
    assert c.post("/admin/login", data={"token": ADMIN_TOKEN}).status_code == 303
    form = {"scenario_id": "demo", "label": "Budgets", "robots": "2", "questions": "1", "user_model": "noisy"}
    r = c.post("/admin/studies", data={**form, "budget_km": "far"})
    assert r.status_code == 422 and "budget must be a number of km" in r.text and 'value="far"' in r.text
    r = c.post("/admin/studies", data={**form, "budget_km": "150, 90"})
    assert r.status_code == 303, r.text
    study_id = r.headers["location"].rsplit("/", 1)[1]
    assert server.client(ADMIN_TOKEN).get(f"/api/v1/studies/{study_id}").json()["budgets_m"] == [150000.0, 90000.0]
    for body in ({"label": "Dr Reef"}, {}):
        joined = server.post(f"/api/v1/studies/{study_id}/sessions", json=body).json()
        with server.client(joined["token"]) as p:
            q = p.get(f"/api/v1/sessions/{joined['id']}/query").json()
            p.post(f"/api/v1/sessions/{joined['id']}/answers", json={"query_id": q["query_id"], "choice": "A"})
    page = c.get(f"/admin/studies/{study_id}").text
    assert re.findall(r'data-testid="participant-name"[^>]*>(.*?)</td>', page) == ["Dr Reef", "participant 2"]
    assert "R<sub>p" not in page and "as well as a plan made for them alone" in page
    # The shares come before the regions' columns, in view without scrolling the table sideways.
    head = re.search(r"<thead>(.*?)</thead>", page[page.index('data-testid="heat-map"') :]).group(1)
    assert head.index("Share of the consensus plan") < head.index('class="region"')
