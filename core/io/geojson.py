"""GeoJSON scenarios: regions of interest read from a FeatureCollection, observation vertices sampled inside
their polygons (paper Section V-A: 1-5 vertices per region), and the built-in scenarios read from GeoJSON files:
the 17 GBR Marine National Park zones of the paper's real-world experiment, the reef-scale Green Zones nearest
Townsville, and the demo that ships with the package. :func:`regions_geojson` writes a scenario's regions back.

Start and end points (the GTOP's ``s_k`` and ``e_k``, paper Section II) may travel in the same file as Point
features whose ``properties.role`` is ``"depot"`` (start and end), ``"start"`` or ``"end"``; with
``properties.robot`` (1, 2, ...) the point is that robot's, without it the whole fleet's depot. Such features
are not regions (:func:`split_depots`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..geography import sea
from ..geography.sea import Placement
from ..scenario import VERTICES_PER_REGION, Region, Scenario, ScenarioError, as_pair, build, check_lonlat, haversine

_NAME_KEYS = ("name", "Name", "NAME_LONG", "PERMIT_DES", "NAME", "title", "id")


def load_regions(
    source: str | Path | Mapping[str, Any],
    *,
    seed: int = 0,
    vertices: tuple[int, int] = VERTICES_PER_REGION,
    name_property: str | None = None,
    max_regions: int | None = None,
    place: Placement | None = None,
) -> tuple[list[Region], np.ndarray, np.ndarray]:
    """Read regions of interest from a GeoJSON FeatureCollection and place observation vertices.

    Polygon and MultiPolygon features get ``vertices[0]..vertices[1]`` vertices (the count drawn per region)
    placed uniformly at random inside the polygon, reproducibly from ``seed``. Sampling is uniform in lon/lat,
    which is uniform in area to within ``cos(latitude)`` across one region: negligible for regions a robot
    visits. Point features give one vertex at the point; MultiPoint features one vertex per point.

    Invalid polygons (self-intersections) are repaired with shapely's ``make_valid``, keeping the polygonal
    part; a feature with nothing polygonal left is rejected naming the feature. Returns
    ``(regions, points, point_region)``.

    With ``place`` (travel by water, :mod:`core.geography.sea`) vertices are sampled in each polygon less the
    land, and Point vertices on land are moved to water, as are the vertices of a region all within the margin
    of the shore; a region further inland is rejected naming it.
    """
    features = _read_features(source, name_property=name_property, max_regions=max_regions)
    points, owner = _place_vertices(features, seed=seed, vertices=vertices, place=place)
    return [f.region for f in features], points, owner


@dataclass(frozen=True)
class _Feature:
    """A region as read (and repaired): the region, its shapely geometry, the label errors name it by."""

    region: Region
    geom: Any
    label: str
    points: bool  # a Point or MultiPoint feature: its positions are its vertices


def _read_features(
    source: str | Path | Mapping[str, Any], *, name_property: str | None, max_regions: int | None
) -> list[_Feature]:
    """The regions of a FeatureCollection, checked and repaired (see :func:`load_regions`)."""
    import shapely
    from shapely.geometry import shape

    data = _read_geojson(source)
    feats = data.get("features") if isinstance(data, Mapping) else None
    if not isinstance(data, Mapping) or data.get("type") != "FeatureCollection" or not isinstance(feats, list):
        raise ScenarioError("expected a GeoJSON FeatureCollection with a 'features' list")
    if not feats:
        raise ScenarioError("the FeatureCollection has no features: at least one region is needed")
    if max_regions is not None and len(feats) > max_regions:
        raise ScenarioError(f"{len(feats)} regions given, at most {max_regions} are allowed")
    out: list[_Feature] = []
    for k, feat in enumerate(feats):
        label = f"feature {k}"
        if not isinstance(feat, Mapping) or feat.get("type") != "Feature":
            raise ScenarioError(f"{label}: not a GeoJSON Feature")
        props = feat.get("properties") or {}
        if not isinstance(props, Mapping):
            raise ScenarioError(f"{label}: 'properties' must be an object")
        name = _feature_name(props, name_property, default=f"Region {k + 1}")
        label = f"feature {k} ({name!r})"
        geom_json = feat.get("geometry")
        if not isinstance(geom_json, Mapping):
            raise ScenarioError(f"{label}: missing geometry")
        gtype = geom_json.get("type")
        if gtype not in ("Polygon", "MultiPolygon", "Point", "MultiPoint"):
            raise ScenarioError(f"{label}: geometry type {gtype!r} is not supported (Polygon, MultiPolygon, Point)")
        try:
            geom = shape({"type": gtype, "coordinates": _planar(geom_json.get("coordinates"))})
        except Exception as exc:  # shapely raises several types for malformed coordinates
            raise ScenarioError(f"{label}: malformed {gtype} coordinates ({exc})") from None
        coords = shapely.get_coordinates(geom)
        if coords.size == 0:
            raise ScenarioError(f"{label}: empty geometry")
        check_lonlat(coords, label)
        points = gtype in ("Point", "MultiPoint")
        if not points:
            if not geom.is_valid:
                # "structure": shells unioned, holes subtracted, collapsed rings dropped. The default "linework"
                # method ran for minutes on a 600-position MultiPolygon of crossing rings (a request held that
                # long); this one takes milliseconds on it.
                try:
                    geom = _polygonal_part(shapely.make_valid(geom, method="structure"))
                except shapely.errors.GEOSException:  # nothing polygonal GEOS can build from these rings
                    geom = None
                if geom is None or geom.is_empty or geom.area <= 0:
                    raise ScenarioError(f"{label}: invalid polygon that cannot be repaired")
            if geom.area <= 0:
                raise ScenarioError(f"{label}: polygon has zero area")
        region = Region(name=name, geometry=shapely.geometry.mapping(geom), properties=dict(props))
        out.append(_Feature(region, geom, label, points))
    return out


def _place_vertices(
    features: Sequence[_Feature], *, seed: int, vertices: tuple[int, int], place: Placement | None
) -> tuple[np.ndarray, np.ndarray]:
    """Every region's observation vertices (see :func:`load_regions`) and the region of each."""
    import shapely

    lo, hi = int(vertices[0]), int(vertices[1])
    if not (1 <= lo <= hi):
        raise ScenarioError(f"vertices per region must satisfy 1 <= low <= high, got {vertices}")
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    for f in features:
        if f.points:
            xy = shapely.get_coordinates(f.geom)[:, :2]
        else:
            where = f.geom
            if place is not None:
                sea_part = _polygonal_part(place.shore.water_part(f.geom))
                # A region all within the margin of the shore keeps its points, moved just off it (refused, naming
                # it, when they are further inland than a point is moved).
                if sea_part is not None and not sea_part.is_empty and sea_part.area > 0:
                    where = sea_part
            xy = _sample_in_polygon(where, int(rng.integers(lo, hi + 1)), rng)
            if where is not f.geom:
                pts.append(xy)
                continue
        if place is not None:
            xy = place.place(xy, [f"{f.label}, point {j + 1}" for j in range(len(xy))])
        pts.append(xy)
    owner = np.concatenate([np.full(len(xy), i) for i, xy in enumerate(pts)])
    return np.vstack(pts), owner


