"""app/catalog.py: built-in and uploaded scenarios, upload limits checked before any geometry work."""

from __future__ import annotations

import numpy as np
import pytest

from app import catalog
from app.config import Settings
from core import scenario as S
from core.io import geojson as G
from core.learning import library

from .conftest import sea_upload, small_upload


@pytest.fixture
def settings(tmp_path) -> Settings:
    return Settings.from_env({"TOURPREF_DATA_DIR": str(tmp_path)})


def test_count_coordinates_stops_at_the_limit() -> None:
    geom = {"type": "MultiPolygon", "coordinates": [[[[0, 0], [1, 0], [1, 1], [0, 0]]]] * 3}
    assert catalog.count_coordinates(geom, 100) == 12
    assert catalog.count_coordinates(geom, 5) == 6  # stopped just past the limit
    deep: list = [[0.0, 0.0]]
    for _ in range(5000):  # adversarial nesting: no recursion limit hit
        deep = [deep]
    assert catalog.count_coordinates({"coordinates": deep}, 10) == 1
    assert catalog.count_coordinates({"coordinates": "nope"}, 10) == 0


def test_precheck_limits(settings) -> None:
    feats = small_upload()["features"]
    catalog.precheck_upload({"type": "FeatureCollection", "features": feats}, settings)
    with pytest.raises(catalog.UploadTooLarge, match="regions"):
        catalog.precheck_upload(
            {"type": "FeatureCollection", "features": feats * (settings.max_regions // len(feats) + 1)}, settings
        )
    big = {"type": "Polygon", "coordinates": [[[0.0, 0.0]] * (settings.max_coordinates + 1)]}
    with pytest.raises(catalog.UploadTooLarge, match="coordinates"):
        catalog.precheck_upload(
            {"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": big}]}, settings
        )
    with pytest.raises(S.ScenarioError, match="FeatureCollection"):
        catalog.precheck_upload({"type": "Feature"}, settings)


@pytest.mark.parametrize(
    "depot,named",
    [
        ([1.0], "two numbers"),
        ("x", "two numbers"),
        ([True, 0], "longitude"),
        ([0, float("nan")], "finite"),
        ([0, 91], "latitude"),
    ],
)
def test_parse_depot_names_the_problem(depot, named) -> None:
    with pytest.raises(S.ScenarioError, match=named):
        catalog.parse_depot(depot)


@pytest.mark.parametrize("upload", [small_upload, sea_upload], ids=["air", "water"])
def test_upload_is_rebuilt_exactly_from_its_stored_parts(make_services, upload) -> None:
    """What the upload built is what a fresh process rebuilds from the stored row (GeoJSON, depot, seed, and by
    water the placement and routes): a restarted server asks the same questions on the same points and
    distances. The seed is part of it: another seed places other points."""
    data = upload()
    depot = data.pop("depot")
    svc = make_services(TOURPREF_PREFETCH="0")
    built, _ = catalog.build_upload(data, depot, name="x", seed=7, settings=svc.settings, travel=data["travel"])
    row = svc.scenarios.create_scenario(data, depot, name="x", seed=7)
    restarted = make_services(TOURPREF_PREFETCH="0", data_dir=svc.settings.data_dir)  # new caches, same database
    assert restarted.catalog._get(restarted.catalog._base, row.id) is None
    rebuilt = restarted.catalog.base(restarted.scenarios.scenario_row(row.id))
    assert np.array_equal(rebuilt.points, built.points) and np.array_equal(rebuilt.dist, built.dist)
    assert np.array_equal(rebuilt.point_region, built.point_region) and np.array_equal(rebuilt.starts, built.starts)
    assert [r.name for r in rebuilt.regions] == [r.name for r in built.regions]
    assert rebuilt.travel == built.travel == data["travel"]
    if built.routes is not None:
        assert np.array_equal(rebuilt.path([0, 1, 2]), built.path([0, 1, 2]))
    other, _ = catalog.build_upload(data, depot, name="x", seed=8, settings=svc.settings, travel=data["travel"])
    assert len(other.points) != len(built.points) or not np.array_equal(other.points, built.points)


def _point(lon: float, lat: float, role: str, robot: int | None = None) -> dict:
    props = {"role": role} if robot is None else {"role": role, "robot": robot}
    return {"type": "Feature", "properties": props, "geometry": {"type": "Point", "coordinates": [lon, lat]}}


