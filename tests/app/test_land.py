"""app/land.py and the land stored with each scenario: the GSHHG shoreline clipped to the scenario's extent
when it is created, served to the maps at /land/<scenario>.geojson."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import box, shape
from sqlalchemy import select, update

from app import land
from app.models import ScenarioRow
from core.io import geojson as G
from tests.inprocess import InProcessServer

from .conftest import small_upload

#: Points whose side of the shore is known: inland of Cairns (the Atherton Tableland), Hinchinbrook Island,
#: and open water in the Coral Sea off Cairns and off Cardwell.
INLAND = (145.55, -17.25)
ISLAND = (146.25, -18.35)
SEA = [(146.2, -16.6), (146.5, -18.2)]


def test_clipped_land_is_the_coast_inside_the_scenarios_box() -> None:
    scen = G.gbr17()
    geom = shape(land.land_of(scen))
    x0, y0, x1, y1 = land.extent(land.positions(scen))
    assert geom.is_valid and not geom.is_empty
    assert box(x0, y0, x1, y1).buffer(10**-land.DECIMALS).contains(geom)
    assert geom.contains(shapely.Point(INLAND)) and geom.contains(shapely.Point(ISLAND))
    assert not any(geom.contains(shapely.Point(p)) for p in SEA)
    assert all(box(x0, y0, x1, y1).contains(shapely.Point(p)) for p in (INLAND, ISLAND, *SEA))


def test_a_scenario_spanning_a_continent_gets_no_land_and_costs_nothing() -> None:
    # Regions across Australia and the Pacific: reading every shoreline in the box would take tens of seconds.
    wide = np.array([[115.0, -35.0], [178.0, -10.0]])
    assert np.ptp(wide, axis=0).max() > land.MAX_EXTENT_DEG
    assert land.land_for(wide) == {"type": "MultiPolygon", "coordinates": []}
    near = wide[1] - [land.MAX_EXTENT_DEG / 2, 0.0]
    assert land.land_for(np.array([near, wide[1]]))["coordinates"]  # within the limit: the islands are drawn


def test_the_open_ocean_has_no_land() -> None:
    # A reef in the South Pacific, 1000 km from any coast.
    assert land.land_for(np.array([[-130.0, -40.0], [-129.9, -39.9]])) == {"type": "MultiPolygon", "coordinates": []}


def test_land_is_stored_with_an_upload_and_clipped_for_a_builtin_when_first_drawn(make_services) -> None:
    svc = make_services()
    row = svc.scenarios.create_scenario(small_upload(), [146.0, -18.0], name="upload")
    with svc.factory() as db:
        stored = {r.id: r.land for r in db.scalars(select(ScenarioRow)).all()}
    # An upload is clipped when it is created; the built-ins wait for their first map (a server starts fast).
    assert set(stored) == {"demo", "gbr17", row.id}
    assert stored[row.id] is not None and stored["demo"] is None and stored["gbr17"] is None
    assert svc.scenarios.land(svc.scenarios.scenario_row("gbr17")) == land.land_of(G.gbr17(travel="water"))
    fresh = make_services()  # another process: nothing cached, the clipped land read back from the database
    with fresh.factory() as db:
        assert db.scalar(select(ScenarioRow.land).where(ScenarioRow.id == "gbr17")) == land.land_of(
            G.gbr17(travel="water")
        )
    # A row stored before land was kept (or whose land was cleared) gets it when its map is drawn, and keeps it.
    with svc.factory() as db, db.begin():
        db.execute(update(ScenarioRow).where(ScenarioRow.id == row.id).values(land=None))
    assert fresh.scenarios.land(fresh.scenarios.scenario_row(row.id)) == stored[row.id]
    with fresh.factory() as db:
        assert db.scalar(select(ScenarioRow.land).where(ScenarioRow.id == row.id)) == stored[row.id]


@pytest.fixture(scope="module")
def server(module_app_server: InProcessServer) -> InProcessServer:
    """The routes' app: in process (what the land route answers is the app's, no server behaviour)."""
    return module_app_server


def test_the_land_route_serves_a_scenarios_land_for_browsers_to_keep(server: InProcessServer) -> None:
    r = server.get("/land/gbr17.geojson")
    assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
    assert "max-age=" in r.headers["cache-control"]
    assert shape(r.json()).contains(shapely.Point(ISLAND))
    missing = server.get("/land/no-such-scenario.geojson")
    assert missing.status_code == 404 and "no-such-scenario" in missing.text


def test_a_map_without_a_scenario_gets_the_land_of_its_view(server: InProcessServer) -> None:
    """The start page's drawing and upload maps: the land of the area shown, styled as on every map."""
    view = {"west": 145.9, "south": -18.6, "east": 146.6, "north": -18.0}
    r = server.get("/land.geojson", params=view)
    assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
    feature = r.json()
    assert feature["properties"]["attribution"] == land.ATTRIBUTION and feature["properties"]["style"]["fillColor"]
    assert shape(feature["geometry"]).contains(shapely.Point(ISLAND))
    # Zoomed out over a continent: the land of the largest box at the view's centre (bounded work).
    wide = server.get("/land.geojson", params={"west": 100, "south": -45, "east": 160, "north": 0})
    assert wide.status_code == 200
    drawn = shape(wide.json()["geometry"])
    assert drawn.contains(shapely.Point(130.0, -22.5))  # the middle of Australia
    x0, y0, x1, y1 = drawn.bounds
    assert max(x1 - x0, y1 - y0) <= land.MAX_EXTENT_DEG and not drawn.contains(shapely.Point(116.0, -32.0))
    for bad in ({**view, "west": 147.0}, {**view, "north": 95}, {**view, "east": "nan"}):
        refused = server.get("/land.geojson", params=bad)
        assert refused.status_code == 422 and "west < east" in refused.text, bad
    missing = server.get("/land.geojson", params={"west": 1, "south": 2, "east": 3})
    assert missing.status_code == 422 and "north" in missing.text


def test_the_stored_land_is_the_full_resolution_shore_within_its_tolerance() -> None:
    """Simplified (each piece, then the whole) to a fraction of the box, the land stays that close to the
    shoreline at full resolution: no coast moves further than twice the tolerance, no island goes missing."""
    bbox = land.extent(land.positions(G.gbr17()))
    tol = (bbox[3] - bbox[1]) / land.DETAIL
    simplified, full = shape(land.clip(bbox, tol)), shape(land.clip(bbox, 0.0))
    assert simplified.is_valid and full.is_valid
    assert simplified.hausdorff_distance(full) <= 2 * tol
    assert abs(simplified.area - full.area) <= 0.01 * full.area
