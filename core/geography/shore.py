"""The land a boat keeps clear of: the GSHHG shoreline (:mod:`core.geography.shoreline`) in a scenario's gnomonic
plane (:mod:`core.geography.gnomonic`), simplified to a tolerance and grown so that every point off it is at least
a safety margin from the full-resolution shore (:data:`QUAD_SEGS` says by how much).

A channel narrower than about twice the margin is closed; the tolerance is finer than the margin, so that a channel
opens or closes where the real shore does, to within it. Points on that land (a harbour depot a few hundred metres
inland in GSHHG, a sample too near the shore) are moved to the nearest water (:meth:`Shore.to_water`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from ..scenario import haversine
from . import shoreline
from .gnomonic import Gnomonic

#: Default safety margin from the shore, metres: a boat keeps this far off land (and off GSHHG's error).
MARGIN_M = 100.0
#: Default simplification of the shoreline before the margin is added, metres (finer than the margin).
TOLERANCE_M = 25.0
#: Land is read for the nodes' box widened by this many degrees, so that paths may swing wide of a headland.
PAD_DEG = 0.2
#: Segments of a quarter circle where the land is grown round a convex corner. The chords of such an arc come
#: within cos(pi / 8) of its radius, so the land is grown by (margin + tolerance) / cos(pi / 8): every point
#: off it is at least the margin from the full-resolution shoreline.
QUAD_SEGS = 2


@dataclass(frozen=True, eq=False)
class Shore:
    """The land a boat keeps clear of: the shoreline in ``box`` grown by ``margin_m``, in ``proj``'s plane."""

    proj: Gnomonic
    land: Any  # shapely (Multi)Polygon, plane metres
    margin_m: float
    tolerance_m: float

    @property
    def polygons(self) -> list[Polygon]:
        return [p for p in getattr(self.land, "geoms", [self.land]) if isinstance(p, Polygon) and not p.is_empty]

    def on_land(self, lonlat: np.ndarray) -> np.ndarray:
        """Whether each point lies on the grown land (within the margin of the shore)."""
        xy = self.proj.forward(np.asarray(lonlat, dtype=float).reshape(-1, 2))
        return shapely.contains_xy(self.land, xy[:, 0], xy[:, 1])

    def to_water(self, lonlat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each point moved to the nearest point off the grown land (unmoved if it is off already), and how far
        each moved, metres."""
        ll = np.array(lonlat, dtype=float).reshape(-1, 2)
        moved = np.zeros(len(ll))
        inside = np.flatnonzero(self.on_land(ll))
        if not len(inside):
            return ll, moved
        xy = self.proj.forward(ll[inside])
        polys = self.polygons
        tree = shapely.STRtree(polys)
        for k, i in enumerate(inside):
            p = shapely.Point(xy[k])
            # The polygon the point is in: its boundary holds the nearest water (the land's polygons are apart).
            boundary = polys[int(tree.query(p, predicate="intersects")[0])].boundary
            for push in (2.0, 10.0, 50.0):  # out past the boundary; at a concave corner a small push falls short
                q = boundary.interpolate(boundary.project(p))
                d = np.array([q.x - p.x, q.y - p.y])
                out = np.array([q.x, q.y]) + push * d / max(float(np.hypot(*d)), 1e-9)
                if not shapely.contains_xy(self.land, out[0], out[1]):
                    break
            else:  # deep in a narrow inlet: the nearest point of the land grown a little further is water
                wider = self.land.buffer(50.0, quad_segs=QUAD_SEGS).boundary
                q = wider.interpolate(wider.project(p))
                out = np.array([q.x, q.y])
            ll[i] = self.proj.inverse(out)
            moved[i] = float(haversine(lonlat[i], ll[i]))
        return ll, moved

    def water_part(self, geometry: Any) -> Any:
        """A lon/lat region geometry less the grown land (lon/lat; empty when the region is all land)."""
        region = shapely.transform(geometry, self.proj.forward)
        sea = region.difference(shapely.clip_by_rect(self.land, *region.bounds))
        return shapely.transform(sea, self.proj.inverse)


def box_of(lonlats: np.ndarray, pad: float = PAD_DEG) -> tuple[float, float, float, float]:
    """The nodes' box widened by ``pad`` degrees, within the globe."""
    (x0, y0), (x1, y1) = lonlats.min(axis=0), lonlats.max(axis=0)
    return (max(x0 - pad, -180.0), max(y0 - pad, -90.0), min(x1 + pad, 180.0), min(y1 + pad, 90.0))


def too_large(lonlats: np.ndarray) -> bool:
    """Whether the points span more than the land's extent limit (:data:`shoreline.MAX_EXTENT_DEG`)."""
    xy = np.asarray(lonlats, dtype=float).reshape(-1, 2)
    return float(np.ptp(xy, axis=0).max()) > shoreline.MAX_EXTENT_DEG


def shore(lonlats: np.ndarray, *, margin_m: float = MARGIN_M, tolerance_m: float = TOLERANCE_M) -> Shore:
    """The grown land around points (lon, lat) that span at most :data:`shoreline.MAX_EXTENT_DEG`."""
    if not (margin_m >= 0 and tolerance_m >= 0):
        raise ValueError(f"margin and tolerance must be >= 0 metres, got {margin_m} and {tolerance_m}")
    xy = np.asarray(lonlats, dtype=float).reshape(-1, 2)
    bbox = box_of(xy)
    proj = Gnomonic((bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2)
    parts = shoreline.pieces(bbox)

    def grown(polys: list[Any], by: float) -> Any:
        if not polys:
            return Polygon()
        plane = shapely.transform(np.array(polys, dtype=object), proj.forward)
        plane = shapely.simplify(plane, tolerance_m, preserve_topology=True)
        return shapely.union_all(shapely.buffer(plane, by, quad_segs=QUAD_SEGS))

    by = (margin_m + tolerance_m) / np.cos(np.pi / (4 * QUAD_SEGS))
    land = grown(parts[1], by)
    if parts[2]:  # lakes shrink by the margin: their water keeps clear of their shore too
        land = land.difference(grown(parts[2], -by))
    if parts[3]:
        land = land.union(grown(parts[3], by))
    polys = [p for p in getattr(land, "geoms", [land]) if isinstance(p, Polygon) and not p.is_empty]
    land = shapely.orient_polygons(MultiPolygon(polys), exterior_cw=False)  # land on the left of every ring
    return Shore(proj, land, float(margin_m), float(tolerance_m))
