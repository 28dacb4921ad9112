"""app/catalog.py: built-in and uploaded scenarios, upload limits checked before any geometry work."""

from __future__ import annotations

import numpy as np
import pytest

from app import catalog
from app.config import Settings
from core import scenario as S
from core.io import geojson as G

from .conftest import small_upload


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
        catalog.precheck_upload({"type": "FeatureCollection", "features": feats * (settings.max_regions // len(feats) + 1)}, settings)
    big = {"type": "Polygon", "coordinates": [[[0.0, 0.0]] * (settings.max_coordinates + 1)]}
    with pytest.raises(catalog.UploadTooLarge, match="coordinates"):
        catalog.precheck_upload({"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": big}]}, settings)
    with pytest.raises(S.ScenarioError, match="FeatureCollection"):
        catalog.precheck_upload({"type": "Feature"}, settings)


@pytest.mark.parametrize("depot,named", [([1.0], "two numbers"), ("x", "two numbers"), ([True, 0], "longitude"),
                                         ([0, float("nan")], "finite"), ([0, 91], "latitude")])
def test_parse_depot_names_the_problem(depot, named) -> None:
    with pytest.raises(S.ScenarioError, match=named):
        catalog.parse_depot(depot)


def test_upload_is_rebuilt_exactly_from_its_stored_parts(settings) -> None:
    data = small_upload()
    depot = data.pop("depot")
    a = catalog.build_upload(data, depot, name="x", seed=7, settings=settings)
    b = catalog.build_upload(data, depot, name="x", seed=7, settings=settings)
    c = catalog.build_upload(data, depot, name="x", seed=8, settings=settings)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.dist, b.dist)
    assert not np.array_equal(a.points, c.points) or len(a.points) != len(c.points)


def test_display_regions_are_light_and_keep_every_region() -> None:
    """Simplified for display: never more vertices than the regions have, far fewer for real coastlines
    (the 17 GBR zones, when the shared data is there), and within the display tolerance of the real shape.
    The demo's regions are already simple hexagons: nothing to drop, and rounding may lengthen their JSON."""
    scen = G.gbr17() if G.GBR_17.is_file() else G.demo()
    import json

    import shapely
    from shapely.geometry import shape

    full = G.regions_geojson(scen)
    shown = catalog.display_regions(scen)
    assert [f["properties"] for f in shown["features"]] == [f["properties"] for f in full["features"]]

    def vertices(fc: dict) -> int:
        return sum(len(shapely.get_coordinates(shape(f["geometry"]))) for f in fc["features"])

    assert vertices(shown) <= vertices(full)
    if G.GBR_17.is_file():
        assert vertices(shown) < vertices(full) / 4 and len(json.dumps(shown)) < len(json.dumps(full)) / 4

    for f, g in zip(full["features"], shown["features"]):
        if f["geometry"]["type"] in ("Polygon", "MultiPolygon"):
            a, b = shape(f["geometry"]), shape(g["geometry"])
            assert b.is_valid and b.hausdorff_distance(a) <= 2 * catalog.DISPLAY_TOLERANCE_DEG


def test_builtins_offer_gbr_only_with_its_data() -> None:
    keys = [b.key for b in catalog.available_builtins()]
    assert "demo" in keys
    assert ("gbr17" in keys) == G.GBR_17.is_file()
