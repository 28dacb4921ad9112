"""The app's one conversion of core tours to the outside world: GeoJSON, GPX waypoints and CSV weights.

Core tours are integer arrays of location indices per robot with the depots implicit (core.planning). Here they
become a GeoJSON FeatureCollection: one ``LineString`` per robot (depot -> visits -> depot, lon/lat) carrying its
length and budget in metres and the visited vertices, plus a ``Point`` for the depot. The API returns exactly
this and :mod:`app.maps` draws exactly this, so what a script reads is what the scientist saw.
"""

from __future__ import annotations

import csv
import io
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any

import numpy as np

from core.features import tour_lengths, visit_counts
from core.scenario import Scenario

#: Tours as the learner stores them (integer arrays) or as JSON gives them back (lists of vertex indices).
Tours = Sequence[np.ndarray] | Sequence[Sequence[int]]
#: A weight or feature vector, or a position: an array or a list of numbers.
Vector = np.ndarray | Sequence[float]

#: Robot colours: the Okabe-Ito palette, distinct under the common colour-vision deficiencies, in an order that
#: keeps the first robots' lines dark against the sand-coloured land and the pale sea (yellow, the lightest,
#: last). The app allows at most this many robots.
ROBOT_COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")


def tours_geojson(scenario: Scenario, tours: Tours) -> dict[str, Any]:
    """A FeatureCollection of the fleet's tours (see module docstring)."""
    arrs = [np.asarray(t, dtype=np.int64).reshape(-1) for t in tours]
    lengths = tour_lengths(scenario, arrs)
    feats: list[dict[str, Any]] = []
    for k, t in enumerate(arrs):
        coords = [scenario.start.tolist(), *scenario.points[t].tolist(), scenario.end.tolist()]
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
                },
            }
        )
    feats.append(
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": scenario.start.tolist()},
            "properties": {"kind": "depot"},
        }
    )
    return {"type": "FeatureCollection", "features": feats}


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


def tours_gpx(scenario: Scenario, tours: Tours, name: str) -> str:
    """GPX 1.1: every visited vertex as a waypoint (named by robot, order and region) and one route per robot.

    Waypoints are what a field team loads into a handheld; the routes keep the visiting order.
    """
    ns = "http://www.topografix.com/GPX/1/1"
    gpx = ET.Element("gpx", {"version": "1.1", "creator": "TourPref", "xmlns": ns})
    meta = ET.SubElement(gpx, "metadata")
    ET.SubElement(meta, "name").text = name
    if scenario.metadata.get("attribution"):
        ET.SubElement(meta, "copyright", {"author": str(scenario.metadata["attribution"])})

    def point(tag: str, parent: ET.Element, lonlat: Vector, label: str, desc: str | None = None) -> None:
        el = ET.SubElement(parent, tag, {"lat": f"{lonlat[1]:.7f}", "lon": f"{lonlat[0]:.7f}"})
        ET.SubElement(el, "name").text = label
        if desc:
            ET.SubElement(el, "desc").text = desc

    point("wpt", gpx, scenario.start, "Depot")
    for k, t in enumerate(tours):
        for j, v in enumerate(t):
            region = scenario.regions[int(scenario.point_region[v])].name
            point("wpt", gpx, scenario.points[v], f"R{k + 1}-{j + 1:02d}", region)
    for k, t in enumerate(tours):
        rte = ET.SubElement(gpx, "rte")
        ET.SubElement(rte, "name").text = f"Robot {k + 1}"
        point("rtept", rte, scenario.start, "Depot")
        for j, v in enumerate(t):
            point("rtept", rte, scenario.points[v], f"R{k + 1}-{j + 1:02d}")
        point("rtept", rte, scenario.end, "Depot")
    ET.indent(gpx)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(gpx, encoding="unicode") + "\n"
