"""Scenarios at sea on the GSHHG shore: points placed in water, legs that keep the margin, bad input refused."""

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon

from core import scenario as S
from core.geography import sea, shoreline
from core.geography.gnomonic import Gnomonic
from core.geography.shore import Shore, box_of
from core.io import geojson as G


def _full_resolution_land(scen, proj):
    parts = shoreline.pieces(box_of(scen.nodes))
    land = [shapely.transform(p, proj.forward) for lv in (1, 3) for p in parts[lv]]
    return shapely.union_all(land)


@pytest.fixture(scope="module")
def gbr17_water():
    return G.gbr17(robots=2, travel="water")


@pytest.mark.parametrize("build", [lambda: G.gbr17(robots=2, travel="water"), lambda: G.demo(robots=2, travel="water")])
def test_every_leg_keeps_the_margin_off_the_full_resolution_shore(build):
    scen = build()
    assert scen.travel == "water"
    proj = sea.placement(scen.nodes).shore.proj
    land = _full_resolution_land(scen, proj)
    shapely.prepare(land)
    n = scen.n_nodes
    legs = [LineString(proj.forward(scen.path([i, j]))) for i in range(n) for j in range(i + 1, n)]
    margin = scen.routes.margin_m
    too_near = shapely.dwithin(np.array(legs, dtype=object), land, margin * 0.999)
    assert not too_near.any(), f"{too_near.sum()} of {len(legs)} legs come within {margin} m of land"
    # ... and the land does get in the way of straight legs here.
    straight = [LineString(proj.forward(scen.nodes[[i, j]])) for i in range(n) for j in range(i + 1, n)]
    assert shapely.intersects(np.array(straight, dtype=object), land).sum() > 50


def test_points_are_in_water_and_the_quay_depot_is_moved_and_said(gbr17_water):
    scen = gbr17_water
    place = sea.placement(scen.nodes)
    assert not place.shore.on_land(scen.nodes).any()
    note = scen.metadata["travel"]
    assert note["mode"] == "water" and note["margin_m"] == 100.0
    depot = [m for m in note["moved"] if m["what"] == "the depot"]
    assert depot and 0 < depot[0]["metres"] < sea.MAX_MOVE_M
    assert np.allclose(scen.starts[0], depot[0]["to"], atol=1e-6)


def test_budgets_and_lengths_are_water_lengths(gbr17_water):
    air = G.gbr17(robots=2)
    assert np.all(gbr17_water.budgets > air.budgets)  # 2 x the furthest vertex, by water
    d = gbr17_water.dist
    straight = S.distance_matrix(gbr17_water.nodes, geographic=True)
    assert np.all(d >= straight - 1e-6) and (d > straight * 1.01).sum() > 100


def test_the_stored_record_rebuilds_the_same_scenario(gbr17_water):
    data = sea.pack(gbr17_water)
    again = G.from_geojson(G.GBR_17, G.CARDWELL, robots=2, name_property="PERMIT_DES", travel="water", stored=data)
    assert np.array_equal(again.dist, gbr17_water.dist)
    assert np.array_equal(again.points, gbr17_water.points)
    assert np.array_equal(again.path([0, 5, 9]), gbr17_water.path([0, 5, 9]))
    assert again.metadata["travel"] == gbr17_water.metadata["travel"]
    with pytest.raises(S.ScenarioError, match="stored water routes cannot be read"):
        G.from_geojson(G.GBR_17, G.CARDWELL, travel="water", stored=b"not a record")


def _upload(features, depot):
    return {"type": "FeatureCollection", "features": features}, depot


def _square(lon, lat, half=0.01, name="zone"):
    ring = [[lon - half, lat - half], [lon + half, lat - half], [lon + half, lat + half], [lon - half, lat + half]]
    return {
        "type": "Feature",
        "properties": {"name": name},
        "geometry": {"type": "Polygon", "coordinates": [ring + [ring[0]]]},
    }


def test_a_depot_in_the_middle_of_the_continent_is_refused():
    fc, depot = _upload([_square(146.0, -16.7, name="Sea zone")], [133.88, -23.70])  # Alice Springs
    with pytest.raises(S.ScenarioError, match=r"the depot .* is on land, .* km from water"):
        G.from_geojson(fc, depot, travel="water")


def test_a_region_on_land_is_refused_naming_it():
    fc, depot = _upload(
        [_square(146.0, -16.7, name="Sea zone"), _square(145.45, -17.27, name="Tableland")], [145.78, -16.90]
    )
    with pytest.raises(S.ScenarioError, match=r"'Tableland'\), point 1 at .* is on land, .* km from water"):
        G.from_geojson(fc, depot, travel="water")


def test_a_region_within_the_margin_of_the_shore_keeps_its_points_just_off_it():
    """A real Green Zone, a small bay of Magnetic Island, lies all within the margin: its points are moved off."""
    scen = G.green_zones(2, robots=1, budget_km=100.0, travel="water") if G.GREEN_ZONES.is_file() else None
    if scen is None:
        pytest.skip("the Green Zones are read from the shared data folder, absent here")
    bay = scen.region_names.index("Magnetic Island - Alma Bay")
    moved = [m for m in scen.metadata["travel"]["moved"] if "Alma Bay" in m["what"]]
    assert len(moved) == len(scen.region_vertices[bay]) and all(0 < m["metres"] < sea.MAX_MOVE_M for m in moved)


def test_a_point_region_on_land_too_far_inland_is_refused():
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "Dry"},
                "geometry": {"type": "Point", "coordinates": [145.45, -17.27]},
            }
        ],
    }
    with pytest.raises(S.ScenarioError, match=r"feature 0 \('Dry'\), point 1 .* is on land"):
        G.from_geojson(fc, [145.78, -16.90], travel="water")


def test_a_scenario_beyond_the_land_limit_flies_straight_and_says_why():
    fc, depot = _upload([_square(146.0, -16.7, name="A"), _square(170.0, -40.0, name="B")], [146.1, -16.8])
    scen = G.from_geojson(fc, depot, travel="water")
    assert scen.travel == "air"
    assert "straight lines" in scen.metadata["travel"]["reason"]


def test_an_unknown_travel_mode_is_refused():
    fc, depot = _upload([_square(146.0, -16.7)], [146.1, -16.8])
    with pytest.raises(S.ScenarioError, match="travel must be one of"):
        G.from_geojson(fc, depot, travel="boat")


def test_a_region_in_a_lake_is_refused_naming_it():
    proj = Gnomonic(150.0, -20.0)
    shell = [(-20_000, -20_000), (20_000, -20_000), (20_000, 20_000), (-20_000, 20_000)]
    hole = [(-5_000, -5_000), (5_000, -5_000), (5_000, 5_000), (-5_000, 5_000)]
    land = shapely.orient_polygons(MultiPolygon([Polygon(shell, [hole])]), exterior_cw=False)
    place = sea.Placement(Shore(proj, land, 100.0, 25.0), [])
    pts = proj.inverse(np.array([[30_000.0, 0.0], [0.0, 0.0], [31_000.0, 500.0]]))
    regions = [S.Region("Open sea"), S.Region("Crater lake")]
    scen = S.build("lake", regions, pts, [0, 1, 0], proj.inverse(np.array([29_000.0, 0.0])), robots=1, budget=1e6)
    with pytest.raises(S.ScenarioError, match="region 'Crater lake': no water route reaches it"):
        sea.route(scen, place)
