"""Routes over water: the shortest path between every two nodes of a scenario that keeps clear of land.

Land is the GSHHG shoreline (:mod:`core.geography.shoreline`) in the scenario's gnomonic plane
(:mod:`core.geography.gnomonic`, where great circles are straight), simplified to ``tolerance_m`` and grown by
a safety margin ``margin_m`` (:class:`Shore`). A channel narrower than twice the margin is closed; the
tolerance is finer than the margin so that a channel opens or closes where the real shore does, to within it.

A shortest path among polygons bends only at their convex corners (Lozano-Perez & Wesley, "An Algorithm for
Planning Collision-Free Paths Among Polyhedral Obstacles", CACM 1979), and only where it is tangent to the land
on both sides of the corner; corners deep in bays that no path enters are left out (:class:`_Land`). Only the
polygons that some path crosses take part: start with those that cross a straight leg between two nodes, find
every blocked pair's shortest path among their corners, tested against them only, add every polygon such a path
crosses, and search again for the pairs whose paths cross land, until none does. Each round is a relaxation
(less land than there is), so a path that crosses none is shortest over all of it.

Every distance is a shortest path in one graph whose edges are great-circle legs, so the matrix is symmetric
and keeps the triangle inequality the local search relies on; a leg that no land blocks keeps its great-circle
length. A node with no water route to another (a lake, an enclosed lagoon) is :data:`UNREACHABLE` from it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from shapely.geometry import MultiPolygon

from ..scenario import haversine
from . import _visibility as K
from .gnomonic import Gnomonic
from .shore import MARGIN_M, TOLERANCE_M, Shore

#: The smallest window of a ring searched for bays (then four times larger, up to the whole ring).
BAY_WINDOW = 8
#: The distance between two nodes with no water route between them, metres: larger than any budget.
UNREACHABLE = 1e12
#: Corners sit this far outside the grown land, metres, so a leg from one never touches it.
CLEARANCE_M = 1.0
#: Grid cell for the edge bins, metres.
CELL_M = 2000.0


@dataclass(frozen=True, eq=False)
class SeaRoutes:
    """The water routes between a scenario's nodes.

    ``nodes`` are the ``(N, 2)`` lon/lat the routes join; ``dist`` their ``(N, N)`` water distances, metres.
    The path from node ``i`` to node ``j > i`` turns at ``turns[offsets[i * N + j] : offsets[i * N + j + 1]]``
    (lon/lat, in order from ``i``; none for a straight leg). ``stats`` says what the build did.
    """

    nodes: np.ndarray
    dist: np.ndarray
    offsets: np.ndarray
    turns: np.ndarray
    margin_m: float
    tolerance_m: float
    stats: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for arr in (self.nodes, self.dist, self.offsets, self.turns):
            arr.setflags(write=False)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def leg(self, i: int, j: int) -> np.ndarray:
        """``(k, 2)`` lon/lat from node ``i`` to node ``j``: both ends and the turn points between."""
        n = self.n_nodes
        a, b = (i, j) if i < j else (j, i)
        turns = self.turns[self.offsets[a * n + b] : self.offsets[a * n + b + 1]]
        if i > j:
            turns = turns[::-1]
        return np.vstack([self.nodes[i], turns, self.nodes[j]])

    def path(self, nodes: Sequence[int]) -> np.ndarray:
        """The lon/lat polyline of a tour through ``nodes`` in order (turn points between the nodes)."""
        nodes = [int(v) for v in nodes]
        if not nodes:
            return np.empty((0, 2))
        if len(nodes) == 1:
            return self.nodes[nodes].copy()
        legs = [self.leg(a, b)[:-1] for a, b in zip(nodes[:-1], nodes[1:], strict=True)]
        return np.vstack([*legs, self.nodes[nodes[-1]][None]])


class _Land:
    """The grown land as the kernels take it: each polygon's edges (the polygon is the unit in which land joins
    the graph), and its convex corners that a shortest path may turn at, each with its ring neighbours and
    pushed :data:`CLEARANCE_M` off the land.

    A corner deep in a bay is left out (:meth:`_bays`): if the chord across a bay's mouth is clear of land and
    the bay holds no node, a path that enters the bay must leave it through the mouth, and the chord between
    the two crossings is shorter, so no shortest path turns inside it (islands in the bay included). Bays are looked
    for at every scale, from a few vertices of a ring to the whole ring,
    which leaves a reef coast's tens of thousands of corners at the headlands and islands that paths round."""

    def __init__(self, shore_: Shore, nodes: np.ndarray) -> None:
        rings, owner = [], []
        for k, poly in enumerate(shore_.polygons):
            for ring in (poly.exterior, *poly.interiors):
                xy = np.asarray(ring.coords)[:-1]
                if len(xy) >= 3:
                    rings.append(np.ascontiguousarray(xy))
                    owner.append(k)
        self.n_chunks = len(shore_.polygons)
        sizes = np.array([len(r) for r in rings], dtype=np.int64)
        start = np.r_[0, np.cumsum(sizes)[:-1]] if len(rings) else np.zeros(0, np.int64)
        xy = np.concatenate(rings) if rings else np.empty((0, 2))
        # Each vertex's neighbours on its own ring, over all rings at once.
        ring_of = np.repeat(np.arange(len(rings)), sizes)
        at = np.arange(len(xy)) - start[ring_of]
        nxt = xy[start[ring_of] + (at + 1) % sizes[ring_of]]
        prv = xy[start[ring_of] + (at - 1) % sizes[ring_of]]
        self.ex = np.ascontiguousarray(np.c_[xy[:, 0], nxt[:, 0]])
        self.ey = np.ascontiguousarray(np.c_[xy[:, 1], nxt[:, 1]])
        self.echunk = np.asarray(owner, dtype=np.int64)[ring_of]
        self.grid = K.Grid(self.ex, self.ey, self.echunk, CELL_M)
        a, b = xy - prv, nxt - xy
        convex = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] > 0  # the land is on the left of every ring
        # Out along the mean of the two edges' right normals (the water side of each).
        na = np.c_[a[:, 1], -a[:, 0]] / np.maximum(np.hypot(a[:, 0], a[:, 1]), 1e-12)[:, None]
        nb = np.c_[b[:, 1], -b[:, 0]] / np.maximum(np.hypot(b[:, 0], b[:, 1]), 1e-12)[:, None]
        out = na + nb
        out /= np.maximum(np.hypot(out[:, 0], out[:, 1]), 1e-12)[:, None]
        keep = convex & ~self._bays(rings, nodes)
        self.vx = np.ascontiguousarray((xy + CLEARANCE_M * out)[keep])
        self.prev, self.nxt = np.ascontiguousarray(prv[keep]), np.ascontiguousarray(nxt[keep])
        self.owner = self.echunk[keep]
        self.stats = {"vertices": float(len(keep)), "corners": float(keep.sum())}

    def _bays(self, rings: list[np.ndarray], nodes: np.ndarray) -> np.ndarray:
        """Per ring vertex, whether it lies strictly inside a bay that no shortest path enters (see the class)."""
        ring_of, first, last = [], [], []
        for r, xy in enumerate(rings):
            n = len(xy)
            found = [K.pockets(xy[:, 0], xy[:, 1], n, n, True)]
            w = BAY_WINDOW
            while w < n:
                found.append(K.pockets(xy[:, 0], xy[:, 1], w, w // 2, False))
                w *= 4
            f = np.concatenate([p[0] for p in found])
            last_ = np.concatenate([p[1] for p in found])
            ring_of.append(np.full(len(f), r))
            first.append(f)
            last.append(last_)
        sizes = np.array([len(xy) for xy in rings], dtype=np.int64)
        base = np.r_[0, np.cumsum(sizes)]
        out = np.zeros(int(base[-1]), dtype=bool)
        if not rings:
            return out
        ring = np.concatenate(ring_of)
        f, last_ = np.concatenate(first), np.concatenate(last)
        if not len(f):
            return out
        # The same pocket is found in overlapping windows and at several scales: keep each once.
        span = int(sizes.max()) + 1
        key = np.unique((base[ring] + f % sizes[ring]) * span + (last_ - f))
        at_, length_ = key // span, key % span
        ring = np.searchsorted(base, at_, side="right") - 1
        f = at_ - base[ring]
        last_ = f + length_
        allxy = np.concatenate(rings)
        # Twice the signed area of each pocket (the ring from f to last, then the chord back), from running sums
        # of the shoelace terms over each ring gone round twice. Water lies to the right of the ring, so a bay
        # traced that way is clockwise: a negative area.
        nxt = np.r_[np.arange(1, len(allxy)), 0]
        nxt[base[1:] - 1] = base[:-1]  # each ring closes on its first vertex
        x, y = allxy[:, 0], allxy[:, 1]
        term = x * y[nxt] - x[nxt] * y
        run = [np.r_[0.0, np.cumsum(np.tile(term[base[r] : base[r + 1]], 2))] for r in range(len(rings))]
        at = np.r_[0, np.cumsum([len(q) for q in run])]
        flat = np.concatenate(run)
        a = allxy[base[ring] + f % sizes[ring]]
        b = allxy[base[ring] + last_ % sizes[ring]]
        area = flat[at[ring] + last_] - flat[at[ring] + f] + (b[:, 0] * a[:, 1] - a[:, 0] * b[:, 1])
        cand = np.flatnonzero(area < 0)
        chord_clear = K.clear(
            a[cand, 0], a[cand, 1], b[cand, 0], b[cand, 1], *self.grid.args(), np.ones(self.n_chunks, bool)
        )
        cand = cand[chord_clear]
        # The outlines of the bays left.
        length = last_[cand] - f[cand] + 1
        pos = np.repeat(f[cand] - np.r_[0, np.cumsum(length)[:-1]], length) + np.arange(length.sum())
        pos = base[np.repeat(ring[cand], length)] + pos % np.repeat(sizes[ring[cand]], length)
        bays = shapely.polygons(shapely.linearrings(allxy[pos], indices=np.repeat(np.arange(len(cand)), length)))
        valid = shapely.is_valid(bays)
        cand, bays = cand[valid], bays[valid]
        hit, _ = shapely.STRtree(shapely.points(nodes)).query(bays, predicate="contains_properly")
        clean = np.ones(len(cand), dtype=bool)
        clean[hit] = False
        cand, bays = cand[clean], bays[clean]
        # Islands inside a clean bay are never rounded either.
        _, inner = shapely.STRtree(shapely.points(allxy)).query(bays, predicate="contains_properly")
        out[inner] = True
        # Mark the vertices strictly between each clean bay's ends (a difference array over each ring, twice
        # round so that a bay may run past the ring's start).
        for r in np.unique(ring[cand]):
            sel = cand[ring[cand] == r]
            n = int(sizes[r])
            d = np.zeros(2 * n + 1, dtype=np.int64)
            np.add.at(d, f[sel] % n + 1, 1)
            np.add.at(d, f[sel] % n + (last_[sel] - f[sel]), -1)
            inside = np.cumsum(d)[: 2 * n]
            out[base[r] : base[r + 1]] |= (inside[:n] + inside[n:]) > 0
        return out

    def corners(self, included: np.ndarray) -> np.ndarray:
        """The corners of the polygons ``included``."""
        return np.flatnonzero(included[self.owner])


def _parts(total: int, threads: int) -> list[np.ndarray]:
    """The parts :func:`_split` makes of ``arange(total)``."""
    rows = np.arange(total)
    return [rows[k::threads] for k in range(threads)] if threads > 1 and total > 1 else [rows]


def _split(rows: np.ndarray, threads: int, run: Callable[[np.ndarray], Any]) -> list[Any]:
    """``run`` on interleaved parts of ``rows`` on threads of their own (the kernels release the GIL); rows
    early in a triangle of pairs have more pairs, so parts take every ``threads``-th row."""
    parts = [rows[k] for k in _parts(len(rows), threads)]
    if len(parts) == 1:
        return [run(parts[0])]
    with ThreadPoolExecutor(len(parts)) as pool:
        return list(pool.map(run, parts))


def _clear(
    gx: np.ndarray, eu: np.ndarray, ev: np.ndarray, grid: K.GridArgs, mask: np.ndarray, threads: int
) -> np.ndarray:
    """Whether each leg ``(eu[k], ev[k])`` between graph vertices crosses none of the chunks ``mask``."""

    def run(k: np.ndarray) -> np.ndarray:
        return K.clear(gx[eu[k], 0], gx[eu[k], 1], gx[ev[k], 0], gx[ev[k], 1], *grid, mask)

    keep = np.empty(len(eu), dtype=bool)
    for k, part in zip(_parts(len(eu), threads), _split(np.arange(len(eu)), threads, run), strict=True):
        keep[k] = part
    return keep


def _shortest(csr: Any, sources: np.ndarray, need: np.ndarray, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Distances from each source to the nodes and the predecessors of every vertex (:func:`K.shortest`)."""
    indptr, indices = csr.indptr.astype(np.int64), csr.indices.astype(np.int64)

    def run(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return K.shortest(indptr, indices, csr.data, sources[k], need[k])

    d = np.empty(need.shape)
    pred = np.empty((len(sources), csr.shape[0]), dtype=np.int32)
    for k, (dk, pk) in zip(_parts(len(sources), threads), _split(np.arange(len(sources)), threads, run), strict=True):
        d[k], pred[k] = dk, pk
    return d, pred


def _visible(
    gx: np.ndarray, land: _Land, cur: np.ndarray, n: int, included: np.ndarray, grid: K.GridArgs, j0: int, threads: int
) -> tuple[np.ndarray, np.ndarray]:
    """The legs in sight between graph vertices ``i < j`` with ``j >= j0`` (the nodes, then land vertices
    ``cur``), tangent at the corners they end at, against the chunks ``included``."""
    g = len(gx)
    prev = np.vstack([gx[:n], land.prev[cur]])
    nxt = np.vstack([gx[:n], land.nxt[cur]])
    args = (gx[:, 0].copy(), gx[:, 1].copy(), prev, nxt, *grid, included)
    cap = 256

    def run(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        count, found = K.visible(*args, rows, j0, cap)
        over = np.flatnonzero(count > cap)
        if len(over):  # rows that saw more than cap: ask again with room for all
            c2, f2 = K.visible(*args, rows[over], j0, int(count[over].max()))
            u_over = np.repeat(rows[over], c2)
            v_over = f2[np.arange(f2.shape[1])[None, :] < c2[:, None]]
            count[over] = 0
        else:
            u_over = v_over = np.empty(0, dtype=np.int64)
        mask = np.arange(cap)[None, :] < np.minimum(count, cap)[:, None]
        return np.r_[np.repeat(rows, np.minimum(count, cap)), u_over], np.r_[found[mask], v_over]

    parts = _split(np.arange(g, dtype=np.int64), threads, run)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def routes(nodes: np.ndarray, shore_: Shore, *, threads: int | None = None) -> SeaRoutes:
    """Water routes between ``nodes`` (lon/lat, every one off the grown land: :meth:`Shore.to_water`), computed
    on ``threads`` threads (default: one per core)."""
    threads = max(1, int(threads or os.cpu_count() or 1))
    t0 = time.perf_counter()
    spent: dict[str, float] = {}
    clock = [t0]

    def tick(label: str) -> None:
        now = time.perf_counter()
        spent[label] = spent.get(label, 0.0) + now - clock[0]
        clock[0] = now

    ll = np.asarray(nodes, dtype=float).reshape(-1, 2)
    n = len(ll)
    xy = shore_.proj.forward(ll)
    straight = haversine(ll[:, None, :], ll[None, :, :])
    land = _Land(shore_, xy)
    tick("land_s")
    grid = land.grid.args()
    every = np.ones(land.n_chunks, dtype=np.bool_)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    blocked = np.zeros((n, n), dtype=bool)
    included = np.zeros(land.n_chunks, dtype=bool)
    for rows, (part, hits) in zip(
        _parts(n, threads),
        _split(np.arange(n, dtype=np.int64), threads, lambda rows: K.blocked_pairs(x, y, *grid, every, rows)),
        strict=True,
    ):
        blocked[rows] = part
        included |= hits
    # Each blocked pair is searched from the end that comes first along the nodes' longer axis: every search
    # then reaches only the nodes on one side of its source, half the graph on average, rather than all of it.
    axis = np.linalg.svd(xy - xy.mean(axis=0), full_matrices=False)[2][0] if n > 1 else np.zeros(2)
    rank = np.empty(n, dtype=np.int64)
    rank[np.argsort(xy @ axis, kind="stable")] = np.arange(n)
    both = blocked | blocked.T
    pi, pj = np.nonzero(both & (rank[None, :] > rank[:, None]))
    tick("straight_s")
    dist = straight.copy()
    offsets = np.zeros(n * n + 1, dtype=np.int64)
    turns = np.empty((0, 2))
    rounds = graph = edges = searched = 0
    if len(pi):
        pi64, pj64 = pi.astype(np.int64), pj.astype(np.int64)
        pair_d = np.full(len(pi), np.inf)
        found: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * len(pi)  # each pair's path, once fixed
        active = np.arange(len(pi))  # the pairs whose paths may still cross land left out
        cur = np.empty(0, dtype=np.int64)  # the land vertices in the graph, in the order they joined
        eu, ev = np.nonzero(np.triu(~blocked, 1))  # node pairs in sight of each other
        added = included.copy()
        while True:
            rounds += 1
            take = np.zeros(len(land.vx), dtype=bool)
            take[land.corners(included)] = True
            take[cur] = False
            old = n + len(cur)
            cur = np.r_[cur, np.flatnonzero(take)]
            graph = n + len(cur)
            gx = np.vstack([xy, land.vx[cur]])
            if rounds > 1 and len(eu):  # the legs found before, against the land added since
                keep = _clear(gx, eu, ev, grid, added, threads)
                eu, ev = eu[keep], ev[keep]
            u, v = _visible(gx, land, cur, n, included, grid, old, threads)
            eu, ev = np.r_[eu, u], np.r_[ev, v]
            tick("visible_s")
            gll = np.vstack([ll, shore_.proj.inverse(land.vx[cur])])
            w = haversine(gll[eu], gll[ev])
            csr = coo_matrix((np.r_[w, w], (np.r_[eu, ev], np.r_[ev, eu])), shape=(graph, graph)).tocsr()
            edges = len(eu)
            ai, aj = pi64[active], pj64[active]
            searched += len(active)
            sources = np.unique(ai)
            row = np.full(n, -1, dtype=np.int64)
            row[sources] = np.arange(len(sources))
            need = np.zeros((len(sources), n), dtype=bool)  # the targets each source's search must reach
            need[row[ai], aj] = True
            d, pred = _shortest(csr, sources, need, threads)
            pair_d[active] = d[row[ai], aj]
            tick("dijkstra_s")
            off, items = K.trace(pred, row, ai, aj)
            # Every leg of every path, tested against the land left out; a path that crosses none is shortest
            # over all the land (it is shortest over part of it), so only the others are searched again.
            a, b = K.legs(ai, aj, off, items)
            keys, leg_of = np.unique(np.minimum(a, b) * graph + np.maximum(a, b), return_inverse=True)
            crossed, added = K.crossings(
                gx[keys // graph, 0], gx[keys // graph, 1], gx[keys % graph, 0], gx[keys % graph, 1], *grid, ~included
            )
            pair_of_leg = np.repeat(np.arange(len(active)), np.diff(off) + 1)
            again = np.zeros(len(active), dtype=bool)
            again[pair_of_leg[crossed[leg_of]]] = True
            for k in np.flatnonzero(~again):
                found[active[k]] = items[off[k] : off[k + 1]]
            tick("check_s")
            if not added.any():
                break
            included |= added
            active = active[again]
        dist[pi, pj] = np.where(np.isfinite(pair_d), pair_d, UNREACHABLE)
        dist[pj, pi] = dist[pi, pj]
        # Paths are kept from the lower node to the higher: a pair searched from its higher node is reversed.
        lo, hi = np.minimum(pi, pj), np.maximum(pi, pj)
        order = np.argsort(lo * n + hi, kind="stable")
        chains = [found[p] if pi[p] < pj[p] else found[p][::-1] for p in order]
        counts = np.zeros(n * n + 1, dtype=np.int64)
        counts[lo[order] * n + hi[order] + 1] = [len(c) for c in chains]
        offsets = np.cumsum(counts)
        turns = gll[np.concatenate(chains)] if chains else np.empty((0, 2))
    np.fill_diagonal(dist, 0.0)
    stats = {
        "nodes": float(n),
        "pairs": float(n * (n - 1) / 2),
        "blocked": float(len(pi)),
        "rounds": float(rounds),
        "searched": float(searched),
        "graph": float(graph),
        "edges": float(edges),
        "chunks": float(included.sum()),
        **land.stats,
        **spent,
        "seconds": time.perf_counter() - t0,
    }
    return SeaRoutes(ll, dist, offsets, turns, shore_.margin_m, shore_.tolerance_m, stats)


def warm_up() -> None:
    """Compile the water-route kernels (or load them from the cache): routes around one square island."""
    island = shapely.orient_polygons(MultiPolygon([shapely.box(-1000.0, -1000.0, 1000.0, 1000.0)]), exterior_cw=False)
    proj = Gnomonic(0.0, 0.0)
    nodes = proj.inverse(np.array([[-3000.0, 0.0], [3000.0, 0.0], [0.0, 3000.0]]))
    routes(nodes, Shore(proj, island, MARGIN_M, TOLERANCE_M))
