"""The scenarios sessions can use: built-ins rebuilt by name, uploads rebuilt from their stored GeoJSON.

An uploaded scenario is stored as the GeoJSON it came with, its depot and the seed that placed its
observation vertices, so :func:`core.io.geojson.from_geojson` rebuilds it exactly (same vertices, same
distances) after a restart or on another worker. Rebuilt scenarios are cached per process: rows never change,
so the cache is derived data, not session state. Each cache is an LRU bounded by the memory its entries are
estimated to take (``*_CACHE_BYTES`` below): an evicted scenario is simply rebuilt on its next use.

Uploads are checked for size, number of regions and number of coordinates *before* any geometry work
(a huge upload must not stall the server); everything else is :mod:`core.scenario`'s validation,
whose :class:`~core.scenario.ScenarioError` messages name the feature at fault and become 422 answers.
"""

from __future__ import annotations

import json
import math
import secrets
import threading
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import shapely
from cachetools import LRUCache
from shapely.geometry import mapping, shape

from core import scenario as S
from core.geography import sea
from core.io import geojson as G

from . import land
from .config import Settings

#: Display geometry: regions simplified to this tolerance in degrees (about 30 m) and rounded to 5 decimals
#: (about 1 m). Planning never uses it; it keeps the pages light (GBR polygons have thousands of points).
DISPLAY_TOLERANCE_DEG = 0.0003
DISPLAY_DECIMALS = 5

#: Bound of the fleet cache, in estimated bytes (:func:`fleet_nbytes`). An entry is one distinct (scenario,
#: robots, budgets), so a client varying budgets adds one per session. It holds its own distance matrix,
#: 8 (L + 2)^2 bytes for L vertices: 5 kB on the demo, 20 kB on the 17 GBR zones, 19 MB for the 1545 vertices
#: of 500 regions (the upload cap), the matrix a rebuild would compute again. 256 MiB keeps 13 of the largest
#: fleets, or over ten thousand GBR-sized ones.
FLEET_CACHE_BYTES = 256 * 2**20

#: Bound of the base-scenario cache (:func:`base_nbytes`): one entry per scenario row, its regions (about
#: 128 bytes per polygon position as Python tuples) and its distance matrix: 0.5 MB for the 17 GBR zones, up
#: to about 50 MB for an upload at the caps (250 000 positions, 500 regions). A scenario is built when a
#: session, a question or a detail page needs it (listing reads the rows alone): 128 MiB holds a few hundred
#: uploads the size of the GBR zones.
BASE_CACHE_BYTES = 128 * 2**20

#: Bound of the display-GeoJSON cache (:func:`display_nbytes`): simplified regions, about 160 bytes per
#: position as Python lists (84 kB for the 17 GBR zones); one entry per scenario shown on a page.
DISPLAY_CACHE_BYTES = 32 * 2**20


class UploadTooLarge(Exception):
    """An upload over the configured limits (answered 413 before any geometry work)."""


@dataclass(frozen=True)
class Builtin:
    key: str
    title: str
    build: Callable[..., S.Scenario]


BUILTINS: dict[str, Builtin] = {
    "demo": Builtin("demo", "Cairns demo (built-in)", G.demo),
    "gbr17": Builtin("gbr17", "Great Barrier Reef, 17 zones (Cardwell depot)", G.gbr17),
}


def count_coordinates(geometry: Any, limit: int) -> int:
    """Number of positions in a GeoJSON geometry's ``coordinates``, stopping once over ``limit``.

    Iterative (an adversarial nesting depth cannot exhaust the stack).
    """
    n = 0
    stack = [geometry.get("coordinates") if isinstance(geometry, Mapping) else None]
    while stack:
        c = stack.pop()
        if isinstance(c, list):
            if c and not isinstance(c[0], list):
                # A position is 2 or 3 JSON numbers; true/false or "146.1" would be coerced silently later.
                if len(c) not in (2, 3) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in c):
                    raise ValueError(f"a position must be [longitude, latitude] numbers, got {json.dumps(c)[:80]}")
                n += 1
                if n > limit:
                    return n
            else:
                stack.extend(c)
    return n


