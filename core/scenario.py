"""Scenarios: depot, regions of interest, observation vertices, the fleet and the distances between them.

A scenario is the planning instance of the paper's Section II (Problem 2, GTOP) with the basis-function
structure of Section III: every observation vertex lies in exactly one region of interest ``W_i``, and the
reward of a set of tours depends only on how many vertices of each region the fleet visits.

Vertices and robots. The paper gives every robot ``k`` its own copy set ``V_k`` of the locations it can
visit, so a vertex encodes (location, robot). Here a location is stored once (``points``) and
``access[k, v]`` says whether robot ``k`` holds a copy of location ``v``. A homogeneous fleet has
``access`` all true. Two robots visiting the same location visit two distinct vertices, and both visits
count in ``psi``.

Node numbering used by every distance matrix in ``core``: locations ``0 .. L-1``, then the start depot
``L`` and the end depot ``L + 1`` (equal to the start for the paper's closed tours; different for the Chao
TOP instances).

Distances. Planar scenarios use Euclidean distance. Geographic scenarios (lon/lat in degrees) use the
great-circle (haversine) distance in metres on a sphere of radius 6 371 008.8 m, everywhere: planner,
reported tour lengths and maps.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

#: The paper's decay set Gamma (Section V-A): a step function, a curved submodular one and the modular case.
GAMMAS: tuple[float, ...] = (0.001, 0.5, 1.0)

#: Mean Earth radius (IUGG) in metres, for haversine distances.
EARTH_RADIUS_M = 6_371_008.8

#: Vertices placed per region when a region file is loaded (inclusive range; paper Section V-A).
VERTICES_PER_REGION = (1, 5)


class ScenarioError(ValueError):
    """A scenario file or parameter is invalid. The message names the feature or field at fault."""


@dataclass(frozen=True, eq=False)
class Region:
    """A region of interest ``W_i``.

    ``geometry`` is a GeoJSON geometry mapping in lon/lat (``None`` for planar scenarios, whose regions
    are only the point sets of their vertices); ``properties`` keeps the source feature's properties.
    """

    name: str
    geometry: Mapping[str, Any] | None = None
    properties: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A GTOP instance with region-structured submodular rewards.

    Attributes
    ----------
    name:
        Human-readable name.
    regions:
        The regions of interest, ``n`` of them.
    points:
        ``(L, 2)`` observation locations, ``(lon, lat)`` degrees if ``geographic`` else ``(x, y)``.
    point_region:
        ``(L,)`` index of the region each location lies in.
    start, end:
        ``(2,)`` depot coordinates where every tour starts and ends (equal for closed tours).
    budgets:
        ``(m,)`` travel budget of each robot, in the distance unit (metres when geographic).
    access:
        ``(m, L)`` boolean; ``access[k, v]`` is true when robot ``k`` has a copy of location ``v``.
    gammas:
        The decay set Gamma. Values in ``[0, 1]``; ``0`` is an exact step function (used to express the
        classic team orienteering problem, where a location's score counts once).
    geographic:
        True for lon/lat scenarios (haversine metres), false for planar ones (Euclidean).
    metadata:
        Source, licence and attribution text, and anything else a user of the scenario must see.
    """

    name: str
    regions: tuple[Region, ...]
    points: np.ndarray
    point_region: np.ndarray
    start: np.ndarray
    end: np.ndarray
    budgets: np.ndarray
    access: np.ndarray
    gammas: tuple[float, ...] = GAMMAS
    geographic: bool = True
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float).reshape(-1, 2)
        point_region = np.asarray(self.point_region, dtype=np.int64).reshape(-1)
        budgets = np.asarray(self.budgets, dtype=float).reshape(-1)
        access = np.asarray(self.access, dtype=bool)
        if access.ndim == 1:
            access = np.broadcast_to(access, (budgets.size, access.size))
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "point_region", point_region)
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float).reshape(2))
        object.__setattr__(self, "end", np.asarray(self.end, dtype=float).reshape(2))
        object.__setattr__(self, "budgets", budgets)
        object.__setattr__(self, "access", np.array(access, dtype=bool))
        object.__setattr__(self, "regions", tuple(self.regions))
        object.__setattr__(self, "gammas", tuple(float(g) for g in self.gammas))
        for arr in (self.points, self.point_region, self.start, self.end, self.budgets, self.access):
            arr.setflags(write=False)
        self._validate()

    def _validate(self) -> None:
        n, L, m = len(self.regions), len(self.points), len(self.budgets)
        if n == 0:
            raise ScenarioError("a scenario needs at least one region of interest")
        if L == 0:
            raise ScenarioError("a scenario needs at least one observation vertex")
        if self.point_region.shape != (L,):
            raise ScenarioError(f"point_region has shape {self.point_region.shape}, expected ({L},)")
        if self.point_region.min() < 0 or self.point_region.max() >= n:
            raise ScenarioError("point_region refers to a region that does not exist")
        if m == 0:
            raise ScenarioError("a scenario needs at least one robot")
        if self.access.shape != (m, L):
            raise ScenarioError(f"access has shape {self.access.shape}, expected ({m}, {L})")
        for label, arr in (("points", self.points), ("start", self.start), ("end", self.end)):
            if not np.all(np.isfinite(arr)):
                raise ScenarioError(f"{label} holds a coordinate that is not a finite number")
        if not np.all(np.isfinite(self.budgets)) or np.any(self.budgets < 0):
            raise ScenarioError("every robot budget must be a finite number >= 0")
        if not self.gammas or any(not (0.0 <= g <= 1.0) for g in self.gammas):
            raise ScenarioError("every decay gamma must lie in [0, 1]")
        if self.geographic:
            for label, arr in (("points", self.points), ("start", self.start[None]), ("end", self.end[None])):
                check_lonlat(arr, label)

    # -- sizes -------------------------------------------------------------------------------------------
    @property
    def n_regions(self) -> int:
        return len(self.regions)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_robots(self) -> int:
        return len(self.budgets)

    @property
    def n_features(self) -> int:
        """Length of the feature vector phi(T): one basis function per (region, gamma)."""
        return self.n_regions * len(self.gammas)

    @property
    def start_node(self) -> int:
        return self.n_points

    @property
    def end_node(self) -> int:
        return self.n_points + 1

    @property
    def region_names(self) -> list[str]:
        return [r.name for r in self.regions]

    # -- geometry ------------------------------------------------------------------------------------------
    @cached_property
    def nodes(self) -> np.ndarray:
        """``(L + 2, 2)`` coordinates of all nodes: locations, start depot, end depot."""
        out = np.vstack([self.points, self.start[None], self.end[None]])
        out.setflags(write=False)
        return out

    @cached_property
    def dist(self) -> np.ndarray:
        """``(L + 2, L + 2)`` distance matrix over :attr:`nodes`, computed once per scenario."""
        d = distance_matrix(self.nodes, geographic=self.geographic)
        d.setflags(write=False)
        return d

    @cached_property
    def region_vertices(self) -> tuple[np.ndarray, ...]:
        """For each region, the indices of its locations."""
        return tuple(np.flatnonzero(self.point_region == i) for i in range(self.n_regions))

    def region_centres(self) -> np.ndarray:
        """``(n, 2)`` mean location of each region's vertices (the user design of the paper's Section V-A)."""
        sums = np.zeros((self.n_regions, 2))
        np.add.at(sums, self.point_region, self.points)
        counts = np.bincount(self.point_region, minlength=self.n_regions)[:, None]
        return sums / np.maximum(counts, 1)

    def furthest_vertex_distance(self) -> float:
        """Distance from the start depot to the furthest observation vertex."""
        return float(self.dist[self.start_node, : self.n_points].max())

    # -- derived scenarios ---------------------------------------------------------------------------------
    def with_fleet(
        self,
        robots: int | None = None,
        budgets: float | Sequence[float] | None = None,
        access: np.ndarray | None = None,
    ) -> "Scenario":
        """A copy with another fleet. ``budgets`` may be one number for every robot."""
        m = self.n_robots if robots is None else int(robots)
        if m < 1:
            raise ScenarioError(f"robots must be at least 1, got {m}")
        if budgets is None:
            budgets = self.budgets if m == self.n_robots else np.full(m, float(self.budgets.max()))
        b = np.broadcast_to(np.asarray(budgets, dtype=float), (m,)).copy() if np.ndim(budgets) == 0 else np.asarray(budgets, dtype=float)
        if b.shape != (m,):
            raise ScenarioError(f"{b.size} budgets given for {m} robots")
        acc = np.ones((m, self.n_points), dtype=bool) if access is None else np.asarray(access, dtype=bool)
        return replace(self, budgets=b, access=acc)

    def with_budget_factor(self, factor: float = 2.0) -> "Scenario":
        """Every robot's budget set to ``factor`` times the distance to the furthest vertex.

        ``factor = 2`` is the paper's rule (Section V-A); ``factor = 1`` is the tighter variant the experiments also run.
        """
        if not (factor > 0 and math.isfinite(factor)):
            raise ScenarioError(f"budget factor must be a positive number, got {factor}")
        return replace(self, budgets=np.full(self.n_robots, factor * self.furthest_vertex_distance()))

    def feature_labels(self) -> list[tuple[str, float]]:
        """(region name, gamma) of every feature index, region-major like :func:`core.features.features`."""
        return [(r.name, g) for r in self.regions for g in self.gammas]


