"""Scenarios: depot, regions of interest, observation vertices, the fleet and the distances between them.

A scenario is the planning instance of the paper's Section II (Problem 2, GTOP) with the basis-function
structure of Section III: every observation vertex lies in exactly one region of interest ``W_i``, and the
reward of a set of tours depends only on how many vertices of each region the fleet visits.

Vertices and robots. The paper gives every robot ``k`` its own copy set ``V_k`` of the locations it can
visit, so a vertex encodes (location, robot). Here a location is stored once (``points``) and
``access[k, v]`` says whether robot ``k`` holds a copy of location ``v``. A homogeneous fleet has
``access`` all true. Two robots visiting the same location visit two distinct vertices, and both visits
count in ``psi``.

Depots. The paper's GTOP gives every robot ``k`` its own start ``s_k`` and end ``e_k``: ``starts[k]`` and
``ends[k]``. A single depot for the whole fleet (closed tours) is the common case; the Chao TOP instances
have one start and one other end, shared by all vehicles.

Node numbering used by every distance matrix in ``core``: locations ``0 .. L-1``, then the ``S`` distinct
start points ``L .. L+S-1`` (in the order of the first robot starting there), then the ``E`` distinct end
points ``L+S .. L+S+E-1``; robot ``k`` runs from node ``start_nodes[k]`` to ``end_nodes[k]``. Robots sharing a
point share its node, so a single depot is start ``L`` and end ``L + 1``, as in the paper, however large
the fleet (a distance matrix per robot would grow with the fleet and crowd every neighbour list with copies
of the depot).

Distances. Planar scenarios use Euclidean distance. Geographic scenarios (lon/lat in degrees) travel by air
or by water. By air (``routes`` is None), a leg is the great-circle (haversine) distance in metres on a sphere
of radius 6 371 008.8 m. By water, a leg is the shortest path that keeps a safety margin off the shoreline
(:mod:`core.geography.water`: great-circle legs between the turn points, the same sphere), and ``routes`` holds
those lengths and paths. Either way one matrix serves the planner, the budgets, the reported lengths and the
maps.

Scenarios read from files live in :mod:`core.io` (GeoJSON regions and the built-in GBR and demo scenarios in
:mod:`core.io.geojson`, the Chao TOP benchmark in :mod:`core.io.top`); :func:`synthetic` draws random ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .geography.water import SeaRoutes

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
    starts, ends:
        ``(m, 2)`` coordinates where each robot's tour starts and ends (equal for closed tours). A ``(2,)``
        pair is every robot's.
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
    routes:
        The water routes between the nodes (:class:`core.geography.water.SeaRoutes`), or None for straight
        legs (air travel, planar scenarios).
    """

    name: str
    regions: tuple[Region, ...]
    points: np.ndarray
    point_region: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    budgets: np.ndarray
    access: np.ndarray
    gammas: tuple[float, ...] = GAMMAS
    geographic: bool = True
    metadata: Mapping[str, Any] = field(default_factory=dict)
    routes: SeaRoutes | None = None

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float).reshape(-1, 2)
        point_region = np.asarray(self.point_region, dtype=np.int64).reshape(-1)
        budgets = np.asarray(self.budgets, dtype=float).reshape(-1)
        access = np.asarray(self.access, dtype=bool)
        if access.ndim == 1:
            access = np.broadcast_to(access, (budgets.size, access.size))
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "point_region", point_region)
        for label in ("starts", "ends"):
            xy = np.asarray(getattr(self, label), dtype=float)
            if xy.shape == (2,):
                xy = np.broadcast_to(xy, (budgets.size, 2))
            object.__setattr__(self, label, np.array(xy, dtype=float))
        object.__setattr__(self, "budgets", budgets)
        object.__setattr__(self, "access", np.array(access, dtype=bool))
        object.__setattr__(self, "regions", tuple(self.regions))
        object.__setattr__(self, "gammas", tuple(float(g) for g in self.gammas))
        for arr in (self.points, self.point_region, self.starts, self.ends, self.budgets, self.access):
            arr.setflags(write=False)
        self._validate()

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Unpickled arrays come back writeable. Read-only again, they keep the guarantee above and match the
        # compiled kernels' cached machine code (numba compiles a kernel once per read-only flag): a scenario
        # sent to another process (the app's prefetch process gets one with every job) made it compile every
        # planning kernel a second time, about a minute.
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        self.__dict__.update(state)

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
        for label, arr in (("starts", self.starts), ("ends", self.ends)):
            if arr.shape != (m, 2):
                raise ScenarioError(f"{label} has shape {arr.shape}, expected ({m}, 2): one point per robot")
        for label, arr in (("points", self.points), ("starts", self.starts), ("ends", self.ends)):
            if not np.all(np.isfinite(arr)):
                raise ScenarioError(f"{label} holds a coordinate that is not a finite number")
        if not np.all(np.isfinite(self.budgets)) or np.any(self.budgets < 0):
            raise ScenarioError("every robot budget must be a finite number >= 0")
        if not self.gammas or any(not (0.0 <= g <= 1.0) for g in self.gammas):
            raise ScenarioError("every decay gamma must lie in [0, 1]")
        if self.geographic:
            for label, arr in (("points", self.points), ("starts", self.starts), ("ends", self.ends)):
                check_lonlat(arr, label)
        if self.routes is not None:
            if not self.geographic:
                raise ScenarioError("water routes need a geographic scenario")
            if self.routes.nodes.shape != self.nodes.shape or not np.allclose(self.routes.nodes, self.nodes):
                raise ScenarioError("the water routes were computed for other nodes than this scenario's")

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

    @cached_property
    def _depots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The distinct start points, the distinct end points and each robot's index into them."""
        sxy, s_of = _distinct_rows(self.starts)
        exy, e_of = _distinct_rows(self.ends)
        return sxy, exy, s_of, e_of

    @cached_property
    def start_nodes(self) -> np.ndarray:
        """``(m,)`` node where each robot's tour starts (see the node numbering above)."""
        out = self.n_points + self._depots[2]
        out.setflags(write=False)
        return out

    @cached_property
    def end_nodes(self) -> np.ndarray:
        """``(m,)`` node where each robot's tour ends."""
        out = self.n_points + len(self._depots[0]) + self._depots[3]
        out.setflags(write=False)
        return out

    @property
    def n_nodes(self) -> int:
        """Locations plus distinct start and end points: the side of :attr:`dist`."""
        return self.n_points + len(self._depots[0]) + len(self._depots[1])

    @property
    def single_depot(self) -> bool:
        """True when every robot starts at one point and ends at one point."""
        return len(self._depots[0]) == 1 and len(self._depots[1]) == 1

    @property
    def region_names(self) -> list[str]:
        return [r.name for r in self.regions]

    # -- geometry ------------------------------------------------------------------------------------------
    @cached_property
    def nodes(self) -> np.ndarray:
        """``(N, 2)`` coordinates of all nodes: locations, distinct starts, distinct ends."""
        out = np.vstack([self.points, self._depots[0], self._depots[1]])
        out.setflags(write=False)
        return out

    @property
    def travel(self) -> str:
        """``"water"`` when legs follow :attr:`routes`, else ``"air"`` (straight legs; planar scenarios too)."""
        return "air" if self.routes is None else "water"

    @cached_property
    def dist(self) -> np.ndarray:
        """``(N, N)`` distance matrix over :attr:`nodes`, computed once per scenario (the water routes' when
        the scenario has them)."""
        d = distance_matrix(self.nodes, geographic=self.geographic) if self.routes is None else self.routes.dist.view()
        d.setflags(write=False)
        return d

    def path(self, nodes: Sequence[int]) -> np.ndarray:
        """``(k, 2)`` coordinates of a tour through ``nodes`` as travelled: the nodes and, by water, the turn
        points between them."""
        if self.routes is not None:
            return self.routes.path(nodes)
        return self.nodes[np.asarray(list(nodes), dtype=np.int64)].copy()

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

    def furthest_vertex_distances(self) -> np.ndarray:
        """``(m,)`` distance from each robot's start to the observation vertex furthest from it."""
        return self.dist[self.start_nodes, : self.n_points].max(axis=1)

    # -- derived scenarios ---------------------------------------------------------------------------------
    def with_fleet(
        self,
        robots: int | None = None,
        budgets: ArrayLike | None = None,
        access: np.ndarray | None = None,
    ) -> Scenario:
        """A copy with another fleet. ``budgets`` may be one number for every robot.

        Robots keep their start and end points; another number of robots is possible only with a single depot
        (a new robot starts where every robot does).
        """
        m = self.n_robots if robots is None else int(robots)
        if m < 1:
            raise ScenarioError(f"robots must be at least 1, got {m}")
        if m != self.n_robots and not self.single_depot:
            raise ScenarioError(
                f"this scenario places the start and end of each of its {self.n_robots} robots: "
                f"plan it with {self.n_robots} robots, not {m}"
            )
        if budgets is None:
            budgets = self.budgets if m == self.n_robots else np.full(m, float(self.budgets.max()))
        b = (
            np.broadcast_to(np.asarray(budgets, dtype=float), (m,)).copy()
            if np.ndim(budgets) == 0
            else np.asarray(budgets, dtype=float)
        )
        if b.shape != (m,):
            raise ScenarioError(f"{b.size} budgets given for {m} robots")
        acc = np.ones((m, self.n_points), dtype=bool) if access is None else np.asarray(access, dtype=bool)
        if m == self.n_robots:
            return replace(self, budgets=b, access=acc)
        starts, ends = np.repeat(self.starts[:1], m, 0), np.repeat(self.ends[:1], m, 0)
        return replace(self, budgets=b, access=acc, starts=starts, ends=ends)

    def with_budget_factor(self, factor: float = 2.0) -> Scenario:
        """Every robot's budget set to ``factor`` times the distance from its start to its furthest vertex.

        ``factor = 2`` is the paper's rule (Section V-A); ``factor = 1`` is the tighter variant the experiments
        also run. With a single depot every robot gets the same budget.
        """
        if not (factor > 0 and math.isfinite(factor)):
            raise ScenarioError(f"budget factor must be a positive number, got {factor}")
        return replace(self, budgets=factor * self.furthest_vertex_distances())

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


