"""The app's one conversion of core tours to the outside world: GeoJSON, GPX, mission files and CSV weights.

Core tours are integer arrays of location indices per robot with the depots implicit (core.planning). Here they
become a GeoJSON FeatureCollection: one ``LineString`` per robot (its start -> visits -> its end, lon/lat, as
travelled: by water through the turn points of its routes, and with points along each great circle so that a
map's straight lines follow it) carrying its length and budget in metres, the visited vertices and where its
stops are among its coordinates, plus a ``Point`` for every distinct start or end point (``kind: "depot"``, with
the robots that start and end there). The API returns exactly this and
:mod:`app.maps` draws exactly this, so what a script reads is what the scientist saw. :func:`waypoints` is the
same plan as the field team's table: every robot's stops in order with leg and cumulative distances.

What goes to the field is one list per robot, :func:`route_points`: its stops (start, visits, end) and between
them the ``via`` points (the water route's turn points round land, and points along each great circle). The GPX
routes are these points, and so is each robot's mission for its autopilot (:func:`mission_waypoints`, the
``QGC WPL 110`` file ArduPilot's ground stations load, and :func:`mission_plan`, QGroundControl's ``.plan``):
home at the robot's start, then a waypoint per point after it, so a boat going from one to the next keeps to
the route the planner checked clear of land.
"""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from core.features import tour_lengths, visit_counts
from core.geography.sphere import densify
from core.scenario import Scenario

#: Tours as the learner stores them (integer arrays) or as JSON gives them back (lists of vertex indices).
Tours = Sequence[np.ndarray] | Sequence[Sequence[int]]
#: A weight or feature vector, or a position: an array or a list of numbers.
Vector = np.ndarray | Sequence[float]

#: Robot colours: the Okabe-Ito palette, distinct under the common colour-vision deficiencies, in an order that
#: keeps the first robots' lines dark against the sand-coloured land and the pale sea (yellow, the lightest,
#: last). The app allows at most this many robots.
ROBOT_COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")


def route_nodes(scenario: Scenario, k: int, tour: np.ndarray) -> list[int]:
    """Robot ``k``'s nodes in order: its start, the vertices it visits, its end."""
    return [int(scenario.start_nodes[k]), *(int(v) for v in tour), int(scenario.end_nodes[k])]


def travelled(scenario: Scenario, nodes: Sequence[int]) -> tuple[np.ndarray, list[np.ndarray]]:
    """A tour through ``nodes`` as travelled: its stops and, between each two, the turn points of the leg."""
    turns = [scenario.path([a, b])[1:-1] for a, b in zip(nodes[:-1], nodes[1:], strict=True)]
    return scenario.nodes[list(nodes)], turns


def drawn(scenario: Scenario, nodes: Sequence[int]) -> tuple[list[list[float]], list[int]]:
    """The line a map draws for a tour through ``nodes`` (:func:`travelled`, each leg's great circle with a point
    at least every :data:`core.geography.sphere.DRAW_STEP_M`), and the index of each stop in it."""
    stops, turns = travelled(scenario, nodes)
    parts, where, at = [], [], 0
    for j, stop in enumerate(stops):
        parts.append(stop[None])
        where.append(at)
        at += 1
        if j < len(turns):
            parts.append(turns[j])
            at += len(turns[j])
    line, moved = densify(np.vstack(parts))
    return line.tolist(), [int(moved[i]) for i in where]