# -- distances ----------------------------------------------------------------------------------------------
def haversine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Great-circle distance in metres between lon/lat arrays ``a`` and ``b`` (broadcasting)."""
    a = np.radians(np.asarray(a, dtype=float))
    b = np.radians(np.asarray(b, dtype=float))
    dlon = b[..., 0] - a[..., 0]
    dlat = b[..., 1] - a[..., 1]
    h = np.sin(dlat / 2) ** 2 + np.cos(a[..., 1]) * np.cos(b[..., 1]) * np.sin(dlon / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))


def distance_matrix(xy: np.ndarray, *, geographic: bool) -> np.ndarray:
    """All pairwise distances: haversine metres for lon/lat, Euclidean otherwise."""
    xy = np.asarray(xy, dtype=float)
    if geographic:
        return haversine(xy[:, None, :], xy[None, :, :])
    diff = xy[:, None, :] - xy[None, :, :]
    return np.sqrt((diff**2).sum(-1))


def check_lonlat(xy: np.ndarray, label: str) -> None:
    """Raise :class:`ScenarioError` unless every row is a finite (lon, lat) in range."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(xy)):
        raise ScenarioError(f"{label}: coordinates must be finite numbers")
    if np.any(np.abs(xy[:, 0]) > 180) or np.any(np.abs(xy[:, 1]) > 90):
        raise ScenarioError(f"{label}: longitude must lie in [-180, 180] and latitude in [-90, 90]")


