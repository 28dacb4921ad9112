"""The land drawn under every map: the GSHHG shoreline (:mod:`core.geography.shoreline`, which the planner's
water routes read too) clipped to a scenario's extent when it is created.

A scenario stores its land as a GeoJSON (Multi)Polygon, simplified to a fraction of the scenario's extent
(:data:`DETAIL`): fine enough to zoom in a few steps, light enough for the pages; open sea is an empty
MultiPolygon.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, box, mapping

from core.geography import shoreline
from core.geography.shoreline import ATTRIBUTION as ATTRIBUTION  # re-exported: the maps cite it
from core.geography.shoreline import MAX_EXTENT_DEG as MAX_EXTENT_DEG
from core.scenario import Scenario

#: The box drawn with land: centred on the scenario's regions and depot, as tall as the larger side of their box
#: plus this share of it on either side (at least :data:`MIN_MARGIN_DEG`), and :data:`WIDEN` times as wide in
#: longitude, so a map framed on the regions, tall or wide, and zoomed out a step still shows land to its edges.
MARGIN = 0.3
MIN_MARGIN_DEG = 0.05
WIDEN = 1.6
#: Simplification tolerance: the height of the land's box divided by this (0.3 pixel on a map that shows the
#: box 600 pixels tall; 0.0019 degrees, about 200 m, on the 17 GBR zones, 0.0009 on the demo).
DETAIL = 2000
DECIMALS = 5  # about 1 m


def extent(lonlats: np.ndarray) -> tuple[float, float, float, float]:
    """The box drawn with land around the positions (see :data:`MARGIN`), within the globe."""
    (x0, y0), (x1, y1) = lonlats.min(axis=0), lonlats.max(axis=0)
    side = max(x1 - x0, y1 - y0)
    half = side / 2 + max(MARGIN * side, MIN_MARGIN_DEG)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return (max(cx - WIDEN * half, -180.0), max(cy - half, -90.0), min(cx + WIDEN * half, 180.0), min(cy + half, 90.0))


def clip(bbox: Sequence[float], tolerance: float) -> dict[str, Any]:
    """The land inside ``bbox`` (lon0, lat0, lon1, lat1) as a GeoJSON geometry, simplified to ``tolerance``."""
    x0, y0, x1, y1 = (float(v) for v in bbox)
    parts = shoreline.pieces((x0, y0, x1, y1))
    # Each piece is simplified before the union: a union of full-resolution shorelines (millions of points for
    # a box the size of the reef) costs far more than one of simplified pieces (docs/app.md, "Land on the maps",
    # measures it), and the land stays within twice the tolerance of the shore (tested).
    for lv, ps in parts.items():
        parts[lv] = list(shapely.simplify(np.array(ps, dtype=object), tolerance, preserve_topology=True))
    land = shapely.union_all(parts[1]).difference(shapely.union_all(parts[2])).union(shapely.union_all(parts[3]))
    land = shapely.set_precision(shapely.simplify(land, tolerance, preserve_topology=True), 10**-DECIMALS)
    land = land.intersection(box(x0, y0, x1, y1))
    # The polygons of a valid overlay result do not overlap, so they make a valid MultiPolygon as they are, and
    # joining them again would only cost a big upload time (docs/app.md, "Land on the maps").
    polys = [
        p
        for g in getattr(land, "geoms", [land])
        if g.geom_type in ("Polygon", "MultiPolygon")
        for p in getattr(g, "geoms", [g])
    ]
    if not polys:
        return {"type": "MultiPolygon", "coordinates": []}
    return json.loads(json.dumps(mapping(polys[0] if len(polys) == 1 else MultiPolygon(polys))))  # tuples -> lists


def land_for(lonlats: np.ndarray) -> dict[str, Any]:
    """The land to draw around a scenario whose regions, vertices and depot are at ``lonlats`` (lon, lat);
    none (an empty MultiPolygon) when their box is over :data:`MAX_EXTENT_DEG`."""
    xy = np.asarray(lonlats, dtype=float).reshape(-1, 2)
    if float(np.ptp(xy, axis=0).max()) > MAX_EXTENT_DEG:
        return {"type": "MultiPolygon", "coordinates": []}
    bbox = extent(xy)
    return clip(bbox, (bbox[3] - bbox[1]) / DETAIL)


#: A map without a scenario (the drawing and upload maps of the start page) asks for the land of the area it
#: shows; boxes are widened to this grid so that nearby views share a clipped (and cached) answer.
VIEW_GRID_DEG = 0.5


@functools.lru_cache(maxsize=64)
def _view_land(west: float, south: float, east: float, north: float) -> dict[str, Any]:
    return clip((west, south, east, north), (north - south) / DETAIL)


def view_land(west: float, south: float, east: float, north: float) -> dict[str, Any]:
    """The land of a map view (lon/lat box), widened to :data:`VIEW_GRID_DEG`; of a view larger than
    :data:`MAX_EXTENT_DEG`, the land of the box of that size at its centre (bounded work however far out a map
    is zoomed). Raises ``ValueError`` naming the problem for a box that is not one."""
    box_ = (west, south, east, north)
    if not all(np.isfinite(box_)) or not (-180 <= west < east <= 180 and -90 <= south < north <= 90):
        raise ValueError(
            "the box must be finite degrees with -180 <= west < east <= 180 and -90 <= south < north <= 90, "
            f"got west={west}, south={south}, east={east}, north={north}"
        )
    half = MAX_EXTENT_DEG / 2 - VIEW_GRID_DEG  # so that the widened box stays within the limit
    cx, cy = (west + east) / 2, (south + north) / 2
    west, east = max(west, cx - half), min(east, cx + half)
    south, north = max(south, cy - half), min(north, cy + half)
    g = VIEW_GRID_DEG
    return _view_land(
        float(max(np.floor(west / g) * g, -180.0)),
        float(max(np.floor(south / g) * g, -90.0)),
        float(min(np.ceil(east / g) * g, 180.0)),
        float(min(np.ceil(north / g) * g, 90.0)),
    )


def positions(scenario: Scenario) -> np.ndarray:
    """Every (lon, lat) the scenario's maps frame: its regions' outlines, observation vertices and depots."""
    from shapely.geometry import shape

    coords = [shapely.get_coordinates(shape(r.geometry)) for r in scenario.regions if r.geometry is not None]
    return np.vstack([*coords, scenario.points, scenario.starts, scenario.ends])


def land_of(scenario: Scenario) -> dict[str, Any]:
    """The land around a geographic scenario (see :func:`positions`); a planar one has none, an empty
    MultiPolygon."""
    if not scenario.geographic:
        return {"type": "MultiPolygon", "coordinates": []}
    return land_for(positions(scenario))
