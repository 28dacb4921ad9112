"""GeoJSON scenarios: loading, vertex placement, repair of invalid polygons, the built-in GBR and demo scenarios."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, shape

from core.io import geojson as G
from core.scenario import ScenarioError

from ..conftest import GREEN_ZONES, needs_green_zones


def square(lon: float, lat: float, half: float = 0.01) -> dict:
    ring = [
        [lon - half, lat - half],
        [lon + half, lat - half],
        [lon + half, lat + half],
        [lon - half, lat + half],
        [lon - half, lat - half],
    ]
    return {"type": "Polygon", "coordinates": [ring]}


def collection(*geoms: dict, names: list[str] | None = None) -> dict:
    feats = []
    for i, g in enumerate(geoms):
        feats.append(
            {
                "type": "Feature",
                "properties": {"name": (names or [f"r{j}" for j in range(len(geoms))])[i]},
                "geometry": g,
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def test_vertices_lie_inside_their_polygons_and_counts_are_in_range():
    fc = collection(
        square(146.0, -18.0),
        square(146.2, -18.1, 0.05),
        {
            "type": "MultiPolygon",
            "coordinates": [square(146.5, -18.5)["coordinates"], square(146.6, -18.5)["coordinates"]],
        },
    )
    for seed in range(10):
        regions, pts, owner = G.load_regions(fc, seed=seed)
        counts = np.bincount(owner, minlength=3)
        assert np.all((counts >= 1) & (counts <= 5))
        for i, r in enumerate(regions):
            geom = shape(r.geometry)
            assert all(geom.contains(Point(*p)) for p in pts[owner == i])


def test_placement_is_reproducible_from_the_seed_and_varies_with_it():
    fc = collection(square(146.0, -18.0, 0.2))
    a = G.load_regions(fc, seed=3)[1]
    b = G.load_regions(fc, seed=3)[1]
    c = G.load_regions(fc, seed=4)[1]
    assert np.array_equal(a, b)
    assert not (a.shape == c.shape and np.array_equal(a, c))


def test_point_features_give_one_vertex_at_the_point():
    fc = collection(
        {"type": "Point", "coordinates": [146.1, -18.2]},
        {"type": "MultiPoint", "coordinates": [[146.2, -18.2], [146.3, -18.3]]},
    )
    regions, pts, owner = G.load_regions(fc)
    assert owner.tolist() == [0, 1, 1]
    assert np.allclose(pts, [[146.1, -18.2], [146.2, -18.2], [146.3, -18.3]])


def test_altitudes_are_ignored_even_when_a_geometry_mixes_2_and_3_number_positions():
    flat = [[146.0, -18.0], [146.1, -18.0], [146.1, -18.1], [146.0, -18.1], [146.0, -18.0]]
    mixed = [p + [12.5] if i % 2 else p for i, p in enumerate(flat)]
    points = {"type": "MultiPoint", "coordinates": [[146.2, -18.2, 3.0], [146.3, -18.3]]}
    want = G.load_regions(
        collection(
            {"type": "Polygon", "coordinates": [flat]},
            {"type": "MultiPoint", "coordinates": [[146.2, -18.2], [146.3, -18.3]]},
        )
    )
    got = G.load_regions(collection({"type": "Polygon", "coordinates": [mixed]}, points))
    assert np.array_equal(got[1], want[1]) and np.array_equal(got[2], want[2])
    assert [r.geometry for r in got[0]] == [r.geometry for r in want[0]]


def test_bowtie_polygon_is_repaired_not_rejected():
    bowtie = {
        "type": "Polygon",
        "coordinates": [[[146.0, -18.0], [146.1, -18.1], [146.1, -18.0], [146.0, -18.1], [146.0, -18.0]]],
    }
    assert not shape(bowtie).is_valid
    regions, pts, owner = G.load_regions(collection(bowtie))
    repaired = shape(regions[0].geometry)
    assert repaired.is_valid and repaired.area > 0
    assert all(repaired.buffer(1e-12).contains(Point(*p)) for p in pts)


@pytest.mark.parametrize(
    "data, message",
    [
        ({"type": "FeatureCollection", "features": []}, "no features"),
        ({"type": "Feature"}, "FeatureCollection"),
        ([1, 2, 3], "FeatureCollection"),
        (collection({"type": "LineString", "coordinates": [[146, -18], [146.1, -18]]}), "not supported"),
        (
            collection(square(146.0, -18.0), {"type": "Polygon", "coordinates": [[[1, 2]]]}, names=["ok", "broken"]),
            "'broken'",
        ),
        (collection({"type": "Point", "coordinates": [200.0, -18.0]}), "longitude"),
        (collection({"type": "Point", "coordinates": [146.0, float("nan")]}), "finite"),
        (
            {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "x"}}]},
            "missing geometry",
        ),
        (
            collection(
                {"type": "Polygon", "coordinates": [[[146, -18], [146.1, -18], [146.2, -18], [146, -18]]]},
                names=["flat"],
            ),
            "'flat'",
        ),
    ],
)
def test_bad_region_files_give_a_clear_error_naming_the_problem(data, message):
    with pytest.raises(ScenarioError, match=message):
        G.load_regions(data)


def test_empty_and_malformed_files(tmp_path):
    empty = tmp_path / "empty.geojson"
    empty.write_text("")
    with pytest.raises(ScenarioError, match="empty"):
        G.from_geojson(empty, (146, -18))
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [')
    with pytest.raises(ScenarioError, match="not valid JSON"):
        G.from_geojson(bad, (146, -18))
    with pytest.raises(ScenarioError, match="no such file"):
        G.from_geojson(tmp_path / "missing.geojson", (146, -18))


def test_bad_depot_is_rejected():
    fc = collection(square(146.0, -18.0))
    with pytest.raises(ScenarioError, match="depot"):
        G.from_geojson(fc, (146.0,))
    with pytest.raises(ScenarioError, match="latitude"):
        G.from_geojson(fc, (146.0, -95.0))


def test_demo_scenario_ships_with_the_package_and_says_where_it_comes_from():
    d = G.demo()
    assert d.n_regions >= 5 and d.geographic
    assert "TourPref team" in d.metadata["source"]
    assert d.furthest_vertex_distances()[0] > 1000  # metres: real coordinates, not a unit square


def test_regions_geojson_round_trips_through_the_loader():
    d = G.demo()
    fc = G.regions_geojson(d)
    regions, _, _ = G.load_regions(fc, name_property="name")
    assert [r.name for r in regions] == d.region_names


def test_gbr_17_zone_scenario_loads_with_cardwell_depot_and_budget_rule():
    s = G.gbr17()
    assert s.n_regions == 17 and s.n_robots == 2
    assert np.allclose(s.starts[0], G.CARDWELL) and np.allclose(s.starts[0], s.ends[0])
    assert np.allclose(s.budgets, 2 * s.furthest_vertex_distances()[0])
    assert "CC BY 4.0" in s.metadata["attribution"]
    # Every vertex inside (or, after repair, on) its zone.
    for i, r in enumerate(s.regions):
        geom = shape(r.geometry).buffer(1e-9)
        assert shapely.contains_xy(geom, *s.points[s.point_region == i].T).all()


@needs_green_zones
def test_all_161_green_zones_load_with_the_four_invalid_polygons_repaired():
    data = json.loads(GREEN_ZONES.read_text())
    invalid = [i for i, f in enumerate(data["features"]) if not shape(f["geometry"]).is_valid]
    assert len(invalid) == 4
    regions, pts, owner = G.load_regions(data, seed=0)
    assert len(regions) == 161
    for i in invalid:
        assert shape(regions[i].geometry).is_valid
        assert np.any(owner == i)


def test_nearest_features_are_sorted_by_distance_to_the_point():
    def square(x: float) -> dict:
        return {
            "type": "Feature",
            "properties": {"name": f"at {x}"},
            "geometry": {"type": "Polygon", "coordinates": [[[x, 0], [x + 0.1, 0], [x + 0.1, 0.1], [x, 0.1], [x, 0]]]},
        }

    fc = {"type": "FeatureCollection", "features": [square(x) for x in (3.0, -1.0, 0.5, 2.0)]}
    got = G.nearest_features(fc, (0.0, 0.0), 3)
    assert [f["properties"]["name"] for f in got["features"]] == ["at 0.5", "at -1.0", "at 2.0"]
    assert len(G.nearest_features(fc, (0.0, 0.0), 10)["features"]) == 4
    with pytest.raises(ScenarioError, match="at least 1"):
        G.nearest_features(fc, (0.0, 0.0), 0)


@needs_green_zones
def test_green_zones_nearest_townsville():
    sc = G.green_zones(40, robots=4, budget_km=1500)
    assert sc.n_regions == 40 and sc.n_robots == 4 and np.allclose(sc.budgets, 1.5e6)
    assert np.allclose(sc.starts[0], G.TOWNSVILLE)
    whole = G.green_zones(500, robots=2, budget_km=400)
    assert whole.n_regions == 161  # the whole file


def role_point(lon: float, lat: float, role: str, robot: int | None = None) -> dict:
    props: dict = {"role": role} if robot is None else {"role": role, "robot": robot}
    return {"type": "Feature", "properties": props, "geometry": {"type": "Point", "coordinates": [lon, lat]}}


def test_a_file_places_each_robots_start_and_end():
    fc = collection(square(146.0, -18.0), square(146.2, -18.1))
    plain = G.from_geojson(fc, (146.1, -18.2), seed=3)
    fc["features"] += [
        role_point(146.1, -18.2, "depot"),
        role_point(146.3, -18.0, "start", 2),
        role_point(146.4, -18.0, "end", 2),
        role_point(145.9, -18.3, "depot", 3),
    ]
    sc = G.from_geojson(fc, seed=3)
    # the role points are not regions, and the vertices are those of the file without them
    assert sc.n_regions == 2 and np.array_equal(sc.points, plain.points)
    assert sc.n_robots == 3
    assert sc.starts.tolist() == [[146.1, -18.2], [146.3, -18.0], [145.9, -18.3]]
    assert sc.ends.tolist() == [[146.1, -18.2], [146.4, -18.0], [145.9, -18.3]]
    # a GIS export's decimal robot numbers are the same robots
    for f in fc["features"]:
        if f["properties"].get("robot") is not None:
            f["properties"]["robot"] = float(f["properties"]["robot"])
    again = G.from_geojson(fc, seed=3)
    assert again.n_robots == 3 and np.array_equal(again.starts, sc.starts) and np.array_equal(again.ends, sc.ends)
    with pytest.raises(ScenarioError, match="start and end points for 3 robots, not 2"):
        G.from_geojson(fc, robots=2)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([role_point(146.3, -18.0, "start", 2)], "robot 1 has no start"),
        ([role_point(146.3, -18.0, "start")], "a start needs the robot it belongs to"),
        ([role_point(146.3, -18.0, "depot"), role_point(146.0, -18.0, "depot")], "a second depot"),
        ([role_point(146.3, -18.0, "start", 1), role_point(146.0, -18.0, "start", 1)], "a second start for robot 1"),
        ([role_point(146.3, -18.0, "harbour")], "role must be one of"),
        ([role_point(146.3, -18.0, "start", 0)], "robot must be a whole number from 1"),
        ([role_point(146.3, -18.0, "start", 1.5)], "robot must be a whole number from 1"),
        ([role_point(146.3, -98.0, "depot")], "latitude"),
        ([{**role_point(0, 0, "depot"), "geometry": square(146.0, -18.0)}], "must be a Point geometry"),
        ([], "no depot"),
    ],
)
def test_bad_start_and_end_points_are_named(extra, message):
    fc = collection(square(146.0, -18.0))
    fc["features"] += extra
    with pytest.raises(ScenarioError, match=message):
        G.from_geojson(fc)


@pytest.mark.parametrize("robot", [0, 0.0, -2, 1.5, "1", True])
def test_a_regions_robot_number_is_checked_like_a_start_points(robot):
    """A region does not use ``properties.robot``, but a bad one is refused rather than dropped unseen (the upload
    schema bounds it on every feature); null is no robot, and a null role is a region."""
    fc = collection(square(146.0, -18.0))
    fc["features"][0]["properties"] = {"robot": robot}
    with pytest.raises(ScenarioError, match=r"feature 0: robot must be a whole number from 1"):
        G.from_geojson(fc, (146.1, -18.2))
    fc["features"][0]["properties"] = {"robot": None, "role": None, "name": "reef"}
    assert G.from_geojson(fc, (146.1, -18.2)).n_regions == 1