# -- construction helpers -----------------------------------------------------------------------------------
def build(
    name: str,
    regions: Sequence[Region],
    points: np.ndarray,
    point_region: np.ndarray,
    depot: Sequence[float],
    *,
    robots: int = 2,
    budget: float | Sequence[float] | None = None,
    budget_factor: float = 2.0,
    end: Sequence[float] | None = None,
    access: np.ndarray | None = None,
    gammas: Sequence[float] = GAMMAS,
    geographic: bool = True,
    metadata: Mapping[str, Any] | None = None,
) -> Scenario:
    """Assemble a scenario. Without ``budget`` every robot gets ``budget_factor`` x furthest-vertex distance."""
    robots = int(robots)
    if robots < 1:
        raise ScenarioError(f"robots must be at least 1, got {robots}")
    depot_xy = _pair(depot, "depot")
    end_xy = depot_xy if end is None else _pair(end, "end")
    scen = Scenario(
        name=name,
        regions=tuple(regions),
        points=points,
        point_region=point_region,
        start=depot_xy,
        end=end_xy,
        budgets=np.zeros(robots),
        access=np.ones((robots, len(points)), dtype=bool) if access is None else access,
        gammas=tuple(gammas),
        geographic=geographic,
        metadata=dict(metadata or {}),
    )
    if budget is None:
        return scen.with_budget_factor(budget_factor)
    return scen.with_fleet(robots, budget, scen.access)


