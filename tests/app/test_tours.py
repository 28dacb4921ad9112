"""``GET /api/v1/sessions/{id}/tours``: the current best tours as GeoJSON or GPX 1.1, or one robot's mission for
its autopilot (QGC WPL 110, QGroundControl plan), the app in process (``tests.inprocess``: what the files hold
is the app's, no server behaviour is at stake)."""

from __future__ import annotations

import json

import gpxpy
import httpx
import jsonschema
import pytest
from pymavlink import mavwp

from app.routes.pages import SESSION_COOKIE
from tests.inprocess import InProcessServer

from .test_api import new_session
from .test_geo import QGC_PLAN_SCHEMA

TOURS = "/api/v1/sessions/{}/tours"


@pytest.fixture(scope="module")
def server(module_app_server: InProcessServer) -> InProcessServer:
    """This module's app: in process."""
    return module_app_server


@pytest.fixture(scope="module")
def answered(server: InProcessServer) -> tuple[dict, httpx.Client]:
    """A 2-robot session with one answer recorded, so its best tours come from the learner, not the start."""
    created, client = new_session(server, robots=2, questions=3)
    sid = created["id"]
    q = client.get(f"/api/v1/sessions/{sid}/query").json()
    r = client.post(f"/api/v1/sessions/{sid}/answers", json={"query_id": q["query_id"], "choice": "B"})
    assert r.status_code == 201, r.text
    return created, client


def lines_of(fc: dict) -> list[dict]:
    return [f for f in fc["features"] if f["geometry"]["type"] == "LineString"]


