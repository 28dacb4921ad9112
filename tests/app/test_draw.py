"""Drawn scenarios and the field team's plan (app/routes/draw.py, the scenario GeoJSON download, the result
page's waypoint tables): a mixed fleet drawn with its own starts and ends and bad drawings refused with nothing
stored, and the result page: all in process (TestClient), no server behaviour is at stake here."""

from __future__ import annotations

import html
import json
import re

import httpx
import numpy as np
import pytest

from app.simulate import scenario_from_api
from core.features import tour_length
from tests.inprocess import InProcessServer

from .conftest import ADMIN_TOKEN, small_upload


def square(x: float, y: float, d: float = 0.05) -> dict:
    return {"type": "Polygon", "coordinates": [[[x, y], [x + d, y], [x + d, y + d], [x, y + d], [x, y]]]}


def role(lon: float, lat: float, what: str, robot: int) -> dict:
    return {
        "type": "Feature",
        "properties": {"role": what, "robot": robot},
        "geometry": {"type": "Point", "coordinates": [lon, lat]},
    }


def drawing(*extra: dict, depot=(146.0, -18.0)) -> dict:
    feats = [
        {"type": "Feature", "properties": {"name": "North bank"}, "geometry": square(146.1, -17.9)},
        {"type": "Feature", "properties": {"name": "South bank"}, "geometry": square(146.2, -18.2)},
    ]
    # By air: these regions lie partly on land near Ingham (tests/app/test_water.py draws at sea).
    return {"type": "FeatureCollection", "features": feats + list(extra), "depot": list(depot), "travel": "air"}


def post_drawing(c: httpx.Client, data: dict, budgets=("", ""), robots: int = 2, **form) -> httpx.Response:
    body = {"geojson": json.dumps(data), "robots": str(robots), "questions": "3", "user_model": "noisy", **form}
    return c.post("/draw", data={**body, "budget_km": list(budgets)})


def scenario_count(srv: InProcessServer) -> int:
    """Every scenario stored (the admin's list: a drawing is its browser's own)."""
    return len(srv.client(ADMIN_TOKEN).get("/api/v1/admin/scenarios").json())


def test_a_drawn_mixed_fleet_is_planned_from_each_robots_own_start(app_server: InProcessServer) -> None:
    c = app_server.client()
    start2, end2 = (146.4, -18.1), (146.35, -17.85)
    data = drawing(role(146.0, -18.0, "depot", 1), role(*start2, "start", 2), role(*end2, "end", 2))
    r = post_drawing(c, data, budgets=("120", "150"), name="My banks")
    assert r.status_code == 303, r.text
    url = r.headers["location"]
    assert "Question 1 of 3" in c.get(url).text
    tours = c.get(url + "/download/tours.geojson").json()
    lines = {f["properties"]["robot"]: f for f in tours["features"] if f["properties"]["kind"] == "tour"}
    assert lines[1]["geometry"]["coordinates"][0] == lines[1]["geometry"]["coordinates"][-1] == [146.0, -18.0]
    assert lines[2]["geometry"]["coordinates"][0] == list(start2) and lines[2]["geometry"]["coordinates"][-1] == list(
        end2
    )
    assert [lines[k]["properties"]["budget_m"] for k in (1, 2)] == [120_000.0, 150_000.0]
    depots = [f for f in tours["features"] if f["properties"]["kind"] == "depot"]
    assert sorted(f["properties"]["name"] for f in depots) == ["End R2", "Start R1; End R1", "Start R2"]
    # stored like an upload, downloadable as the GeoJSON it was drawn as, and uploading that rebuilds it
    listed = c.get("/api/v1/scenarios").json()
    row = next(s for s in listed if s["name"] == "My banks")
    assert row["kind"] == "upload" and row["regions"] == 2 and row["depot"] == [146.0, -18.0]
    got = c.get(url + "/download/scenario.geojson")
    assert got.status_code == 200 and "attachment" in got.headers["content-disposition"]
    again = got.json()
    assert again == c.get(f"/api/v1/scenarios/{row['id']}/geojson").json()
    assert [f["properties"] for f in again["features"][2:]] == [
        {"role": "depot", "robot": 1},
        {"role": "start", "robot": 2},
        {"role": "end", "robot": 2},
    ]
    reupload = c.post("/api/v1/scenarios", json=again)
    assert reupload.status_code == 201, reupload.text
    a = c.get(f"/api/v1/scenarios/{row['id']}").json()
    b = c.get(f"/api/v1/scenarios/{reupload.json()['id']}").json()
    assert a["points"] == b["points"]
    assert a["starts"] == [[146.0, -18.0], list(start2)] and a["ends"] == [[146.0, -18.0], list(end2)]
    # a script rebuilds the mixed fleet from the published scenario: the same tour lengths as the server's
    local = scenario_from_api(a, [120_000.0, 150_000.0])
    for k in (1, 2):
        got = tour_length(local, np.array(lines[k]["properties"]["vertices"], dtype=int), k - 1)
        assert got == pytest.approx(lines[k]["properties"]["length_m"], abs=0.1)
    # a session on it has the drawing's fleet: two robots, not three
    r = c.post("/api/v1/sessions", json={"scenario_id": row["id"], "robots": 3})
    assert r.status_code == 422 and "plan it with 2 robots, not 3" in r.json()["detail"]