def tours_geojson(scenario: Scenario, tours: Tours) -> dict[str, Any]:
    """A FeatureCollection of the fleet's tours (see module docstring)."""
    arrs = [np.asarray(t, dtype=np.int64).reshape(-1) for t in tours]
    lengths = tour_lengths(scenario, arrs)
    feats: list[dict[str, Any]] = []
    for k, t in enumerate(arrs):
        coords, stops = drawn(scenario, route_nodes(scenario, k, t))
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": {
                    "kind": "tour",
                    "robot": k + 1,
                    "colour": ROBOT_COLOURS[k % len(ROBOT_COLOURS)],
                    "length_m": round(float(lengths[k]), 1),
                    "budget_m": round(float(scenario.budgets[k]), 1),
                    "vertices": [int(v) for v in t],
                    "regions": [int(scenario.point_region[v]) for v in t],
                    "stops": stops,
                    "travel": scenario.travel,
                },
            }
        )
    for xy, starts, ends in depot_points(scenario):
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": xy},
                "properties": {
                    "kind": "depot",
                    "name": depot_label(scenario, starts, ends),
                    "starts": starts,
                    "ends": ends,
                },
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def depot_points(scenario: Scenario) -> list[tuple[list[float], list[int], list[int]]]:
    """Every distinct start or end point: ``(lon/lat, robots starting there, robots ending there)``, robots
    numbered from 1, in the order robot 1's start, robot 1's end, robot 2's start, ..."""
    out: dict[tuple[float, float], tuple[list[int], list[int]]] = {}
    for k in range(scenario.n_robots):
        for xy, slot in ((scenario.starts[k], 0), (scenario.ends[k], 1)):
            out.setdefault((float(xy[0]), float(xy[1])), ([], []))[slot].append(k + 1)
    return [([x, y], starts, ends) for (x, y), (starts, ends) in out.items()]


def depot_label(scenario: Scenario, starts: Sequence[int], ends: Sequence[int]) -> str:
    """A start or end point's name: "Depot" where the whole fleet starts and ends, else which robots use it."""
    every = list(range(1, scenario.n_robots + 1))
    if list(starts) == every and list(ends) == every:
        return "Depot"
    named = (("Start", starts), ("End", ends))
    return "; ".join(f"{what} " + ", ".join(f"R{r}" for r in robots) for what, robots in named if robots)


def waypoints(scenario: Scenario, tours: Tours) -> list[list[dict[str, Any]]]:
    """Per robot, its stops in order: start, every visited vertex, end, each with ``lon``/``lat``, the region
    (None at the start and end), and the leg from the stop before and the distance so far in km (the planner's
    metric: by water the route round land, by air the great circle)."""
    out = []
    for k, t in enumerate(tours):
        t = np.asarray(t, dtype=np.int64).reshape(-1)
        nodes = [int(scenario.start_nodes[k]), *t.tolist(), int(scenario.end_nodes[k])]
        legs = [0.0, *(float(scenario.dist[a, b]) for a, b in zip(nodes[:-1], nodes[1:], strict=True))]
        cum = np.cumsum(legs)
        xy = [scenario.starts[k], *scenario.points[t], scenario.ends[k]]
        rows = []
        for j, (x, y) in enumerate(xy):
            last = j == len(xy) - 1
            stop = "Start" if j == 0 else "End" if last else f"R{k + 1}-{j:02d}"
            region = None if j == 0 or last else scenario.regions[int(scenario.point_region[t[j - 1]])].name
            rows.append(
                {
                    "stop": stop,
                    "region": region,
                    "lon": round(float(x), 5),
                    "lat": round(float(y), 5),
                    "leg_km": round(legs[j] / 1000, 2),
                    "total_km": round(float(cum[j]) / 1000, 2),
                }
            )
        out.append(rows)
    return out


def visits_per_region(scenario: Scenario, tours: Tours) -> list[dict[str, Any]]:
    """``psi`` as a list of ``{region, name, visits, vertices}`` (vertices = how many the region has)."""
    psi = visit_counts(scenario, [np.asarray(t, dtype=np.int64) for t in tours])
    sizes = np.bincount(scenario.point_region, minlength=scenario.n_regions)
    return [
        {"region": i, "name": r.name, "visits": int(psi[i]), "vertices": int(sizes[i])}
        for i, r in enumerate(scenario.regions)
    ]