def _distinct_rows(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``xy`` in order of first appearance, and each row's index into them."""
    rows: list[tuple[float, float]] = []
    index = np.empty(len(xy), dtype=np.int64)
    for k, (x, y) in enumerate(xy.tolist()):
        key = (float(x), float(y))
        if key not in rows:
            rows.append(key)
        index[k] = rows.index(key)
    return np.array(rows, dtype=float).reshape(-1, 2), index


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
    point_region: ArrayLike,
    depot: ArrayLike,
    *,
    robots: int = 2,
    budget: float | Sequence[float] | None = None,
    budget_factor: float = 2.0,
    end: ArrayLike | None = None,
    access: np.ndarray | None = None,
    gammas: Sequence[float] = GAMMAS,
    geographic: bool = True,
    metadata: Mapping[str, Any] | None = None,
    routes: SeaRoutes | None = None,
) -> Scenario:
    """Assemble a scenario. Without ``budget`` every robot gets ``budget_factor`` x furthest-vertex distance.

    ``depot`` is every robot's start ``(lon, lat)`` or one per robot, ``(robots, 2)``; ``end`` likewise
    (default: the tours are closed, each ends where it starts). ``routes`` are water routes between the nodes.
    """
    robots = int(robots)
    if robots < 1:
        raise ScenarioError(f"robots must be at least 1, got {robots}")
    depot_xy = as_points(depot, "depot", robots)
    end_xy = depot_xy if end is None else as_points(end, "end", robots)
    scen = Scenario(
        name=name,
        regions=tuple(regions),
        points=points,
        point_region=np.asarray(point_region, dtype=np.int64),
        starts=depot_xy,
        ends=end_xy,
        budgets=np.zeros(robots),
        access=np.ones((robots, len(points)), dtype=bool) if access is None else access,
        gammas=tuple(gammas),
        geographic=geographic,
        metadata=dict(metadata or {}),
        routes=routes,
    )
    if budget is None:
        return scen.with_budget_factor(budget_factor)
    return scen.with_fleet(robots, budget, scen.access)


def as_points(value: ArrayLike, label: str, robots: int) -> np.ndarray:
    """``(robots, 2)`` points from one ``(x, y)`` pair for every robot or one pair per robot."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(f"{label} must be two numbers or one pair per robot, got {value!r}") from None
    if arr.shape == (2,):
        return np.repeat(arr[None], robots, axis=0)
    if arr.shape != (robots, 2):
        raise ScenarioError(f"{label} must be two numbers or one pair for each of the {robots} robots")
    return arr


def as_pair(value: ArrayLike, label: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(f"{label} must be two numbers, got {value!r}") from None
    if arr.size != 2:
        raise ScenarioError(f"{label} must be two numbers, got {arr.size}")
    return arr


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
        f"synthetic-{n_regions}-seed{seed}",
        regions,
        points,
        np.concatenate(owner),
        depot,
        robots=robots,
        budget_factor=budget_factor,
        geographic=geographic,
        metadata={"source": "synthetic", "seed": seed},
    )