@pytest.mark.parametrize(
    ("data", "budgets", "message"),
    [
        ({"type": "FeatureCollection", "features": [], "depot": [146.0, -18.0]}, ("",), "draw at least one region"),
        (
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"name": "Bow tie"},
                        "geometry": {
                            "type": "Polygon",
                            "coordinates": [[[146, -18], [146.1, -17.9], [146.1, -18], [146, -17.9], [146, -18]]],
                        },
                    }
                ],
                "depot": [146.0, -18.0],
            },
            ("",),
            "region 'Bow tie' crosses itself",
        ),
        ({**drawing(), "depot": None}, ("",), "place the depot"),
        (drawing(depot=(150.0, -25.0)), ("5",), "no robot can reach any observation point"),
        (drawing(), ("abc",), "robot 1: the budget must be a number of km"),
    ],
)
def test_bad_drawings_are_refused_on_the_page_and_store_nothing(
    app_server: InProcessServer, data, budgets, message
) -> None:
    c = app_server.client()
    before = scenario_count(app_server)
    r = post_drawing(c, data, budgets=budgets, robots=len(budgets))
    assert r.status_code in (413, 422), r.text
    assert 'data-testid="draw-error"' in r.text and message in html.unescape(r.text)
    assert "Authorization" not in r.text  # a page for a person
    assert scenario_count(app_server) == before
    # the drawing comes back to be corrected
    assert 'data-initial="' in r.text and "depot" in re.search(r'data-initial="([^"]*)"', r.text).group(1)


def test_the_result_page_lists_every_robots_stops_with_distances(app_server: InProcessServer) -> None:
    c = app_server.client()
    up = c.post("/api/v1/scenarios", json=small_upload("Plan reef"))
    assert up.status_code == 201
    c.cookies.set("tourpref_owner", up.json()["owner_token"])  # the upload's owner, as this browser
    r = c.post("/start", data={"scenario_id": up.json()["id"], "robots": "2", "questions": "2", "user_model": "noisy"})
    url = r.headers["location"]
    html = c.get(url + "/result").text
    assert 'data-testid="field-plan"' in html and "/static/plan.css" in html
    tours = c.get(url + "/download/tours.geojson").json()
    for line in (f for f in tours["features"] if f["properties"]["kind"] == "tour"):
        k = line["properties"]["robot"]
        table = re.search(rf'data-testid="waypoints-{k}">(.*?)</table>', html, re.S).group(1)
        rows = [re.findall(r"<td>(.*?)</td>", tr) for tr in re.findall(r"<tr><td>.*?</tr>", table, re.S)]
        coords = [line["geometry"]["coordinates"][i] for i in line["properties"]["stops"]]
        assert len(rows) == len(coords)  # start, every visit, end
        got = [float(x) for r in rows for x in r[2:4]]
        assert got == pytest.approx([x for xy in coords for x in xy], abs=1e-5)
        assert rows[0][0] == "Start" and rows[-1][0] == "End" and rows[0][4] == "0.00"
        legs = [float(r[4]) for r in rows]
        totals = [float(r[5]) for r in rows]
        assert totals[-1] == pytest.approx(sum(legs), abs=0.02)
        assert totals[-1] == pytest.approx(line["properties"]["length_m"] / 1000, abs=0.01)


def test_a_drawing_by_water_says_on_its_first_question_what_was_moved(app_server: InProcessServer) -> None:
    """The depot clicked on the quay in Cairns is moved into the harbour, and the first question says so."""
    c = app_server.client()

    def box(x0: float, y0: float, x1: float, y1: float) -> dict:
        return {"type": "Polygon", "coordinates": [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]}

    data = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "Fitzroy north"},
                "geometry": box(145.99, -16.90, 146.03, -16.87),
            },
            {
                "type": "Feature",
                "properties": {"name": "Fitzroy south"},
                "geometry": box(145.98, -16.96, 146.02, -16.93),
            },
            {
                "type": "Feature",
                "properties": {"name": "Green Island"},
                "geometry": box(145.95, -16.78, 145.99, -16.74),
            },
        ],
        "depot": [145.7806, -16.9211],
    }
    r = post_drawing(c, data, budgets=("",), robots=1, travel="water")
    assert r.status_code == 303, r.text
    page = c.get(r.headers["location"])
    assert page.status_code == 200 and "Question 1 of 3" in page.text
    placed = re.search(r'data-testid="placed">(.*?)</p>', page.text, re.S).group(1)
    assert html.unescape(placed).startswith("The depot was on land or nearer the shore than 100 m and was moved")
