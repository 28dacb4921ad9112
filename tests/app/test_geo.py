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