def test_geojson_has_a_line_per_robot_from_the_depot_and_back(server: InProcessServer, answered) -> None:
    created, client = answered
    sid = created["id"]
    r = client.get(TOURS.format(sid), params={"format": "geojson"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/geo+json"
    fc = r.json()
    assert fc["type"] == "FeatureCollection"
    depot = server.client().get(f"/api/v1/scenarios/{created['scenario_id']}").json()["depot"]
    lines = lines_of(fc)
    assert [f["properties"]["robot"] for f in lines] == [1, 2]
    for f in lines:
        coords = f["geometry"]["coordinates"]
        assert coords[0] == coords[-1] == depot
        assert len(f["properties"]["stops"]) == len(f["properties"]["vertices"]) + 2  # the stops among the points
    assert [f["geometry"] for f in fc["features"] if f["properties"]["kind"] == "depot"] == [
        {"type": "Point", "coordinates": depot}
    ]
    # The tours the result shows (T_curr), with the scenario's attribution; GeoJSON is what no format gets.
    result = client.get(f"/api/v1/sessions/{sid}/result").json()
    assert fc == {**result["tours"], "attribution": result["attribution"]} and fc["attribution"]
    assert client.get(TOURS.format(sid)).content == r.content
    # One implementation: the result page's download (cookie instead of bearer token) is the same file.
    page = server.get(f"/s/{sid}/download/tours.geojson", cookies={SESSION_COOKIE: created["token"]})
    assert page.status_code == 200 and page.content == r.content
    assert page.headers["content-type"] == r.headers["content-type"]


def test_gpx_has_one_route_per_robot_with_the_same_points(server: InProcessServer, answered) -> None:
    created, client = answered
    sid = created["id"]
    r = client.get(TOURS.format(sid), params={"format": "gpx"})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/gpx+xml"
    gpx = gpxpy.parse(r.text)
    assert gpx.version == "1.1" and gpx.creator == "TourPref"
    lines = lines_of(client.get(TOURS.format(sid), params={"format": "geojson"}).json())
    assert len(gpx.routes) == len(lines) == 2
    for route, line in zip(gpx.routes, lines, strict=True):
        assert route.name == f"Robot {line['properties']['robot']}"
        got = [(p.longitude, p.latitude) for p in route.points]
        want = line["geometry"]["coordinates"]
        assert len(got) == len(want)
        for (lon, lat), (lon2, lat2) in zip(got, want, strict=True):
            assert lon == pytest.approx(lon2, abs=1e-7) and lat == pytest.approx(lat2, abs=1e-7)
    assert len(gpx.waypoints) == 1 + sum(len(line["properties"]["vertices"]) for line in lines)  # + the depot
    page = server.get(f"/s/{sid}/download/tours.gpx", cookies={SESSION_COOKIE: created["token"]})
    assert page.status_code == 200 and page.content == r.content


def test_tours_need_the_sessions_token_like_every_session_route(server: InProcessServer, answered) -> None:
    created, client = answered
    sid = created["id"]
    for fmt in ("geojson", "gpx"):
        none = server.client().get(TOURS.format(sid), params={"format": fmt})
        assert none.status_code == 401 and none.headers["www-authenticate"] == "Bearer"
        assert none.json() == server.client().get(f"/api/v1/sessions/{sid}").json()  # the same 401 body
        other, other_client = new_session(server, robots=1, questions=1)
        wrong = other_client.get(TOURS.format(sid), params={"format": fmt})
        unknown = client.get(TOURS.format("f" * 16), params={"format": fmt})
        assert wrong.status_code == unknown.status_code == 404
        assert wrong.json() == unknown.json() == other_client.get(f"/api/v1/sessions/{sid}").json()


def test_a_bad_format_is_a_422_naming_it(answered) -> None:
    created, client = answered
    for fmt in ("kml", "GPX", ""):
        r = client.get(TOURS.format(created["id"]), params={"format": fmt})
        assert r.status_code == 422, r.text
        body = r.json()
        (err,) = body["errors"]
        assert err["loc"] == ["query", "format"] and "geojson" in err["msg"] and "mavlink" in err["msg"]
        assert body["detail"].startswith("query.format:")


def test_openapi_documents_both_media_types_and_the_errors(server: InProcessServer) -> None:
    op = server.client().get("/openapi.json").json()["paths"]["/api/v1/sessions/{session_id}/tours"]["get"]
    assert set(op["responses"]["200"]["content"]) == {
        "application/geo+json",
        "application/gpx+xml",
        "text/plain",
        "application/json",
    }
    assert {"401", "404", "422"} <= set(op["responses"])
    assert op["responses"]["401"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/Error"}
    (fmt,) = [p for p in op["parameters"] if p["name"] == "format"]
    assert fmt["schema"]["enum"] == ["geojson", "gpx", "mavlink", "qgc-plan"]
    (robot,) = [p for p in op["parameters"] if p["name"] == "robot"]
    assert robot["required"] is False and "mission" in robot["description"]


def test_each_robots_mission_loads_in_pymavlink_and_follows_its_route(
    server: InProcessServer, answered, tmp_path
) -> None:
    """format=mavlink&robot=K: robot K's waypoint file, read by pymavlink's loader: home at the depot, then the
    GPX route's points after its start (stops and via points), in order, the last one back at the depot."""
    created, client = answered
    sid = created["id"]
    gpx = gpxpy.parse(client.get(TOURS.format(sid), params={"format": "gpx"}).text)
    for k, route in enumerate(gpx.routes, start=1):
        r = client.get(TOURS.format(sid), params={"format": "mavlink", "robot": k})
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "text/plain; charset=utf-8"
        assert r.headers["content-disposition"] == f'attachment; filename="tourpref-{sid}-robot-{k}.waypoints"'
        path = tmp_path / f"robot-{k}.waypoints"
        path.write_bytes(r.content)
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == len(route.points)  # home + every point after the start
        got = [loader.wp(i) for i in range(loader.count())]
        for w, p in zip(got, route.points, strict=True):
            assert w.x == pytest.approx(p.latitude, abs=1e-7) and w.y == pytest.approx(p.longitude, abs=1e-7)
        assert [w.command for w in got] == [16] * len(got) and [w.frame for w in got[1:]] == [3] * (len(got) - 1)
        page = server.get(f"/s/{sid}/download/robot-{k}.waypoints", cookies={SESSION_COOKIE: created["token"]})
        assert page.status_code == 200 and page.content == r.content


def test_each_robots_qgc_plan_matches_the_format_and_its_route(server: InProcessServer, answered) -> None:
    created, client = answered
    sid = created["id"]
    gpx = gpxpy.parse(client.get(TOURS.format(sid), params={"format": "gpx"}).text)
    for k, route in enumerate(gpx.routes, start=1):
        r = client.get(TOURS.format(sid), params={"format": "qgc-plan", "robot": k})
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "application/json"
        assert r.headers["content-disposition"] == f'attachment; filename="tourpref-{sid}-robot-{k}.plan"'
        plan = r.json()
        jsonschema.validate(plan, QGC_PLAN_SCHEMA)
        home, *rest = route.points
        assert plan["mission"]["plannedHomePosition"][:2] == [
            pytest.approx(home.latitude, abs=1e-7),
            pytest.approx(home.longitude, abs=1e-7),
        ]
        items = plan["mission"]["items"]
        assert len(items) == len(rest)
        for item, p in zip(items, rest, strict=True):
            assert item["params"][4:6] == [pytest.approx(p.latitude, abs=1e-7), pytest.approx(p.longitude, abs=1e-7)]
        page = server.get(f"/s/{sid}/download/robot-{k}.plan", cookies={SESSION_COOKIE: created["token"]})
        assert page.status_code == 200 and json.loads(page.content) == plan


@pytest.mark.parametrize(
    ("params", "status", "said"),
    [
        ({"format": "mavlink"}, 422, "robot is missing"),
        ({"format": "qgc-plan", "robot": 3}, 422, "robot must be 1..2"),
        ({"format": "mavlink", "robot": 0}, 422, "greater than or equal to 1"),
        ({"format": "mavlink", "robot": "one"}, 422, "integer"),
        ({"format": "gpx", "robot": 1}, 422, "robot applies only to the missions"),
    ],
)
def test_a_missing_or_wrong_robot_is_a_422_naming_it(answered, params, status, said) -> None:
    created, client = answered
    r = client.get(TOURS.format(created["id"]), params=params)
    assert r.status_code == status, r.text
    assert "robot" in r.json()["detail"] and said in r.json()["detail"]


def test_the_result_page_links_each_robots_missions(server: InProcessServer, answered) -> None:
    created, _ = answered
    sid = created["id"]
    page = server.get(f"/s/{sid}/result", cookies={SESSION_COOKIE: created["token"]}).text
    for k in (1, 2):
        for ext in ("waypoints", "plan"):
            assert f'href="/s/{sid}/download/robot-{k}.{ext}"' in page
    cookies = {SESSION_COOKIE: created["token"]}
    assert server.get(f"/s/{sid}/download/robot-3.plan", cookies=cookies).status_code == 422
    assert server.get(f"/s/{sid}/download/robot-x.plan", cookies=cookies).status_code == 404


def test_the_printed_plan_has_the_date_scenario_fleet_top_regions_and_a_map(server: InProcessServer, answered) -> None:
    """Above the waypoint tables, for print: today's date, the scenario, each robot's budget, the regions by
    learned importance (the result's, most important first) and the tours on a static SVG map."""
    import datetime
    import re
    import xml.etree.ElementTree as ET

    created, client = answered
    sid = created["id"]
    page = server.get(f"/s/{sid}/result", cookies={SESSION_COOKIE: created["token"]}).text
    head = page[page.index('data-testid="plan-head"') :]
    assert f'data-testid="plan-date">{datetime.date.today().isoformat()}<' in head
    result = client.get(f"/api/v1/sessions/{sid}/result").json()
    scenario = server.client().get(f"/api/v1/scenarios/{created['scenario_id']}").json()
    assert re.search(r'data-testid="plan-scenario">\s*' + re.escape(scenario["name"]), head)
    fleet = re.search(r'data-testid="plan-fleet">(.*?)</dd>', head, re.S).group(1)
    assert fleet.startswith("2 robots:")
    for k, budget in enumerate(result["budgets_m"], start=1):
        assert f"R{k} {budget / 1000:.1f} km budget" in fleet
    top = re.search(r'data-testid="plan-top-regions">(.*?)</dd>', head, re.S).group(1)
    ranked = sorted(result["importance"], key=lambda r: -r["importance"])[:5]
    assert re.findall(r"\d\. ([^(]+) \(", top) == [r["region"] for r in ranked]
    svg = head[head.index("<svg") : head.index("</svg>") + 6]
    root = ET.fromstring(svg)  # well-formed, standalone SVG
    ns = {"s": "http://www.w3.org/2000/svg"}
    lines = root.findall("s:polyline", ns)
    assert sorted(line.get("stroke") for line in lines) == sorted(
        f["properties"]["colour"] for f in result["tours"]["features"] if f["properties"]["kind"] == "tour"
    )
    assert root.find("s:path", ns) is not None  # land and regions
    assert "<script" not in svg