def feature_list(scenario: Scenario, phi: Vector) -> list[dict[str, Any]]:
    """phi(T) as ``[{region, gamma, value}]`` in core's region-major order, so a script can compute R(T, w)."""
    return [
        {"region": name, "gamma": g, "value": float(v)}
        for (name, g), v in zip(scenario.feature_labels(), phi, strict=True)
    ]


def weights_table(scenario: Scenario, w: Vector) -> list[dict[str, Any]]:
    """The learned weights per (region, decay), region-major."""
    return [
        {"region_index": i // len(scenario.gammas), "region": name, "gamma": g, "weight": float(v)}
        for i, ((name, g), v) in enumerate(zip(scenario.feature_labels(), w, strict=True))
    ]


def weights_csv(scenario: Scenario, w: Vector) -> str:
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(["region_index", "region", "gamma", "weight"])
    for row in weights_table(scenario, w):
        out.writerow([row["region_index"], row["region"], row["gamma"], f"{row['weight']:.10g}"])
    return buf.getvalue()


class RoutePoint(NamedTuple):
    """One point of a robot's route as exported: ``lon``/``lat``, ``kind`` ``stop`` (its start, a visited
    vertex, its end) or ``via`` (a turn point round land, or a point along a leg's great circle), and a name."""

    lon: float
    lat: float
    kind: str
    name: str


def route_points(scenario: Scenario, k: int, tour: np.ndarray | Sequence[int]) -> list[RoutePoint]:
    """Robot ``k``'s route in order, as every export of one robot gives it: its start, then each leg's via
    points (the turn points of its water route and, along each great circle, a point at least every
    :data:`core.geography.sphere.DRAW_STEP_M`) and the stop it reaches, up to its end.

    Between two consecutive points the route is a straight leg of at most ``DRAW_STEP_M``, so a plotter's or an
    autopilot's straight line between them is within a metre of the great circle the planner checked clear of
    land (the gap grows with the square of the leg: 60 m over 100 km at 20 degrees of latitude).
    """
    t = np.asarray(tour, dtype=np.int64).reshape(-1)
    nodes = route_nodes(scenario, k, t)
    stops, turns = travelled(scenario, nodes)
    names = [
        "Depot" if scenario.single_depot else f"Start R{k + 1}",
        *(f"R{k + 1}-{j + 1:02d}" for j in range(len(nodes) - 2)),
        "Depot" if scenario.single_depot else f"End R{k + 1}",
    ]
    out: list[RoutePoint] = []
    for j, stop in enumerate(stops):
        out.append(RoutePoint(float(stop[0]), float(stop[1]), "stop", names[j]))
        if j < len(turns):
            via, _ = densify(np.vstack([stop, turns[j], stops[j + 1]]))
            out.extend(RoutePoint(float(q[0]), float(q[1]), "via", "via") for q in via[1:-1])
    return out


def tours_gpx(scenario: Scenario, tours: Tours, name: str) -> str:
    """GPX 1.1: every visited vertex as a waypoint (named by robot, order and region) and one route per robot.

    Waypoints are what a field team loads into a handheld; the routes keep the visiting order, with the stops
    (``<type>stop</type>``) and between them the points the route passes (``<type>via</type>``: where a water
    route turns round land, and along each great circle), so a robot that follows the route stays in water
    (:func:`route_points`).
    """
    ns = "http://www.topografix.com/GPX/1/1"
    gpx = ET.Element("gpx", {"version": "1.1", "creator": "TourPref", "xmlns": ns})
    meta = ET.SubElement(gpx, "metadata")
    ET.SubElement(meta, "name").text = name
    if scenario.metadata.get("attribution"):
        ET.SubElement(meta, "copyright", {"author": str(scenario.metadata["attribution"])})

    def point(
        tag: str, parent: ET.Element, lonlat: Vector, label: str, desc: str | None = None, kind: str | None = None
    ) -> None:
        el = ET.SubElement(parent, tag, {"lat": f"{lonlat[1]:.7f}", "lon": f"{lonlat[0]:.7f}"})
        ET.SubElement(el, "name").text = label
        if desc:
            ET.SubElement(el, "desc").text = desc
        if kind:
            ET.SubElement(el, "type").text = kind

    for xy, starts, ends in depot_points(scenario):
        point("wpt", gpx, xy, depot_label(scenario, starts, ends))
    for k, t in enumerate(tours):
        for j, v in enumerate(t):
            region = scenario.regions[int(scenario.point_region[v])].name
            point("wpt", gpx, scenario.points[v], f"R{k + 1}-{j + 1:02d}", region)
    for k, t in enumerate(tours):
        rte = ET.SubElement(gpx, "rte")
        ET.SubElement(rte, "name").text = f"Robot {k + 1}"
        for p in route_points(scenario, k, np.asarray(t, dtype=np.int64)):
            point("rtept", rte, (p.lon, p.lat), p.name, kind=p.kind)
    ET.indent(gpx)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(gpx, encoding="unicode") + "\n"


# -- mission files for the boat's autopilot -------------------------------------------------------------------
#: MAVLink numbers the mission files use (common.xml): MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL and
#: MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_AUTOPILOT_ARDUPILOTMEGA and MAV_TYPE_SURFACE_BOAT.
MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SURFACE_BOAT = 11
#: The speed a QGroundControl plan states (m/s): ArduPilot Rover's default WP_SPEED. The autopilot's own
#: parameters decide how fast the boat goes; the plan's figure only feeds QGroundControl's time estimates.
CRUISE_SPEED_M_S = 2.0


def mission_items(scenario: Scenario, tours: Tours, robot: int) -> tuple[RoutePoint, list[RoutePoint]]:
    """Robot ``robot`` (numbered from 1)'s mission: its home (its start) and the waypoints after it, every
    point of :func:`route_points` but the start, via points included, so a boat that goes from waypoint to
    waypoint keeps to the water route, and ends at the robot's end point."""
    points = route_points(scenario, robot - 1, np.asarray(tours[robot - 1], dtype=np.int64))
    return points[0], points[1:]


def mission_waypoints(scenario: Scenario, tours: Tours, robot: int) -> str:
    """The mission as a ``QGC WPL 110`` file (what ArduPilot's ground stations and pymavlink load): tab
    separated, row 0 the home position (current 1, frame 0), then one MAV_CMD_NAV_WAYPOINT per point in
    order, frame 3 (relative altitude), altitude 0, auto-continue 1, lat/lon with 8 decimals."""
    home, items = mission_items(scenario, tours, robot)

    def row(seq: int, current: int, frame: int, p: RoutePoint) -> str:
        cols = [seq, current, frame, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, f"{p.lat:.8f}", f"{p.lon:.8f}", 0, 1]
        return "\t".join(str(c) for c in cols)

    rows = [row(0, 1, MAV_FRAME_GLOBAL, home)]
    rows += [row(i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, p) for i, p in enumerate(items, start=1)]
    return "QGC WPL 110\n" + "\n".join(rows) + "\n"


def mission_plan(scenario: Scenario, tours: Tours, robot: int) -> dict[str, Any]:
    """The mission as QGroundControl's ``.plan`` JSON (ArduPilot, a surface boat): the home position and one
    ``SimpleItem`` waypoint (command 16, frame 3, altitude 0) per point in order, no fence, no rally points."""
    home, items = mission_items(scenario, tours, robot)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": MAV_TYPE_SURFACE_BOAT,
            "cruiseSpeed": CRUISE_SPEED_M_S,
            "hoverSpeed": CRUISE_SPEED_M_S,
            "plannedHomePosition": [round(home.lat, 8), round(home.lon, 8), 0],
            "items": [
                {
                    "type": "SimpleItem",
                    "command": MAV_CMD_NAV_WAYPOINT,
                    "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    "params": [0, 0, 0, None, round(p.lat, 8), round(p.lon, 8), 0],
                    "autoContinue": True,
                    "doJumpId": i,
                }
                for i, p in enumerate(items, start=1)
            ],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