#: ``properties.role`` of a Point feature that places a start or end point instead of a region.
DEPOT_ROLES = ("depot", "start", "end")


def robot_number(robot: Any, label: str) -> int | None:
    """A feature's ``properties.robot``: ``None`` when absent (or null), else a whole number from 1 (``2.0``
    is 2: GIS tools write number attributes as decimals), or a :class:`ScenarioError` naming the feature."""
    if robot is None:
        return None
    whole = isinstance(robot, int) or (isinstance(robot, float) and robot.is_integer())
    if isinstance(robot, bool) or not whole or robot < 1:
        raise ScenarioError(f"{label}: robot must be a whole number from 1, got {robot!r}")
    return int(robot)


def split_depots(data: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A FeatureCollection split into its regions and its start/end points.

    Returns ``(regions, points)``: ``regions`` the collection without the features that have a
    ``properties.role`` in :data:`DEPOT_ROLES`; ``points`` maps ``"depot"`` to the fleet's ``[lon, lat]`` (if
    given) and ``(role, robot)`` keys (robot numbered from 1) to each robot's own. Raises
    :class:`ScenarioError` naming the feature for a role point that is not one Point or names a robot twice, and
    for a robot number (on any feature) that is not a whole number from 1.
    """
    feats = data.get("features")
    if not isinstance(feats, list):
        return dict(data), {}
    keep, points = [], {}
    for k, feat in enumerate(feats):
        props = feat.get("properties") if isinstance(feat, Mapping) else None
        label = f"feature {k}"
        robot = robot_number(props.get("robot") if isinstance(props, Mapping) else None, label)
        if not isinstance(props, Mapping) or props.get("role") is None:
            keep.append(feat)  # a region: its robot (checked, so a slip is not silently dropped) is not used
            continue
        role = props["role"]
        if role not in DEPOT_ROLES:
            raise ScenarioError(f"{label}: role must be one of {list(DEPOT_ROLES)}, got {role!r}")
        geom = feat.get("geometry")
        coords = geom.get("coordinates") if isinstance(geom, Mapping) and geom.get("type") == "Point" else None
        if not isinstance(coords, list) or len(coords) not in (2, 3):
            raise ScenarioError(f"{label}: a {role} must be a Point geometry [longitude, latitude]")
        xy = as_pair(coords[:2], f"{label} ({role})")
        check_lonlat(xy[None], f"{label} ({role})")
        if robot is None:
            if role != "depot":
                raise ScenarioError(f"{label}: a {role} needs the robot it belongs to (properties.robot: 1, 2, ...)")
            key: Any = "depot"
        else:
            key = (role, robot)
        if key in points:
            raise ScenarioError(f"{label}: a second {role}" + ("" if key == "depot" else f" for robot {robot}"))
        points[key] = xy.tolist()
    return {**data, "features": keep}, points


def fleet_depots(points: Mapping[Any, Any], depot: Sequence[float] | None) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, ends)``, one row per robot, from :func:`split_depots`'s points and the fleet's ``depot``.

    Robot ``k``'s start is its ``start``, else its ``depot``, else the fleet's depot; its end is its ``end``,
    else its ``depot``, else its own start if it has one (a closed tour), else the fleet's depot. Without
    per-robot points there is one robot at the fleet's depot. ``depot`` overrides the file's fleet depot.
    """
    common = depot if depot is not None else points.get("depot")
    robots = max((key[1] for key in points if key != "depot"), default=1)
    starts, ends = [], []
    for r in range(1, robots + 1):
        own = points.get(("start", r), points.get(("depot", r)))
        start = own if own is not None else common
        if start is None:
            raise ScenarioError(
                f"robot {r} has no start: give it a Point with role 'start' (or 'depot') and robot {r}, "
                "or give the fleet a depot"
            )
        end = points.get(("end", r), points.get(("depot", r), own if own is not None else common))
        if end is None:
            raise ScenarioError(f"robot {r} has no end: give it a Point with role 'end' and robot {r}")
        starts.append(start)
        ends.append(end)
    return np.asarray(starts, dtype=float), np.asarray(ends, dtype=float)