def precheck_upload(data: Any, settings: Settings) -> None:
    """Cheap structural limits, before :func:`core.io.geojson.from_geojson` does any geometry."""
    if not isinstance(data, Mapping) or data.get("type") != "FeatureCollection":
        raise S.ScenarioError('expected a GeoJSON FeatureCollection (an object with "type": "FeatureCollection")')
    feats = data.get("features")
    if not isinstance(feats, list):
        raise S.ScenarioError("the FeatureCollection needs a 'features' list")
    if len(feats) > settings.max_regions:
        raise UploadTooLarge(f"{len(feats)} regions uploaded; at most {settings.max_regions} are allowed")
    total = vertices = 0
    for k, f in enumerate(feats):
        if isinstance(f, Mapping):
            geometry = f.get("geometry")
            try:
                n = count_coordinates(geometry, settings.max_coordinates - total)
            except ValueError as exc:
                raise S.ScenarioError(f"feature {k}: {exc}") from None
            total += n
            if total > settings.max_coordinates:
                raise UploadTooLarge(
                    f"the regions have more than {settings.max_coordinates} coordinates (limit reached at feature {k})"
                )
            # Every Point position is an observation vertex; a polygon gets at most VERTICES_PER_REGION[1].
            is_points = isinstance(geometry, Mapping) and geometry.get("type") in ("Point", "MultiPoint")
            vertices += n if is_points else S.VERTICES_PER_REGION[1]
            if vertices > settings.max_vertices:
                raise UploadTooLarge(
                    f"the regions would have more than {settings.max_vertices} observation vertices (limit reached "
                    f"at feature {k}; every Point position is one, a polygon has up to {S.VERTICES_PER_REGION[1]})"
                )


def check_robot_numbers(data: Mapping[str, Any], max_robots: int) -> None:
    """Refuse robots numbered beyond those a session may have (a start/end point's number makes the fleet; the
    upload schema bounds every feature's ``robot`` alike)."""
    for k, f in enumerate(data.get("features") or []):
        props = f.get("properties") if isinstance(f, Mapping) else None
        robot = G.robot_number(props.get("robot") if isinstance(props, Mapping) else None, f"feature {k}")
        if robot is not None and robot > max_robots:
            raise S.ScenarioError(f"feature {k}: robot {robot}; a fleet has at most {max_robots} robots")


def check_drawing(data: Any) -> None:
    """What a drawing must be beyond an upload: at least one region, and no region whose edges cross (an upload's
    crossing ring is repaired; on the page it is a slip of the mouse, so the person redraws it)."""
    feats = data.get("features") if isinstance(data, Mapping) else None
    regions = [f for f in feats or [] if isinstance(f, Mapping) and not (f.get("properties") or {}).get("role")]
    if not regions:
        raise S.ScenarioError("draw at least one region: click 'Draw a region', click its corners, then 'Finish'")
    for k, f in enumerate(regions):
        name = (f.get("properties") or {}).get("name") or f"Region {k + 1}"
        try:
            geom = shape(f.get("geometry"))
        except Exception:  # the upload's own checks name malformed geometry
            continue
        if geom.geom_type == "Polygon" and not geom.is_valid:
            raise S.ScenarioError(f"region {name!r} crosses itself: redraw it so that its edges do not cross")