def _pair(value: Sequence[float], label: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(f"{label} must be two numbers, got {value!r}") from None
    if arr.size != 2:
        raise ScenarioError(f"{label} must be two numbers, got {arr.size}")
    return arr


# -- GeoJSON ------------------------------------------------------------------------------------------------
_NAME_KEYS = ("name", "Name", "NAME_LONG", "PERMIT_DES", "NAME", "title", "id")


def load_regions(
    source: str | Path | Mapping[str, Any],
    *,
    seed: int = 0,
    vertices: tuple[int, int] = VERTICES_PER_REGION,
    name_property: str | None = None,
    max_regions: int | None = None,
) -> tuple[list[Region], np.ndarray, np.ndarray]:
    """Read regions of interest from a GeoJSON FeatureCollection and place observation vertices.

    Polygon and MultiPolygon features get ``vertices[0]..vertices[1]`` vertices (the count drawn per region)
    placed uniformly at random inside the polygon, reproducibly from ``seed``. Sampling is uniform in lon/lat,
    which is uniform in area to within ``cos(latitude)`` across one region: negligible for regions a robot
    visits. Point features give one vertex at the point; MultiPoint features one vertex per point.

    Invalid polygons (self-intersections) are repaired with shapely's ``make_valid``, keeping the polygonal
    part; a feature with nothing polygonal left is rejected naming the feature. Returns
    ``(regions, points, point_region)``.
    """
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
    lo, hi = int(vertices[0]), int(vertices[1])
    if not (1 <= lo <= hi):
        raise ScenarioError(f"vertices per region must satisfy 1 <= low <= high, got {vertices}")

    rng = np.random.default_rng(seed)
    regions: list[Region] = []
    pts: list[np.ndarray] = []
    owner: list[np.ndarray] = []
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
            geom = shape(geom_json)
        except Exception as exc:  # shapely raises several types for malformed coordinates
            raise ScenarioError(f"{label}: malformed {gtype} coordinates ({exc})") from None
        coords = shapely.get_coordinates(geom)
        if coords.size == 0:
            raise ScenarioError(f"{label}: empty geometry")
        check_lonlat(coords, label)
        if gtype in ("Point", "MultiPoint"):
            xy = coords[:, :2]
        else:
            if not geom.is_valid:
                geom = _polygonal_part(shapely.make_valid(geom))
                if geom is None or geom.is_empty or geom.area <= 0:
                    raise ScenarioError(f"{label}: invalid polygon that cannot be repaired")
            if geom.area <= 0:
                raise ScenarioError(f"{label}: polygon has zero area")
            xy = _sample_in_polygon(geom, int(rng.integers(lo, hi + 1)), rng)
        regions.append(Region(name=name, geometry=shapely.geometry.mapping(geom) if gtype not in ("Point", "MultiPoint") else dict(geom_json), properties=dict(props)))
        pts.append(xy)
        owner.append(np.full(len(xy), len(regions) - 1))
    return regions, np.vstack(pts), np.concatenate(owner)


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
    depot: Sequence[float],
    *,
    robots: int = 2,
    budget: float | Sequence[float] | None = None,
    budget_factor: float = 2.0,
    seed: int = 0,
    vertices: tuple[int, int] = VERTICES_PER_REGION,
    name: str | None = None,
    name_property: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    max_regions: int | None = None,
) -> Scenario:
    """A geographic scenario from a GeoJSON file of regions and a depot ``(lon, lat)``."""
    regions, points, owner = load_regions(
        source, seed=seed, vertices=vertices, name_property=name_property, max_regions=max_regions
    )
    depot_xy = _pair(depot, "depot")
    check_lonlat(depot_xy[None], "depot")
    if name is None:
        name = Path(source).stem if isinstance(source, (str, Path)) else "uploaded regions"
    return build(
        name, regions, points, owner, depot_xy,
        robots=robots, budget=budget, budget_factor=budget_factor, geographic=True, metadata=metadata,
    )


