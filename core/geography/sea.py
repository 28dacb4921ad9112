"""A scenario at sea: its points placed in water, its water routes, and the record that rebuilds it.

A scenario that travels by water keeps every node off the grown land (:mod:`core.geography.shore`):
observation vertices are sampled in each region less the land, and a point given on land (a depot on the
quay, a region's Point feature on an islet) is moved to the nearest water, by at most :data:`MAX_MOVE_M` (a
point further inland is a mistake in the file, and refused naming it). Every move is recorded in the
scenario's metadata, and so is every vertex with no water route from its robot's start (a lake, an enclosed
lagoon); a region or a depot with none is refused.

The routes take seconds on a map of hundreds of regions, so the app stores them with the scenario:
:func:`pack` writes what a rebuild needs (the nodes as placed, their regions, the routes) and
:func:`core.io.geojson.from_geojson` takes it back instead of placing and routing again.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..scenario import Scenario, ScenarioError
from . import shoreline
from .shore import MARGIN_M, TOLERANCE_M, Shore, shore, too_large
from .water import UNREACHABLE, SeaRoutes, routes

#: How travel is measured: ``water`` keeps clear of land, ``air`` flies straight (the paper's setting).
TRAVEL = ("water", "air")
#: The furthest a point given on land is moved to reach water, metres; one further inland is refused.
MAX_MOVE_M = 2000.0


@dataclass
class Placement:
    """Where points go in water, and a note of every point moved (for the scenario's metadata)."""

    shore: Shore
    moves: list[dict[str, Any]]

    def place(self, lonlat: np.ndarray, labels: Sequence[str]) -> np.ndarray:
        labels = list(labels)
        """The points moved off the land; raises :class:`ScenarioError` naming a point too far inland."""
        moved, metres = self.shore.to_water(lonlat)
        for k in map(int, np.flatnonzero(metres > 0)):
            if metres[k] > MAX_MOVE_M:
                raise ScenarioError(
                    f"{labels[k]} at ({lonlat[k][0]:.5f}, {lonlat[k][1]:.5f}) is on land, {metres[k] / 1000:.1f} km "
                    f"from water a boat can reach (at most {MAX_MOVE_M / 1000:g} km is moved): place it at sea, or "
                    "plan this scenario with travel 'air'"
                )
            self.moves.append(
                {
                    "what": labels[k],
                    "from": [round(float(v), 6) for v in lonlat[k]],
                    "to": [round(float(v), 6) for v in moved[k]],
                    "metres": round(float(metres[k]), 1),
                }
            )
        return moved


def placement(
    positions: np.ndarray, *, margin_m: float = MARGIN_M, tolerance_m: float = TOLERANCE_M
) -> Placement | str:
    """Where a scenario spanning ``positions`` (lon, lat) places its points in water, or, beyond the land's
    extent limit, the reason it plans in straight lines instead."""
    xy = np.asarray(positions, dtype=float).reshape(-1, 2)
    if too_large(xy):
        span = float(np.ptp(xy, axis=0).max())
        return (
            f"the scenario spans {span:.1f} degrees, more than the {shoreline.MAX_EXTENT_DEG:g} degrees the "
            "shoreline is read for, so it is planned in straight lines (travel 'air')"
        )
    return Placement(shore(xy, margin_m=margin_m, tolerance_m=tolerance_m), [])


def route(scenario: Scenario, place: Placement) -> Scenario:
    """``scenario`` (its nodes in water) with its water routes; raises :class:`ScenarioError` naming a region or a
    start that no water route reaches, and records vertices that are unreachable."""
    r = routes(scenario.nodes, place.shore)
    L = scenario.n_points
    out = r.dist[scenario.start_nodes][:, :L] >= UNREACHABLE
    far = np.all(out, axis=0)  # no robot reaches it from its start
    names = scenario.region_names
    for i, verts in enumerate(scenario.region_vertices):
        if len(verts) and far[verts].all():
            raise ScenarioError(
                f"region {names[i]!r}: no water route reaches it from the robots' start (a lake or an enclosed "
                "lagoon?): remove it, or plan this scenario with travel 'air'"
            )
    for k, (s, e) in enumerate(zip(scenario.start_nodes, scenario.end_nodes, strict=True)):
        if r.dist[s, e] >= UNREACHABLE:
            raise ScenarioError(f"robot {k + 1}: no water route from its start to its end")
    note = water_note(place, r)
    note["unreachable"] = [{"region": names[scenario.point_region[v]], "vertex": int(v)} for v in np.flatnonzero(far)]
    meta = {**scenario.metadata, "travel": note}
    return replace(scenario, routes=r, metadata=meta)


def water_note(place: Placement, r: SeaRoutes) -> dict[str, Any]:
    return {
        "mode": "water",
        "margin_m": place.shore.margin_m,
        "tolerance_m": place.shore.tolerance_m,
        "moved": list(place.moves),
        "blocked_legs": int(r.stats.get("blocked", 0)),
        "legs": int(r.stats.get("pairs", 0)),
    }


def pack(scenario: Scenario) -> bytes:
    """What rebuilds ``scenario`` with :func:`core.io.geojson.from_geojson` without placing and routing again."""
    r = scenario.routes
    if r is None:
        raise ValueError("the scenario has no water routes to store")
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        points=scenario.points,
        point_region=scenario.point_region,
        starts=scenario.starts,
        ends=scenario.ends,
        nodes=r.nodes,
        dist=r.dist,
        offsets=r.offsets,
        turns=r.turns,
        params=np.array([r.margin_m, r.tolerance_m]),
        note=np.array(json.dumps(scenario.metadata.get("travel", {}))),
    )
    return buf.getvalue()


@dataclass(frozen=True)
class Stored:
    """A scenario's water placement and routes as :func:`pack` wrote them."""

    points: np.ndarray
    point_region: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    routes: SeaRoutes
    note: dict[str, Any]


def unpack(data: bytes) -> Stored:
    try:
        with np.load(io.BytesIO(data)) as z:
            margin, tol = (float(v) for v in z["params"])
            r = SeaRoutes(z["nodes"], z["dist"], z["offsets"], z["turns"], margin, tol)
            return Stored(z["points"], z["point_region"], z["starts"], z["ends"], r, json.loads(str(z["note"])))
    except (OSError, KeyError, ValueError) as exc:
        raise ScenarioError(f"the stored water routes cannot be read ({exc})") from None


def straight_note(reason: str) -> dict[str, Any]:
    return {"mode": "air", "reason": reason}
