"""``GET /api/v1/sessions/{id}/tours``: the current best tours as GeoJSON or GPX 1.1, the app in process
(``tests.inprocess``: what the files hold is the app's, no server behaviour is at stake)."""

from __future__ import annotations

import gpxpy
import httpx
import pytest

from app.routes.pages import SESSION_COOKIE
from tests.inprocess import InProcessServer

from .test_api import new_session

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
        assert err["loc"] == ["query", "format"] and "geojson" in err["msg"] and "gpx" in err["msg"]
        assert body["detail"].startswith("query.format:")


def test_openapi_documents_both_media_types_and_the_errors(server: InProcessServer) -> None:
    op = server.client().get("/openapi.json").json()["paths"]["/api/v1/sessions/{session_id}/tours"]["get"]
    assert set(op["responses"]["200"]["content"]) == {"application/geo+json", "application/gpx+xml"}
    assert {"401", "404", "422"} <= set(op["responses"])
    assert op["responses"]["401"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/Error"}
    (fmt,) = [p for p in op["parameters"] if p["name"] == "format"]
    assert fmt["schema"]["enum"] == ["geojson", "gpx"]
