"""The gnomonic projection: great circles are straight lines in it, so a shortest path on the sphere around
land is a polyline in its plane (Snyder, "Map Projections: A Working Manual", USGS 1987, pp. 164-168).

Coordinates are metres on the tangent plane at the centre (the sphere of :data:`core.scenario.EARTH_RADIUS_M`).
Scale grows away from the centre (1 / cos^2 of the angular distance along the radius): 3 % at 10 degrees,
which is why a scenario's plane is centred on the scenario and used only within :data:`MAX_EXTENT_DEG`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario import EARTH_RADIUS_M


@dataclass(frozen=True)
class Gnomonic:
    """The gnomonic projection centred at ``(lon0, lat0)`` degrees."""

    lon0: float
    lat0: float

    def forward(self, lonlat: np.ndarray) -> np.ndarray:
        """``(..., 2)`` lon/lat degrees to plane metres (points within 90 degrees of the centre)."""
        ll = np.radians(np.asarray(lonlat, dtype=float))
        lam, phi = ll[..., 0] - np.radians(self.lon0), ll[..., 1]
        p0 = np.radians(self.lat0)
        cosc = np.sin(p0) * np.sin(phi) + np.cos(p0) * np.cos(phi) * np.cos(lam)
        if np.any(cosc <= 0):
            raise ValueError("a point is 90 degrees or more from the projection's centre")
        x = np.cos(phi) * np.sin(lam) / cosc
        y = (np.cos(p0) * np.sin(phi) - np.sin(p0) * np.cos(phi) * np.cos(lam)) / cosc
        return EARTH_RADIUS_M * np.stack([x, y], axis=-1)

    def inverse(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2)`` plane metres back to lon/lat degrees."""
        xy = np.asarray(xy, dtype=float) / EARTH_RADIUS_M
        x, y = xy[..., 0], xy[..., 1]
        p0 = np.radians(self.lat0)
        rho = np.hypot(x, y)
        c = np.arctan(rho)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(rho > 0, y * np.sin(c) * np.cos(p0) / np.where(rho > 0, rho, 1.0), 0.0)
        phi = np.arcsin(np.clip(np.cos(c) * np.sin(p0) + ratio, -1.0, 1.0))
        lam = np.arctan2(x * np.sin(c), rho * np.cos(p0) * np.cos(c) - y * np.sin(p0) * np.sin(c))
        return np.degrees(np.stack([lam + np.radians(self.lon0), phi], axis=-1))