@pytest.mark.parametrize(
    ("points", "depot", "starts", "ends"),
    [
        # robot 1 starts on its own, robot 2 at the file's fleet depot (and ends on its own)
        (
            [_point(146.0, -18.3, "depot"), _point(146.5, -18.4, "start", 1), _point(146.1, -18.4, "end", 2)],
            None,
            [[146.5, -18.4], [146.0, -18.3]],
            [[146.5, -18.4], [146.1, -18.4]],
        ),
        # the same with the fleet depot given beside the file: it overrides the file's
        (
            [_point(146.0, -18.3, "depot"), _point(146.5, -18.4, "start", 1), _point(146.1, -18.4, "end", 2)],
            [146.3, -18.35],
            [[146.5, -18.4], [146.3, -18.35]],
            [[146.5, -18.4], [146.1, -18.4]],
        ),
        # every robot placed, no fleet depot anywhere
        (
            [_point(146.5, -18.4, "start", 1), _point(146.1, -18.4, "depot", 2)],
            None,
            [[146.5, -18.4], [146.1, -18.4]],
            [[146.5, -18.4], [146.1, -18.4]],
        ),
        # one robot at the given depot
        ([], [146.0, -18.3], [[146.0, -18.3]], [[146.0, -18.3]]),
    ],
)
def test_an_upload_is_the_scenario_it_places_in_the_request_that_stores_it_and_after_a_restart(
    make_services, tmp_path, points, depot, starts, ends
) -> None:
    """The storing request keeps the scenario it built (:meth:`Catalog.adopt`) and another process rebuilds it
    from the row: both are the fleet the file places, and the same scenario to every planner."""
    svc = make_services(tmp_path, TOURPREF_PREFETCH="0")
    data = small_upload()
    data = {"type": "FeatureCollection", "features": data["features"] + points, "travel": "air"}
    row = svc.scenarios.create_scenario(data, depot, name="placed", seed=4)
    kept = svc.catalog._base[row.id].value  # the scenario the upload was checked with, not rebuilt
    rebuilt = make_services(tmp_path, TOURPREF_PREFETCH="0").catalog.base(svc.scenarios.scenario_row(row.id))
    for scen in (kept, rebuilt):
        assert scen.starts.tolist() == starts and scen.ends.tolist() == ends
    assert library.scenario_key(rebuilt) == library.scenario_key(kept)
    assert [r.name for r in rebuilt.regions] == [r.name for r in kept.regions]


def test_display_regions_are_light_and_keep_every_region() -> None:
    """Simplified for display: never more vertices than the regions have, far fewer for real coastlines
    (the 17 GBR zones), and within the display tolerance of the real shape."""
    scen = G.gbr17()
    import json

    import shapely
    from shapely.geometry import shape

    full = G.regions_geojson(scen)
    shown = catalog.display_regions(scen)
    assert [f["properties"] for f in shown["features"]] == [f["properties"] for f in full["features"]]

    def vertices(fc: dict) -> int:
        return sum(len(shapely.get_coordinates(shape(f["geometry"]))) for f in fc["features"])

    assert vertices(shown) <= vertices(full)
    assert vertices(shown) < vertices(full) / 4 and len(json.dumps(shown)) < len(json.dumps(full)) / 4


def test_display_simplifies_a_finely_drawn_coastline(settings) -> None:
    """A region drawn with 2 000 vertices on a circle of about 5 km (a digitised coastline): the display keeps
    a small fraction of them, stays within the tolerance of the real shape and is far lighter as JSON."""
    import json

    from shapely.geometry import shape

    t = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    ring = np.column_stack([146.0 + 0.05 * np.cos(t), -18.0 + 0.05 * np.sin(t)]).tolist()
    data = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "Round reef"},
                "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]},
            }
        ],
    }
    scen, _ = catalog.build_upload(data, [146.2, -18.0], name="round", seed=0, settings=settings, travel="air")
    full, shown = G.regions_geojson(scen), catalog.display_regions(scen)
    before = len(full["features"][0]["geometry"]["coordinates"][0])
    after = len(shown["features"][0]["geometry"]["coordinates"][0])
    assert before == 2001 and 4 <= after < before / 10
    assert len(json.dumps(shown)) < len(json.dumps(full)) / 10
    a, b = shape(full["features"][0]["geometry"]), shape(shown["features"][0]["geometry"])
    assert b.is_valid and b.hausdorff_distance(a) <= 2 * catalog.DISPLAY_TOLERANCE_DEG
    assert shown["features"][0]["properties"] == full["features"][0]["properties"]

    for f, g in zip(full["features"], shown["features"], strict=True):
        if f["geometry"]["type"] in ("Polygon", "MultiPolygon"):
            a, b = shape(f["geometry"]), shape(g["geometry"])
            assert b.is_valid and b.hausdorff_distance(a) <= 2 * catalog.DISPLAY_TOLERANCE_DEG


def test_the_gbr_zones_ship_with_the_package_and_their_licence() -> None:
    """Every install offers the 17 zones: the file and its licence note are package data, read without
    ../shared."""
    from importlib import resources

    assert list(catalog.BUILTINS) == ["demo", "gbr17"]
    data = resources.files("core").joinpath("data")
    assert data.joinpath(G.GBR_17.name).is_file()
    note = data.joinpath(G.GBR_17.name.replace(".geojson", ".LICENSE.md")).read_text(encoding="utf-8")
    assert G.GBR_ATTRIBUTION.rstrip(".") in note and "CC BY 4.0" in note
    assert G.SHARED_DATA not in G.GBR_17.parents
