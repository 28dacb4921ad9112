"""Water routes against a brute-force visibility graph on land of our own, and on the GSHHG shore."""

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, MultiPolygon, Polygon

from core.geography import water as W
from core.geography.gnomonic import Gnomonic
from core.geography.shore import Shore
from core.scenario import haversine

PROJ = Gnomonic(150.0, -20.0)


def _shore(polys):
    land = shapely.orient_polygons(MultiPolygon(polys), exterior_cw=False)
    return Shore(PROJ, land, 100.0, 25.0)


def _land():
    """A U-shaped bay, a row of islands across its mouth, a long peninsula, a lake in an island and a cove (km)."""
    km = 1000.0
    bay = Polygon([(0, 0), (40, 0), (40, 30), (34, 30), (34, 6), (6, 6), (6, 30), (0, 30)])
    islands = [shapely.box(8 + 6 * k, 33, 11 + 6 * k, 35) for k in range(4)]
    peninsula = Polygon([(50, -10), (53, -10), (53, 25), (51.5, 28), (50, 25)])
    lake_island = Polygon(shapely.box(60, 0, 75, 12).exterior.coords, [shapely.box(64, 4, 70, 8).exterior.coords])
    # A bay with a bump in it, beyond the nodes: no path enters it, so its corners are left out.
    cove = Polygon(
        [(90, 0), (100, 0), (100, 10), (98, 10), (98, 3), (96, 3), (95, 4), (94, 3), (92, 3), (92, 10), (90, 10)]
    )
    polys = [bay, *islands, peninsula, lake_island, cove]
    return [shapely.affinity.scale(p, km, km, origin=(0, 0)) for p in polys]


def _nodes(shore_, n, seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform((-10_000, -15_000), (80_000, 45_000), size=(4 * n, 2))
    keep = ~shapely.contains_xy(shore_.land, xy[:, 0], xy[:, 1])
    xy = xy[keep][:n]
    return np.vstack([xy, [[67_000.0, 6_000.0], [20_000.0, 15_000.0]]])  # one in the lake, one deep in the bay


def _oracle(shore_, xy):
    """Shortest paths over the visibility graph of every vertex of the land (no pruning, no relaxation): a leg
    is free when its interior does not meet the land's interior."""
    verts = np.vstack([np.asarray(r.coords)[:-1] for p in shore_.polygons for r in (p.exterior, *p.interiors)])
    pts = np.vstack([xy, verts])
    prepared = shore_.land
    shapely.prepare(prepared)
    u, v = [], []
    for i in range(len(pts)):
        segs = [LineString([pts[i], pts[j]]) for j in range(i + 1, len(pts))]
        if not segs:
            continue
        free = ~shapely.relate_pattern(np.array(segs, dtype=object), prepared, "T********")
        js = np.flatnonzero(free) + i + 1
        u += [i] * len(js)
        v += js.tolist()
    ll = PROJ.inverse(pts)
    w = haversine(ll[u], ll[v])
    g = coo_matrix((w, (u, v)), shape=(len(pts), len(pts))).tocsr()
    return dijkstra(g, directed=False, indices=np.arange(len(xy)))[:, : len(xy)]


@pytest.fixture(scope="module")
def case():
    shore_ = _shore(_land())
    xy = _nodes(shore_, 26, seed=3)
    r = W.routes(PROJ.inverse(xy), shore_)
    return shore_, xy, r


def test_distances_match_a_brute_force_visibility_graph(case):
    shore_, xy, r = case
    exact = _oracle(shore_, xy)
    reach = np.isfinite(exact)
    assert np.array_equal(reach, r.dist < W.UNREACHABLE)
    # Corners sit a metre off the land, so a route may be a few metres longer than the exact one, never shorter.
    gap = r.dist[reach] - exact[reach]
    assert gap.min() > -1e-6
    assert np.all(gap <= 1e-3 * exact[reach] + 10.0)
    assert (r.dist > haversine(r.nodes[:, None], r.nodes[None]) * 1.05).sum() > 10  # the land does block


def test_the_matrix_is_a_metric_no_shorter_than_the_great_circle(case):
    _, _, r = case
    d = r.dist
    assert np.array_equal(d, d.T)
    assert np.all(np.diag(d) == 0)
    ok = d < W.UNREACHABLE
    straight = haversine(r.nodes[:, None], r.nodes[None])
    assert np.all(d[ok] >= straight[ok] - 1e-6)
    via = d[:, :, None] + d[None, :, :]  # d[i, j] + d[j, k] over (i, j, k)
    assert np.all(d[:, None, :] <= via.transpose(0, 2, 1).min(axis=2)[:, None, :] + 1e-6)


def test_a_node_in_a_lake_has_no_route_out(case):
    _, xy, r = case
    lake = len(xy) - 2
    assert np.all(np.delete(r.dist[lake], lake) >= W.UNREACHABLE)


def test_every_leg_stays_off_the_land_and_sums_to_its_distance(case):
    shore_, xy, r = case
    n = len(xy)
    checked = 0
    for i in range(n):
        for j in range(i + 1, n):
            if r.dist[i, j] >= W.UNREACHABLE:
                continue
            leg = r.leg(i, j)
            plane = PROJ.forward(leg)
            assert not LineString(plane).intersects(shore_.land) if len(leg) > 1 else True
            assert np.isclose(haversine(leg[:-1], leg[1:]).sum(), r.dist[i, j], rtol=1e-9)
            rev = r.leg(j, i)
            assert np.array_equal(rev, leg[::-1])
            checked += 1
    assert checked > 200


def test_leaving_out_the_bays_changes_no_distance(case, monkeypatch):
    shore_, xy, r = case
    monkeypatch.setattr(W._Land, "_bays", lambda self, rings, nodes: np.zeros(sum(map(len, rings)), bool))
    full = W.routes(PROJ.inverse(xy), shore_)
    assert full.stats["corners"] > r.stats["corners"]  # the bays held corners
    assert np.allclose(full.dist, r.dist, rtol=0, atol=1e-6)


def test_a_tour_is_drawn_through_its_turn_points(case):
    _, _, r = case
    tour = [0, 3, 7, 0]
    line = r.path(tour)
    assert np.allclose(line[0], r.nodes[0]) and np.allclose(line[-1], r.nodes[0])
    assert np.isclose(
        haversine(line[:-1], line[1:]).sum(), sum(r.dist[a, b] for a, b in zip(tour[:-1], tour[1:], strict=True))
    )
