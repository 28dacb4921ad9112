"""app/geo.py: the one conversion of core tours to GeoJSON, GPX and CSV."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from shapely.geometry import shape

from app import geo
from core import scenario as S
from core.features import features, tour_lengths
from core.geography.sphere import DRAW_STEP_M
from core.io import geojson as G
from core.planning import solve
from core.scenario import haversine

NS = {"g": "http://www.topografix.com/GPX/1/1"}


@pytest.fixture(scope="module")
def scen() -> S.Scenario:
    return G.demo(robots=2)


@pytest.fixture(scope="module")
def tours(scen):
    return solve(scen, np.ones(scen.n_features), solver="greedy").tours


def test_tours_geojson_round_trip_and_lengths(scen, tours) -> None:
    fc = json.loads(json.dumps(geo.tours_geojson(scen, tours)))  # as a client reads it
    lines = [f for f in fc["features"] if f["properties"]["kind"] == "tour"]
    assert [f["properties"]["robot"] for f in lines] == [1, 2]
    assert [f["properties"]["vertices"] for f in lines] == [list(map(int, t)) for t in tours]
    for f, t, length in zip(lines, tours, tour_lengths(scen, tours), strict=True):
        line = shape(f["geometry"])
        assert line.geom_type == "LineString" and line.is_valid
        coords = np.asarray(line.coords)
        stops = f["properties"]["stops"]
        assert stops[0] == 0 and stops[-1] == len(coords) - 1
        assert np.allclose(coords[0], scen.starts[0]) and np.allclose(coords[-1], scen.ends[0])
        assert np.allclose(coords[stops[1:-1]], scen.points[t])
        assert f["properties"]["length_m"] == pytest.approx(length, abs=0.05)
        # Drawn along each leg's great circle: the line is as long as the tour.
        assert haversine(coords[:-1], coords[1:]).sum() == pytest.approx(length, abs=1.0)
        assert [scen.point_region[v] for v in t] == f["properties"]["regions"]
    (depot,) = [f for f in fc["features"] if f["properties"]["kind"] == "depot"]
    assert shape(depot["geometry"]).geom_type == "Point"
    assert depot["geometry"]["coordinates"] == scen.starts[0].tolist()
    assert len({f["properties"]["colour"] for f in lines}) == 2


def test_visits_and_features_follow_core(scen, tours) -> None:
    visits = geo.visits_per_region(scen, tours)
    psi = np.bincount(scen.point_region[np.concatenate(tours)], minlength=scen.n_regions)
    assert [v["visits"] for v in visits] == psi.tolist()
    phi = features(scen, tours)
    fl = geo.feature_list(scen, phi)
    assert [f["value"] for f in fl] == phi.tolist()
    assert [(f["region"], f["gamma"]) for f in fl] == scen.feature_labels()


def test_weights_csv(scen) -> None:
    w = np.random.default_rng(0).dirichlet(np.ones(scen.n_features))
    rows = list(csv.DictReader(io.StringIO(geo.weights_csv(scen, w))))
    assert len(rows) == scen.n_features
    assert [float(r["weight"]) for r in rows] == pytest.approx(w.tolist(), rel=1e-9)


def test_gpx_waypoints_routes_and_escaping(scen, tours) -> None:
    text = geo.tours_gpx(scen, tours, "Survey <A&B>")
    root = ET.fromstring(text)  # well-formed despite the <, & in the name
    assert root.find("g:metadata/g:name", NS).text == "Survey <A&B>"
    wpts = root.findall("g:wpt", NS)
    assert len(wpts) == 1 + sum(len(t) for t in tours)
    first = wpts[1]
    v = int(tours[0][0])
    assert float(first.get("lon")) == pytest.approx(scen.points[v, 0], abs=1e-7)
    assert float(first.get("lat")) == pytest.approx(scen.points[v, 1], abs=1e-7)
    assert first.find("g:desc", NS).text == scen.regions[scen.point_region[v]].name
    rtes = root.findall("g:rte", NS)
    stops = [[p for p in r.findall("g:rtept", NS) if p.find("g:type", NS).text == "stop"] for r in rtes]
    assert [len(s) for s in stops] == [len(t) + 2 for t in tours]
    for k, (r, t) in enumerate(zip(stops, tours, strict=True)):
        got = np.array([[float(p.get("lon")), float(p.get("lat"))] for p in r[1:-1]])
        assert np.allclose(got, scen.points[t], atol=1e-7)
        assert [p.find("g:name", NS).text for p in r[1:-1]] == [f"R{k + 1}-{j + 1:02d}" for j in range(len(t))]
    # Between the stops, points along each great circle: the route is no longer than the tour, to a metre.
    for r, length in zip(rtes, tour_lengths(scen, tours), strict=True):
        line = np.array([[float(p.get("lon")), float(p.get("lat"))] for p in r.findall("g:rtept", NS)])
        assert haversine(line[:-1], line[1:]).sum() == pytest.approx(length, abs=1.0)


def test_a_mixed_fleet_exports_each_robots_start_and_end(scen) -> None:
    """Robot 1 at the demo's depot, robot 2 from a ship to a second harbour: a Point per distinct start or end
    naming its robots, every line and GPX route from the robot's own start to its own end, the waypoint table's
    distances summing to the tour lengths."""
    depot = scen.starts[0].tolist()
    ship, harbour = [146.2, -17.2], [145.8, -16.6]
    mixed = S.build(
        "mixed", scen.regions, scen.points, scen.point_region, [depot, ship], end=[depot, harbour], robots=2, budget=3e5
    )
    tours = solve(mixed, np.ones(mixed.n_features), solver="greedy").tours
    assert all(len(t) for t in tours)
    fc = geo.tours_geojson(mixed, tours)
    points = {
        f["properties"]["name"]: f["geometry"]["coordinates"]
        for f in fc["features"]
        if f["properties"]["kind"] == "depot"
    }
    assert points == {"Start R1; End R1": depot, "Start R2": ship, "End R2": harbour}
    lines = [f["geometry"]["coordinates"] for f in fc["features"] if f["properties"]["kind"] == "tour"]
    assert [(c[0], c[-1]) for c in lines] == [(depot, depot), (ship, harbour)]
    gpx = ET.fromstring(geo.tours_gpx(mixed, tours, "mixed"))
    routes = gpx.findall("g:rte", NS)
    ends = [(r.findall("g:rtept", NS)[0], r.findall("g:rtept", NS)[-1]) for r in routes]
    assert [(a.findtext("g:name", namespaces=NS), b.findtext("g:name", namespaces=NS)) for a, b in ends] == [
        ("Start R1", "End R1"),
        ("Start R2", "End R2"),
    ]
    assert [float(ends[1][0].get("lon")), float(ends[1][0].get("lat"))] == pytest.approx(ship)
    table = geo.waypoints(mixed, tours)
    for k, stops in enumerate(table):
        assert [s["stop"] for s in (stops[0], stops[-1])] == ["Start", "End"] and len(stops) == len(tours[k]) + 2
        assert stops[-1]["total_km"] == pytest.approx(tour_lengths(mixed, tours)[k] / 1000, abs=0.01)
        assert sum(s["leg_km"] for s in stops) == pytest.approx(stops[-1]["total_km"], abs=0.01 * len(stops))


def test_gpx_parsed_by_gpxpy_has_each_robots_stops_in_order_and_the_stops_as_waypoints(scen, tours) -> None:
    """What a GPX reader nobody here wrote sees: one route per robot, its points typed stop (named, in the
    plan's order, from the robot's start to its end) or via, and a waypoint per visited vertex."""
    import gpxpy

    gpx = gpxpy.parse(geo.tours_gpx(scen, tours, "plan"))
    assert gpx.version == "1.1" and [r.name for r in gpx.routes] == ["Robot 1", "Robot 2"]
    for k, (route, t) in enumerate(zip(gpx.routes, tours, strict=True)):
        assert {p.type for p in route.points} == {"stop", "via"} or all(p.type == "stop" for p in route.points)
        stops = [p for p in route.points if p.type == "stop"]
        want = np.vstack([scen.starts[k], scen.points[t], scen.ends[k]])
        assert np.allclose([[p.longitude, p.latitude] for p in stops], want, atol=1e-7)
        assert [p.name for p in stops[1:-1]] == [f"R{k + 1}-{j + 1:02d}" for j in range(len(t))]
        assert all(p.name == "via" for p in route.points if p.type == "via")
        assert [(p.longitude, p.latitude) for p in route.points] == [
            (pytest.approx(p.lon, abs=1e-7), pytest.approx(p.lat, abs=1e-7)) for p in geo.route_points(scen, k, t)
        ]
    named = {w.name: (w.longitude, w.latitude) for w in gpx.waypoints}
    for k, t in enumerate(tours):
        for j, v in enumerate(t):
            assert named[f"R{k + 1}-{j + 1:02d}"] == (
                pytest.approx(scen.points[v, 0]),
                pytest.approx(scen.points[v, 1]),
            )


@pytest.fixture(scope="module")
def water() -> S.Scenario:
    """The demo by water: its routes turn round the islands and the coast."""
    return G.demo(robots=2, travel="water")


def _mission_path(scen: S.Scenario, k: int, t) -> list[geo.RoutePoint]:
    """The mission's waypoints as the plan gives them: every route point after the start."""
    return geo.route_points(scen, k, t)[1:]


