"""Great circles on the sphere of :data:`core.scenario.EARTH_RADIUS_M`: points along them, for drawing a leg
as it is travelled (a map or a chart plotter draws straight lines in its own projection, which part from the
great circle by up to L^2 tan(lat) / 8R over a leg of length L: 60 m over 100 km at 20 degrees)."""

from __future__ import annotations

import numpy as np

from ..scenario import haversine

#: Legs are drawn with a point at least every this many metres (the drawn line then stays within a metre).
DRAW_STEP_M = 10_000.0


def _vec(lonlat: np.ndarray) -> np.ndarray:
    lon, lat = np.radians(lonlat[..., 0]), np.radians(lonlat[..., 1])
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)


def densify(line: np.ndarray, step_m: float = DRAW_STEP_M) -> tuple[np.ndarray, np.ndarray]:
    """``line`` (lon/lat) with points added along the great circle of each leg, no leg longer than ``step_m``;
    and where each of ``line``'s points went in the result."""
    line = np.asarray(line, dtype=float).reshape(-1, 2)
    if len(line) < 2:
        return line.copy(), np.arange(len(line))
    lengths = haversine(line[:-1], line[1:])
    parts = np.maximum(1, np.ceil(lengths / step_m)).astype(int)
    out = [line[:1]]
    for (a, b), k in zip(zip(line[:-1], line[1:], strict=True), parts, strict=True):
        if k > 1:
            u, v = _vec(a), _vec(b)
            w = np.arccos(np.clip(u @ v, -1.0, 1.0))
            t = np.arange(1, k)[:, None] / k
            p = (np.sin((1 - t) * w) * u + np.sin(t * w) * v) / np.sin(w)
            out.append(np.degrees(np.c_[np.arctan2(p[:, 1], p[:, 0]), np.arcsin(np.clip(p[:, 2], -1, 1))]))
        out.append(b[None])
    where = np.r_[0, np.cumsum(parts)]
    return np.vstack(out), where