def _read_geojson(source: str | Path | Mapping[str, Any]) -> Any:
    if not isinstance(source, (str, Path)):
        return source  # already-parsed JSON (an upload); its shape is checked by the caller
    path = Path(source)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such file")
    text = path.read_text(encoding="utf-8", errors="replace")
    if not text.strip():
        raise ScenarioError(f"{path}: the file is empty")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None


def _planar(coords: Any) -> Any:
    """GeoJSON coordinates with every position cut to ``[lon, lat]``, rounded to 1e-9 degrees.

    A position may carry an altitude (RFC 7946 section 3.1.1), which planning on the sea surface ignores; cutting
    each position on its own also reads a geometry that mixes 2- and 3-number positions, which shapely refuses
    as a ragged array. Anything that is not a list of positions is passed on for shapely to refuse.
    """
    if isinstance(coords, list) and coords and not isinstance(coords[0], list):
        # Rounded to 1e-9 degrees (0.1 mm): below that a position means nothing at sea, and GEOS's repair of an
        # invalid ring whose coordinates span hundreds of orders of magnitude (1e-214 next to 150) ran for minutes.
        return [round(c, 9) if isinstance(c, float) else c for c in coords[:2]]
    if isinstance(coords, list):
        return [_planar(c) for c in coords]
    return coords


def _feature_name(props: Mapping[str, Any], key: str | None, default: str) -> str:
    keys = (key,) if key else _NAME_KEYS
    for k in keys:
        v = props.get(k)
        if isinstance(v, (str, int, float)) and str(v).strip():
            return str(v).strip()
    return default


