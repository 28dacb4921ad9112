"""Scenario loading, vertex placement, repair of invalid polygons, fleets and distances."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, shape

from core import scenario as S
from core.scenario import ScenarioError

from .conftest import GREEN_ZONES, needs_gbr, needs_green_zones


def square(lon: float, lat: float, half: float = 0.01) -> dict:
    ring = [[lon - half, lat - half], [lon + half, lat - half], [lon + half, lat + half], [lon - half, lat + half], [lon - half, lat - half]]
    return {"type": "Polygon", "coordinates": [ring]}


def collection(*geoms: dict, names: list[str] | None = None) -> dict:
    feats = []
    for i, g in enumerate(geoms):
        feats.append({"type": "Feature", "properties": {"name": (names or [f"r{j}" for j in range(len(geoms))])[i]}, "geometry": g})
    return {"type": "FeatureCollection", "features": feats}


def test_vertices_lie_inside_their_polygons_and_counts_are_in_range():
    fc = collection(square(146.0, -18.0), square(146.2, -18.1, 0.05), {"type": "MultiPolygon", "coordinates": [square(146.5, -18.5)["coordinates"], square(146.6, -18.5)["coordinates"]]})
    for seed in range(10):
        regions, pts, owner = S.load_regions(fc, seed=seed)
        counts = np.bincount(owner, minlength=3)
        assert np.all((counts >= 1) & (counts <= 5))
        for i, r in enumerate(regions):
            geom = shape(r.geometry)
            assert all(geom.contains(Point(*p)) for p in pts[owner == i])


def test_placement_is_reproducible_from_the_seed_and_varies_with_it():
    fc = collection(square(146.0, -18.0, 0.2))
    a = S.load_regions(fc, seed=3)[1]
    b = S.load_regions(fc, seed=3)[1]
    c = S.load_regions(fc, seed=4)[1]
    assert np.array_equal(a, b)
    assert not (a.shape == c.shape and np.array_equal(a, c))


def test_point_features_give_one_vertex_at_the_point():
    fc = collection({"type": "Point", "coordinates": [146.1, -18.2]}, {"type": "MultiPoint", "coordinates": [[146.2, -18.2], [146.3, -18.3]]})
    regions, pts, owner = S.load_regions(fc)
    assert owner.tolist() == [0, 1, 1]
    assert np.allclose(pts, [[146.1, -18.2], [146.2, -18.2], [146.3, -18.3]])


def test_bowtie_polygon_is_repaired_not_rejected():
    bowtie = {"type": "Polygon", "coordinates": [[[146.0, -18.0], [146.1, -18.1], [146.1, -18.0], [146.0, -18.1], [146.0, -18.0]]]}
    assert not shape(bowtie).is_valid
    regions, pts, owner = S.load_regions(collection(bowtie))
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
        (collection(square(146.0, -18.0), {"type": "Polygon", "coordinates": [[[1, 2]]]}, names=["ok", "broken"]), "'broken'"),
        (collection({"type": "Point", "coordinates": [200.0, -18.0]}), "longitude"),
        (collection({"type": "Point", "coordinates": [146.0, float("nan")]}), "finite"),
        ({"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "x"}}]}, "missing geometry"),
        (collection({"type": "Polygon", "coordinates": [[[146, -18], [146.1, -18], [146.2, -18], [146, -18]]]}, names=["flat"]), "'flat'"),
    ],
)
def test_bad_region_files_give_a_clear_error_naming_the_problem(data, message):
    with pytest.raises(ScenarioError, match=message):
        S.load_regions(data)


def test_empty_and_malformed_files(tmp_path):
    empty = tmp_path / "empty.geojson"
    empty.write_text("")
    with pytest.raises(ScenarioError, match="empty"):
        S.from_geojson(empty, (146, -18))
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [')
    with pytest.raises(ScenarioError, match="not valid JSON"):
        S.from_geojson(bad, (146, -18))
    with pytest.raises(ScenarioError, match="no such file"):
        S.from_geojson(tmp_path / "missing.geojson", (146, -18))


def test_bad_depot_is_rejected():
    fc = collection(square(146.0, -18.0))
    with pytest.raises(ScenarioError, match="depot"):
        S.from_geojson(fc, (146.0,))
    with pytest.raises(ScenarioError, match="latitude"):
        S.from_geojson(fc, (146.0, -95.0))


def test_haversine_matches_known_distances():
    # One degree of latitude on the mean-radius sphere, and the equator quarter.
    assert S.haversine(np.array([0.0, 0.0]), np.array([0.0, 1.0])) == pytest.approx(np.pi * S.EARTH_RADIUS_M / 180)
    assert S.haversine(np.array([0.0, 0.0]), np.array([90.0, 0.0])) == pytest.approx(np.pi * S.EARTH_RADIUS_M / 2)


def test_distance_matrix_is_symmetric_metric():
    s = S.synthetic(8, robots=2, seed=1)
    d = s.dist
    assert np.allclose(d, d.T) and np.allclose(np.diag(d), 0)
    # Triangle inequality on all triples.
    assert np.all(d[:, None, :] <= d[:, :, None] + d[None, :, :] + 1e-9)


def test_budget_rule_is_a_factor_of_the_furthest_vertex():
    s = S.synthetic(10, robots=3, seed=2)
    far = s.dist[s.start_node, : s.n_points].max()
    assert np.allclose(s.budgets, 2 * far)
    assert np.allclose(s.with_budget_factor(1.0).budgets, far)


def test_fleet_changes_and_heterogeneous_access():
    s = S.synthetic(5, robots=2, seed=0)
    access = np.zeros((3, s.n_points), dtype=bool)
    access[0, ::2] = True
    access[1, 1::2] = True
    access[2] = True
    h = s.with_fleet(3, [10.0, 20.0, 30.0], access)
    assert h.n_robots == 3 and h.budgets.tolist() == [10.0, 20.0, 30.0]
    assert h.access.sum(axis=1).tolist() == [len(range(0, s.n_points, 2)), len(range(1, s.n_points, 2)), s.n_points]
    with pytest.raises(ScenarioError, match="budgets"):
        s.with_fleet(2, [1.0, 2.0, 3.0])
    with pytest.raises(ScenarioError, match="robots"):
        s.with_fleet(0)


def test_scenario_arrays_are_read_only():
    s = S.synthetic(3, robots=1)
    with pytest.raises(ValueError):
        s.points[0, 0] = 1.0


def test_synthetic_generator_shape_and_geographic_variant():
    s = S.synthetic(20, robots=4, seed=5)
    counts = np.bincount(s.point_region, minlength=20)
    assert s.n_regions == 20 and s.n_robots == 4 and np.all((counts >= 1) & (counts <= 5))
    g = S.synthetic(20, robots=4, seed=5, geographic=True)
    assert g.geographic
    # The geographic layout is the planar one in km around the centre: same geometry, metres.
    assert np.allclose(g.dist / 1000, s.dist, rtol=0.01, atol=0.05)


def test_demo_scenario_ships_with_the_package_and_says_where_it_comes_from():
    d = S.demo()
    assert d.n_regions >= 5 and d.geographic
    assert "TourPref team" in d.metadata["source"]
    assert d.furthest_vertex_distance() > 1000  # metres: real coordinates, not a unit square


def test_regions_geojson_round_trips_through_the_loader():
    d = S.demo()
    fc = S.regions_geojson(d)
    regions, _, _ = S.load_regions(fc, name_property="name")
    assert [r.name for r in regions] == d.region_names


@needs_gbr
def test_gbr_17_zone_scenario_loads_with_cardwell_depot_and_budget_rule():
    s = S.gbr17()
    assert s.n_regions == 17 and s.n_robots == 2
    assert np.allclose(s.start, S.CARDWELL) and np.allclose(s.start, s.end)
    assert np.allclose(s.budgets, 2 * s.furthest_vertex_distance())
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
    regions, pts, owner = S.load_regions(data, seed=0)
    assert len(regions) == 161
    for i in invalid:
        assert shape(regions[i].geometry).is_valid
        assert np.any(owner == i)


def test_nearest_features_are_sorted_by_distance_to_the_point():
    def square(x: float) -> dict:
        return {"type": "Feature", "properties": {"name": f"at {x}"},
                "geometry": {"type": "Polygon", "coordinates": [[[x, 0], [x + 0.1, 0], [x + 0.1, 0.1], [x, 0.1], [x, 0]]]}}

    fc = {"type": "FeatureCollection", "features": [square(x) for x in (3.0, -1.0, 0.5, 2.0)]}
    got = S.nearest_features(fc, (0.0, 0.0), 3)
    assert [f["properties"]["name"] for f in got["features"]] == ["at 0.5", "at -1.0", "at 2.0"]
    assert len(S.nearest_features(fc, (0.0, 0.0), 10)["features"]) == 4
    with pytest.raises(S.ScenarioError, match="at least 1"):
        S.nearest_features(fc, (0.0, 0.0), 0)


@needs_green_zones
def test_green_zones_nearest_townsville():
    sc = S.green_zones(40, robots=4, budget_km=1500)
    assert sc.n_regions == 40 and sc.n_robots == 4 and np.allclose(sc.budgets, 1.5e6)
    assert np.allclose(sc.start, S.TOWNSVILLE)
    whole = S.green_zones(500, robots=2, budget_km=400)
    assert whole.n_regions == 161  # the whole file