# -- synthetic scenarios ------------------------------------------------------------------------------------
def synthetic(
    n_regions: int = 20,
    *,
    robots: int = 4,
    seed: int = 0,
    vertices: tuple[int, int] = VERTICES_PER_REGION,
    geographic: bool = False,
    extent: float = 100.0,
    budget_factor: float = 2.0,
    centre: Sequence[float] = (146.0, -18.0),
) -> Scenario:
    """Random regions for the synthetic experiment (paper Section V-C).

    Each region is a disc with a random centre in a square of side ``extent`` (planar units, or km when
    ``geographic``) and a radius of 2-6 % of the side; it holds 1-5 vertices uniform in the disc. The
    depot is the centre of the square. With ``geographic`` the square is laid around ``centre`` (lon, lat).
    """
    if n_regions < 1:
        raise ScenarioError(f"n_regions must be at least 1, got {n_regions}")
    rng = np.random.default_rng(seed)
    lo, hi = vertices
    centres = rng.uniform(0, extent, size=(n_regions, 2))
    radii = rng.uniform(0.02, 0.06, size=n_regions) * extent
    pts, owner = [], []
    for i in range(n_regions):
        k = int(rng.integers(lo, hi + 1))
        r = radii[i] * np.sqrt(rng.uniform(size=k))
        t = rng.uniform(0, 2 * np.pi, size=k)
        pts.append(centres[i] + np.c_[r * np.cos(t), r * np.sin(t)])
        owner.append(np.full(k, i))
    points = np.vstack(pts)
    depot = np.array([extent / 2, extent / 2])
    regions = [Region(name=f"Region {i + 1}") for i in range(n_regions)]
    if geographic:
        lon0, lat0 = float(centre[0]), float(centre[1])
        km_per_deg_lat = math.pi * EARTH_RADIUS_M / 180 / 1000
        km_per_deg_lon = km_per_deg_lat * math.cos(math.radians(lat0))

        def to_lonlat(xy: np.ndarray) -> np.ndarray:
            rel = xy - extent / 2
            return np.c_[lon0 + rel[..., 0] / km_per_deg_lon, lat0 + rel[..., 1] / km_per_deg_lat]

        points = to_lonlat(points)
        depot = to_lonlat(depot[None])[0]
    return build(
        f"synthetic-{n_regions}-seed{seed}", regions, points, np.concatenate(owner), depot,
        robots=robots, budget_factor=budget_factor, geographic=geographic,
        metadata={"source": "synthetic", "seed": seed},
    )


# -- the real-world and demo scenarios ----------------------------------------------------------------------
#: Where the shared data folder sits relative to the project root (read by path, never copied).
SHARED_DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
GBR_17 = SHARED_DATA / "gbr" / "cairns_townsville_17.geojson"
#: Cardwell harbour, the suggested depot of the 17-zone scenario (shared/data/gbr/README.md).
CARDWELL = (146.03, -18.27)
GBR_ATTRIBUTION = "Data: (c) Great Barrier Reef Marine Park Authority 2020, licensed CC BY 4.0."


def gbr17(
    *, robots: int = 2, seed: int = 0, budget_factor: float = 2.0, path: str | Path | None = None
) -> Scenario:
    """The real-world scenario: 17 GBR Marine National Park zones, depot at Cardwell.

    The budget is ``budget_factor`` x the distance to the furthest vertex (2 in the paper).
    Raises :class:`FileNotFoundError` when the shared data folder is absent.
    """
    p = Path(path) if path is not None else GBR_17
    if not p.is_file():
        raise FileNotFoundError(f"GBR data not found at {p}")
    return from_geojson(
        p, CARDWELL, robots=robots, seed=seed, budget_factor=budget_factor,
        name="GBR Cairns-Townsville (17 zones)", name_property="PERMIT_DES",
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
    here = _pair(point, "point")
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
    n: int, *, robots: int = 4, budget_km: float = 1500.0, seed: int = 0, path: str | Path | None = None,
    depot: Sequence[float] = TOWNSVILLE,
) -> Scenario:
    """The ``n`` GBR Green Zones nearest Townsville (or ``depot``), with ``robots`` robots of ``budget_km`` each:
    the reef-scale scenarios of ``tourpref bench scale``. Raises :class:`FileNotFoundError` without the data."""
    p = Path(path) if path is not None else GREEN_ZONES
    if not p.is_file():
        raise FileNotFoundError(f"GBR Green Zones not found at {p}")
    regions = nearest_features(p, depot, n)
    return from_geojson(
        regions, depot, robots=robots, budget=float(budget_km) * 1000.0, seed=seed,
        name=f"GBR Green Zones nearest ({depot[0]:g}, {depot[1]:g}), {len(regions['features'])} zones",
        name_property="PERMIT_DES",
        metadata={"source": "Great Barrier Reef Marine Park zoning, Marine National Park (Green) zones",
                  "attribution": GBR_ATTRIBUTION, "license": "CC BY 4.0"},
    )


DEMO_FILE = "demo_cairns.geojson"


def demo(*, robots: int = 2, seed: int = 0, budget_factor: float = 2.0) -> Scenario:
    """The built-in demo scenario that ships with the package (works without ``../shared``)."""
    text = resources.files("core").joinpath("data", DEMO_FILE).read_text(encoding="utf-8")
    data = json.loads(text)
    meta = data.get("metadata", {})
    return from_geojson(
        data, meta.get("depot", [145.7781, -16.9186]), robots=robots, seed=seed, budget_factor=budget_factor,
        name=meta.get("name", "Cairns demo"), metadata=meta,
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