def _polygonal_part(geom: Any) -> Any:
    """The polygonal part of a geometry that ``make_valid`` may have turned into a collection."""
    from shapely.geometry import GeometryCollection, MultiPolygon, Polygon
    from shapely.ops import unary_union

    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    if isinstance(geom, GeometryCollection):
        polys = [g for g in geom.geoms if isinstance(g, (Polygon, MultiPolygon))]
        return unary_union(polys) if polys else None
    return None


def _sample_in_polygon(geom: Any, k: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` points uniform in ``geom`` by rejection from its bounding box (vectorised, bounded tries)."""
    import shapely

    minx, miny, maxx, maxy = geom.bounds
    got: list[np.ndarray] = []
    need = k
    for _ in range(50):
        cand = rng.uniform((minx, miny), (maxx, maxy), size=(max(64, 8 * need), 2))
        inside = cand[shapely.contains_xy(geom, cand[:, 0], cand[:, 1])]
        got.append(inside[:need])
        need -= len(got[-1])
        if need <= 0:
            break
    out = np.vstack(got) if got else np.empty((0, 2))
    if len(out) < k:  # extremely thin polygon: fall back to points guaranteed inside
        rp = np.array(geom.representative_point().coords[0])
        out = np.vstack([out, np.repeat(rp[None], k - len(out), axis=0)])
    return out


def from_geojson(
    source: str | Path | Mapping[str, Any],
    depot: Sequence[float] | None = None,
    *,
    robots: int | None = None,
    budget: float | Sequence[float] | None = None,
    budget_factor: float = 2.0,
    seed: int = 0,
    vertices: tuple[int, int] = VERTICES_PER_REGION,
    name: str | None = None,
    name_property: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    max_regions: int | None = None,
    travel: str = "air",
    margin_m: float = sea.MARGIN_M,
    stored: bytes | None = None,
) -> Scenario:
    """A geographic scenario from a GeoJSON file of regions and a depot ``(lon, lat)``.

    The file may place the depot and each robot's start and end (:func:`split_depots`); ``depot`` is the
    fleet's depot, overriding the file's. A file placing points for robots ``1..K`` plans ``K`` robots
    (``robots``, if given, must agree); otherwise ``robots`` robots (default 1) share the depot.

    ``travel`` is ``"air"`` (straight legs, the paper's setting) or ``"water"`` (routes that keep ``margin_m``
    off the shoreline: :mod:`core.geography.sea`; the app's default for uploads); a water scenario too large
    for the shoreline is planned in straight lines and its metadata says why (``metadata["travel"]``).
    ``stored`` (:func:`core.geography.sea.pack` of the same file, depot and seed) rebuilds a water scenario
    without placing and routing again.
    """
    if travel not in sea.TRAVEL:
        raise ScenarioError(f"travel must be one of {list(sea.TRAVEL)}, got {travel!r}")
    data = _read_geojson(source)
    if depot is not None:
        depot = as_pair(depot, "depot").tolist()
        check_lonlat(np.asarray(depot)[None], "depot")
    regions_fc, places = split_depots(data) if isinstance(data, Mapping) else (data, {})
    if depot is None and not places:
        raise ScenarioError("no depot: give one, or add a Point feature with properties.role 'depot'")
    starts, ends = fleet_depots(places, depot)
    if any(key != "depot" for key in places):
        if robots is not None and robots != len(starts):
            raise ScenarioError(f"the file places start and end points for {len(starts)} robots, not {robots}")
    else:
        starts, ends = np.repeat(starts, robots or 1, axis=0), np.repeat(ends, robots or 1, axis=0)
    meta = dict(metadata or {})
    kept = sea.unpack(stored) if stored is not None and travel == "water" else None
    place: Placement | None = None
    features = _read_features(regions_fc, name_property=name_property, max_regions=max_regions)
    regions = [f.region for f in features]
    if travel == "water" and kept is None:
        found = sea.placement(np.vstack([_positions(regions), starts, ends]), margin_m=margin_m)
        if isinstance(found, str):
            meta["travel"] = sea.straight_note(found)
        else:
            place = found
            starts, ends = _place_depots(place, starts, ends)
    if kept is None:
        points, owner = _place_vertices(features, seed=seed, vertices=vertices, place=place)
    else:
        points, owner, starts, ends = kept.points, kept.point_region, kept.starts, kept.ends
        meta["travel"] = kept.note
    if name is None:
        name = Path(source).stem if isinstance(source, (str, Path)) else "uploaded regions"

    def assemble(budget_: Any, meta_: Mapping[str, Any], routes: Any = None) -> Scenario:
        return build(
            str(name),
            regions,
            points,
            owner,
            starts,
            end=ends,
            robots=len(starts),
            budget=budget_,
            budget_factor=budget_factor,
            geographic=True,
            metadata=meta_,
            routes=routes,
        )

    if kept is not None:
        return assemble(budget, meta, kept.routes)
    if place is None:
        return assemble(budget, meta)
    routed = sea.route(assemble(0.0, meta), place)  # the budget rule needs the water distances
    return assemble(budget, routed.metadata, routed.routes)


def _place_depots(place: Placement, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends moved into water, each distinct point once, named by the robots that use it."""
    both = np.vstack([starts, ends])
    points, where = np.unique(both, axis=0, return_inverse=True)
    where = where.reshape(-1)
    m = len(starts)
    labels = []
    for u in range(len(points)):
        uses = [f"robot {k % m + 1}'s {'start' if k < m else 'end'}" for k in np.flatnonzero(where == u)]
        labels.append("the depot" if len(uses) == 2 * m else " and ".join(uses))
    moved = place.place(points, labels)[where]
    return moved[:m], moved[m:]


def _positions(regions: Sequence[Region]) -> np.ndarray:
    """Every position of the regions' geometries."""
    import shapely
    from shapely.geometry import shape

    return np.vstack([shapely.get_coordinates(shape(r.geometry))[:, :2] for r in regions if r.geometry is not None])


# -- the real-world and demo scenarios ----------------------------------------------------------------------
#: Where the shared data folder sits relative to the project root: the larger GBR files are read from it by
#: path, never copied.
SHARED_DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
#: The 17 zones ship with the package (CC BY 4.0; licence note beside the file), so every install offers them.
GBR_17 = Path(__file__).resolve().parents[1] / "data" / "gbr_cairns_townsville_17.geojson"
#: Cardwell harbour, the depot the 17-zone data set suggests.
CARDWELL = (146.03, -18.27)
GBR_ATTRIBUTION = "Data: (c) Great Barrier Reef Marine Park Authority 2020, licensed CC BY 4.0."


def gbr17(
    *,
    robots: int = 2,
    seed: int = 0,
    budget_factor: float = 2.0,
    path: str | Path | None = None,
    travel: str = "air",
    margin_m: float = sea.MARGIN_M,
    stored: bytes | None = None,
) -> Scenario:
    """The real-world scenario: 17 GBR Marine National Park zones, depot at Cardwell.

    The budget is ``budget_factor`` x the distance to the furthest vertex (2 in the paper). The zones are the
    package's own copy unless ``path`` names another file (:class:`FileNotFoundError` if it does not exist).
    ``travel`` as :func:`from_geojson`.
    """
    p = Path(path) if path is not None else GBR_17
    if not p.is_file():
        raise FileNotFoundError(f"GBR data not found at {p}")
    return from_geojson(
        p,
        CARDWELL,
        robots=robots,
        seed=seed,
        budget_factor=budget_factor,
        name="GBR Cairns-Townsville (17 zones)",
        name_property="PERMIT_DES",
        travel=travel,
        margin_m=margin_m,
        stored=stored,
        metadata={
            "source": "Great Barrier Reef Marine Park zoning, Marine National Park (Green) zones",
            "attribution": GBR_ATTRIBUTION,
            "license": "CC BY 4.0",
        },
    )


#: All 161 Marine National Park (Green) zones of the GBR Marine Park zoning (shared data, read by path).
GREEN_ZONES = SHARED_DATA / "gbr" / "green_zones.geojson"
#: Townsville, the depot of the reef-scale scenarios (the Green Zones nearest it).
TOWNSVILLE = (146.82, -19.26)


def nearest_features(source: str | Path | Mapping[str, Any], point: Sequence[float], n: int) -> dict[str, Any]:
    """The ``n`` features of a GeoJSON FeatureCollection nearest to ``point`` (lon, lat), nearest first.

    Nearness is the great-circle distance from ``point`` to each feature's centroid (of its repaired polygon
    if the stored one is invalid); ties keep the file's order. Fewer than ``n`` features: all of them.
    """
    import shapely
    from shapely.geometry import shape

    data = _read_geojson(source)
    feats = data.get("features") if isinstance(data, Mapping) else None
    if not isinstance(feats, list):
        raise ScenarioError("expected a GeoJSON FeatureCollection with a 'features' list")
    if int(n) < 1:
        raise ScenarioError(f"the number of regions must be at least 1, got {n}")
    here = as_pair(point, "point")
    centres = []
    for k, feat in enumerate(feats):
        try:
            geom = shape(feat["geometry"])
            if not geom.is_valid:
                geom = shapely.make_valid(geom)
            c = geom.centroid
            centres.append((c.x, c.y))
        except Exception as exc:  # malformed geometry: name the feature
            raise ScenarioError(f"feature {k}: geometry without a centroid ({exc})") from None
    dist = haversine(here[None, :], np.asarray(centres, dtype=float))
    order = np.argsort(dist, kind="stable")[: int(n)]
    return {"type": "FeatureCollection", "features": [feats[i] for i in order]}


def green_zones(
    n: int,
    *,
    robots: int = 4,
    budget_km: float = 1500.0,
    seed: int = 0,
    path: str | Path | None = None,
    depot: Sequence[float] = TOWNSVILLE,
    travel: str = "air",
) -> Scenario:
    """The ``n`` GBR Green Zones nearest Townsville (or ``depot``), with ``robots`` robots of ``budget_km`` each:
    the reef-scale scenarios of ``tourpref bench scale``. Raises :class:`FileNotFoundError` without the data.
    ``travel`` as :func:`gbr17`."""
    p = Path(path) if path is not None else GREEN_ZONES
    if not p.is_file():
        raise FileNotFoundError(f"GBR Green Zones not found at {p}")
    regions = nearest_features(p, depot, n)
    return from_geojson(
        regions,
        depot,
        robots=robots,
        budget=float(budget_km) * 1000.0,
        seed=seed,
        name=f"GBR Green Zones nearest ({depot[0]:g}, {depot[1]:g}), {len(regions['features'])} zones",
        name_property="PERMIT_DES",
        travel=travel,
        metadata={
            "source": "Great Barrier Reef Marine Park zoning, Marine National Park (Green) zones",
            "attribution": GBR_ATTRIBUTION,
            "license": "CC BY 4.0",
        },
    )


DEMO_FILE = "demo_cairns.geojson"


def demo_upload() -> dict[str, Any]:
    """The built-in demo's regions as an upload (``POST /api/v1/scenarios``): its FeatureCollection with the
    ``depot`` and ``name`` its metadata gives."""
    text = resources.files("core").joinpath("data", DEMO_FILE).read_text(encoding="utf-8")
    data = json.loads(text)
    meta = data.get("metadata", {})
    return {**data, "depot": meta.get("depot", [145.7781, -16.9186]), "name": meta.get("name", "Cairns demo")}


def demo(
    *,
    robots: int = 2,
    seed: int = 0,
    budget_factor: float = 2.0,
    travel: str = "air",
    margin_m: float = sea.MARGIN_M,
    stored: bytes | None = None,
) -> Scenario:
    """The built-in demo scenario that ships with the package (works without ``../shared``); ``travel`` as
    :func:`gbr17`."""
    data = demo_upload()
    return from_geojson(
        data,
        data["depot"],
        robots=robots,
        seed=seed,
        budget_factor=budget_factor,
        name=data["name"],
        metadata=data.get("metadata", {}),
        travel=travel,
        margin_m=margin_m,
        stored=stored,
    )


def regions_geojson(scenario: Scenario) -> dict[str, Any]:
    """The scenario's regions as a GeoJSON FeatureCollection (geometry or, if planar, vertex points)."""
    feats = []
    for i, r in enumerate(scenario.regions):
        geom = r.geometry
        if geom is None:
            pts = scenario.points[scenario.region_vertices[i]]
            geom = {"type": "MultiPoint", "coordinates": pts.tolist()}
        feats.append({"type": "Feature", "properties": {"index": i, "name": r.name}, "geometry": geom})
    return {"type": "FeatureCollection", "features": feats}