def test_mavlink_waypoint_files_load_in_pymavlink_with_the_plans_path(scen, tours, tmp_path) -> None:
    """Each robot's QGC WPL 110 file, loaded by pymavlink's own loader: home at the robot's start, then one
    MAV_CMD_NAV_WAYPOINT per route point in order (via points included, the end last), frame 3, altitude 0."""
    from pymavlink import mavwp

    for k, t in enumerate(tours):
        text = geo.mission_waypoints(scen, tours, k + 1)
        assert text.startswith("QGC WPL 110\n") and all(len(r.split("\t")) == 12 for r in text.splitlines()[1:])
        path = tmp_path / f"robot-{k + 1}.waypoints"
        path.write_text(text)
        loader = mavwp.MAVWPLoader()
        want = _mission_path(scen, k, t)
        assert loader.load(str(path)) == 1 + len(want)
        home = loader.wp(0)
        assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
        assert (home.x, home.y) == (
            pytest.approx(scen.starts[k][1], abs=1e-7),
            pytest.approx(scen.starts[k][0], abs=1e-7),
        )
        got = [loader.wp(i) for i in range(1, loader.count())]
        assert [w.seq for w in got] == list(range(1, len(want) + 1))
        assert all((w.command, w.frame, w.current, w.autocontinue, w.z) == (16, 3, 0, 1, 0) for w in got)
        assert np.allclose([[w.y, w.x] for w in got], [[p.lon, p.lat] for p in want], atol=1e-7)
        assert (got[-1].y, got[-1].x) == (
            pytest.approx(scen.ends[k][0], abs=1e-7),
            pytest.approx(scen.ends[k][1], abs=1e-7),
        )
        # The plan's stops are among the waypoints, in the plan's order.
        stops = [i for i, p in enumerate(want) if p.kind == "stop"]
        assert np.allclose([[got[i].y, got[i].x] for i in stops], np.vstack([scen.points[t], scen.ends[k]]), atol=1e-7)