def parse_depot(value: Any) -> list[float]:
    """``[lon, lat]`` as two finite floats in range, or a ScenarioError naming what is wrong."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise S.ScenarioError("depot must be [longitude, latitude]: a list of two numbers")
    out = []
    for label, v in zip(("longitude", "latitude"), value, strict=True):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise S.ScenarioError(f"depot {label} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise S.ScenarioError(f"depot {label} must be a finite number")
        out.append(float(v))
    S.check_lonlat(np.array([out]), "depot")
    return out


def build_upload(
    data: Mapping[str, Any],
    depot: Sequence[float] | None,
    *,
    name: str,
    seed: int,
    settings: Settings,
    travel: str = "water",
    margin_m: float = sea.MARGIN_M,
) -> tuple[S.Scenario, list[float]]:
    """Validate and build an uploaded scenario. Raises on bad input.

    Without per-robot start and end points in the file it has 1 robot and sessions choose their fleet; a file
    placing them for ``K`` robots fixes the fleet at ``K``. ``depot`` may be left out when the file has one.

    ``travel`` and ``margin_m`` as :func:`core.io.geojson.from_geojson` (by water, the upload's points are placed in
    water and routed: :mod:`core.geography.sea`). Returns the scenario and the fleet depot to store with it, from
    which :meth:`Catalog.base` rebuilds the same scenario: ``depot``, else the file's, else robot 1's start. The
    last only stands in: without a fleet depot the file must place every robot's start, and then no start or end is
    the fleet depot. Robot 1's start in place of the file's depot would move every robot that starts or ends at the
    fleet depot to robot 1's start.
    """
    precheck_upload(data, settings)
    check_robot_numbers(data, settings.max_robots)
    dep = None if depot is None else parse_depot(depot)
    scenario = G.from_geojson(
        dict(data), dep, seed=seed, name=name, max_regions=settings.max_regions, travel=travel, margin_m=margin_m
    )
    if dep is None:
        dep = G.split_depots(data)[1].get("depot") or scenario.starts[0].tolist()
    return scenario, [float(x) for x in dep]


def new_scenario_id() -> str:
    return "u-" + secrets.token_hex(6)


def display_regions(scenario: S.Scenario) -> dict[str, Any]:
    """The regions as GeoJSON for maps and for the API: simplified and rounded (see DISPLAY_TOLERANCE_DEG)."""
    fc = G.regions_geojson(scenario)
    for f in fc["features"]:
        g = f["geometry"]
        if g["type"] in ("Polygon", "MultiPolygon"):
            geom = shapely.simplify(shape(g), DISPLAY_TOLERANCE_DEG, preserve_topology=True)
            geom = shapely.set_precision(geom, 10**-DISPLAY_DECIMALS)
            if not geom.is_empty:
                f["geometry"] = json.loads(json.dumps(mapping(geom)))  # tuples -> lists
    return fc


def geometry_positions(geometry: Any) -> int:
    """Positions in a GeoJSON geometry mapping, its coordinates as lists or as tuples (shapely's ``mapping``).

    Iterative, like :func:`count_coordinates`, but it only counts: the geometry was validated when it was built.
    """
    n = 0
    stack = [geometry.get("coordinates") if isinstance(geometry, Mapping) else None]
    while stack:
        c = stack.pop()
        if isinstance(c, (list, tuple)) and c:
            if isinstance(c[0], (list, tuple)):
                stack.extend(c)
            else:
                n += 1
    return n


def fleet_nbytes(scenario: S.Scenario) -> int:
    """Estimated memory of a cached fleet scenario: its distance matrix (computed before it is cached), node
    and access arrays, and about 2 kB of objects. Its regions are the base scenario's, not counted again. An
    estimate of what grows with the scenario, so that the cache's bound costs nothing to keep."""
    nodes = scenario.n_nodes
    return 8 * nodes * nodes + 16 * nodes + scenario.access.size + 2048


def base_nbytes(scenario: S.Scenario) -> int:
    """Estimated memory of a cached base scenario: what a fleet holds (its distance matrix counted whether or not
    it has been computed yet: a bound), plus its regions'
    geometry (about 128 bytes per position as tuples of floats, 512 per region for the rest). Water routes add
    their path index (8 bytes per pair of nodes) and turn points (16 each)."""
    regions = sum(128 * geometry_positions(r.geometry) + 512 for r in scenario.regions)
    routes = 0 if scenario.routes is None else scenario.routes.offsets.nbytes + scenario.routes.turns.nbytes
    return fleet_nbytes(scenario) + regions + routes


def display_nbytes(fc: Mapping[str, Any]) -> int:
    """Estimated memory of display GeoJSON: about 160 bytes per position as lists of floats and 1 kB per
    feature."""
    return sum(160 * geometry_positions(f.get("geometry")) + 1024 for f in fc["features"])


class _Sized(NamedTuple):
    """A cache entry with its estimated size, computed once outside the lock (it walks the geometry)."""

    value: Any
    nbytes: int


def _bytes_cache(maxsize: int) -> LRUCache:
    return LRUCache(maxsize, getsizeof=lambda entry: entry.nbytes)


class Catalog:
    """Builds scenarios from rows and caches them (per process; rows are immutable).

    ``load_geojson(scenario_id)`` fetches an upload's GeoJSON when a scenario is first built in this process
    (the column is deferred, so rows arrive without it); without it the row's own attribute is read.
    ``load_land(row)`` likewise fetches the land stored with a scenario (:mod:`app.land`); without it the land
    is the row's, or clipped from the scenario when the row has none. ``load_water(row)`` fetches the stored
    placement and routes of a scenario that travels by water (:func:`core.geography.sea.pack`), and a scenario
    built without them (a built-in's first build) is handed to ``keep_water(row, record)`` to be stored.

    The caches are cachetools LRUs bounded in estimated bytes (``*_CACHE_BYTES``). They are not thread-safe and
    a lookup reorders them, so every access holds the lock; building a missing entry does not (two requests
    may build the same one; both results are equal and the second replaces the first).
    """

    def __init__(
        self,
        load_geojson: Callable[[str], Any] | None = None,
        load_land: Callable[[Any], dict[str, Any]] | None = None,
        load_water: Callable[[Any], bytes | None] | None = None,
        keep_water: Callable[[Any, bytes], None] | None = None,
    ) -> None:
        self._load_geojson = load_geojson
        self._load_land = load_land
        self._load_water = load_water
        self._keep_water = keep_water
        self._lock = threading.Lock()
        self._base = _bytes_cache(BASE_CACHE_BYTES)  # row id -> _Sized(Scenario)
        self._fleet = _bytes_cache(FLEET_CACHE_BYTES)  # (row id, robots, budgets) -> _Sized(Scenario)
        self._display = _bytes_cache(DISPLAY_CACHE_BYTES)  # row id -> _Sized(GeoJSON dict)
        self._land = _bytes_cache(DISPLAY_CACHE_BYTES)  # row id -> _Sized(GeoJSON geometry)

    def _get(self, cache: LRUCache, key: Hashable) -> Any:
        with self._lock:
            entry = cache.get(key)
        return None if entry is None else entry.value

    def _put(self, cache: LRUCache, key: Hashable, value: Any, nbytes: int) -> None:
        with self._lock:
            if nbytes <= cache.maxsize:  # one entry larger than the whole cache is used once, never cached
                cache[key] = _Sized(value, nbytes)

    def base(self, row: Any) -> S.Scenario:
        """The scenario of a ``ScenarioRow`` with its default fleet (1 robot, the paper's budget rule)."""
        hit = self._get(self._base, row.id)
        if hit is None:
            travel = getattr(row, "travel", None) or "air"
            margin = getattr(row, "margin_m", None) or sea.MARGIN_M
            stored = None
            if travel == "water":
                stored = self._load_water(row) if self._load_water is not None else getattr(row, "water", None)
            if row.kind == "builtin":
                build = BUILTINS[row.builtin].build
                hit = build(robots=1, seed=row.seed, travel=travel, margin_m=margin, stored=stored)
            else:
                data = self._load_geojson(row.id) if self._load_geojson is not None else row.geojson
                hit = G.from_geojson(
                    data, row.depot, seed=row.seed, name=row.name, travel=travel, margin_m=margin, stored=stored
                )
            if stored is None and hit.routes is not None and self._keep_water is not None:
                self._keep_water(row, sea.pack(hit))
            self._put(self._base, row.id, hit, base_nbytes(hit))
        return hit

    def adopt(self, row: Any, scenario: S.Scenario) -> None:
        """Cache ``scenario`` as ``row``'s base: an upload's, built by :func:`build_upload` from what the row
        stores, so that the request storing it does not build it again (seconds on a map of hundreds of zones)."""
        self._put(self._base, row.id, scenario, base_nbytes(scenario))

    def for_fleet(self, row: Any, robots: int, budgets: Sequence[float]) -> S.Scenario:
        key = (row.id, int(robots), tuple(float(b) for b in budgets))
        hit = self._get(self._fleet, key)
        if hit is None:
            hit = self.base(row).with_fleet(robots, list(key[2]))
            hit.dist  # computed once per cached scenario  # noqa: B018
            self._put(self._fleet, key, hit, fleet_nbytes(hit))
        return hit

    def display(self, row: Any) -> dict[str, Any]:
        hit = self._get(self._display, row.id)
        if hit is None:
            hit = display_regions(self.base(row))
            self._put(self._display, row.id, hit, display_nbytes(hit))
        return hit

    def land(self, row: Any) -> dict[str, Any]:
        """The land drawn under the scenario's maps (a GeoJSON geometry; an empty MultiPolygon at open sea)."""
        hit = self._get(self._land, row.id)
        if hit is None:
            if self._load_land is not None:
                hit = self._load_land(row)
            else:
                hit = row.land if row.land is not None else land.land_of(self.base(row))
            self._put(self._land, row.id, hit, 160 * geometry_positions(hit) + 1024)
        return hit