#: QGroundControl's plan file as its documentation describes it (the keys and types this app writes).
QGC_PLAN_SCHEMA = {
    "type": "object",
    "required": ["fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"],
    "properties": {
        "fileType": {"const": "Plan"},
        "version": {"const": 1},
        "groundStation": {"type": "string"},
        "mission": {
            "type": "object",
            "required": [
                "version",
                "firmwareType",
                "vehicleType",
                "cruiseSpeed",
                "hoverSpeed",
                "plannedHomePosition",
                "items",
            ],
            "properties": {
                "version": {"const": 2},
                "firmwareType": {"type": "integer"},
                "vehicleType": {"type": "integer"},
                "cruiseSpeed": {"type": "number", "exclusiveMinimum": 0},
                "hoverSpeed": {"type": "number", "minimum": 0},
                "plannedHomePosition": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
                "items": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "required": ["type", "command", "frame", "params", "autoContinue", "doJumpId"],
                        "properties": {
                            "type": {"const": "SimpleItem"},
                            "command": {"type": "integer"},
                            "frame": {"type": "integer"},
                            "params": {
                                "type": "array",
                                "minItems": 7,
                                "maxItems": 7,
                                "items": {"type": ["number", "null"]},
                            },
                            "autoContinue": {"type": "boolean"},
                            "doJumpId": {"type": "integer", "minimum": 1},
                        },
                    },
                },
            },
        },
        "geoFence": {
            "type": "object",
            "required": ["version", "circles", "polygons"],
            "properties": {"version": {"const": 2}, "circles": {"type": "array"}, "polygons": {"type": "array"}},
        },
        "rallyPoints": {
            "type": "object",
            "required": ["version", "points"],
            "properties": {"version": {"const": 2}, "points": {"type": "array"}},
        },
    },
}


def test_qgc_plans_match_qgroundcontrols_format_and_the_plans_path(scen, tours) -> None:
    import jsonschema

    for k, t in enumerate(tours):
        plan = json.loads(json.dumps(geo.mission_plan(scen, tours, k + 1)))  # as QGroundControl reads it
        jsonschema.validate(plan, QGC_PLAN_SCHEMA)
        mission = plan["mission"]
        assert (plan["groundStation"], mission["firmwareType"], mission["vehicleType"]) == ("QGroundControl", 3, 11)
        assert mission["plannedHomePosition"] == [pytest.approx(scen.starts[k][1]), pytest.approx(scen.starts[k][0]), 0]
        items = mission["items"]
        want = _mission_path(scen, k, t)
        assert [i["doJumpId"] for i in items] == list(range(1, len(want) + 1))
        assert all((i["command"], i["frame"], i["autoContinue"], i["params"][6]) == (16, 3, True, 0) for i in items)
        assert np.allclose([[i["params"][5], i["params"][4]] for i in items], [[p.lon, p.lat] for p in want], atol=1e-7)


def test_missions_keep_the_water_routes_turn_points(water) -> None:
    """Where land blocks a leg the route goes round it: every turn point is a waypoint, no straight leg between
    two consecutive waypoints is longer than the densified step, and the mission is as long as the tour."""
    tours = solve(water, np.ones(water.n_features), solver="greedy").tours
    n_turns = 0
    for k, t in enumerate(tours):
        home, items = geo.mission_items(water, tours, k + 1)
        line = np.array([[home.lon, home.lat], *[[p.lon, p.lat] for p in items]])
        legs = haversine(line[:-1], line[1:])
        assert legs.max() <= DRAW_STEP_M + 1.0
        assert legs.sum() == pytest.approx(tour_lengths(water, tours)[k], abs=1.0)
        nodes = geo.route_nodes(water, k, t)
        for a, b in zip(nodes[:-1], nodes[1:], strict=True):
            for q in water.path([a, b])[1:-1]:  # a turn point round land
                assert np.abs(line - q).sum(axis=1).min() < 1e-9
                n_turns += 1
    assert n_turns > 0  # the demo's routes by water do turn round land
