"""Local search over the whole fleet: the descent of the ``local`` solver and of every ILS iteration.

The objective is the submodular reward: it depends on the tours only through the fleet's visit counts
``psi``, so the marginal value of one more visit of region ``i`` is ``gain[i, psi_i]`` and the value of a
robot's last visit there is ``gain[i, psi_i - 1]`` (the gain rows are non-increasing). The neighbourhoods
(the fleet's are searched for their best move; within a tour, :mod:`core.planning.tour_moves` takes the
best move around one node at a time and confirms the optimum exhaustively):

- 2-opt (Croes 1958) and or-opt (Or 1976; segments of 1-3 vertices, both orientations) within a tour;
- cheapest insertion of an unvisited vertex, the best reward / extra length ratio over the fleet first;
- replacement of a visited vertex by an unvisited one (same robot) that raises the reward and fits;
- relocation of a vertex to another robot, or exchange of two robots' vertices, that shortens the fleet
  (frees budget for later insertions);
- dropping visits whose marginal reward is zero (same reward, shorter tours).

Each accepted move raises the reward, or keeps it and shortens a tour, so the descent terminates in a local
optimum of all of them. Distances must be symmetric (Euclidean, haversine).

The state is a :class:`~core.planning.fleet.Fleet`; the within-tour moves are in
:mod:`core.planning.tour_moves`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from ..scenario import Scenario
from ._compiled import EPS, JIT, Problem, pairwise_sum, problem
from .fleet import (
    NO_RNG,
    Fleet,
    blank_fleet,
    ensure_insertions,
    insert_vertex,
    load,
    new_fleet,
    pack,
    remove_at,
    set_tour,
    start_arrays,
    start_fleet,
    tours_of,
    value,
)
from .greedy import NO_START, greedy_fleet
from .tour_moves import shorten

__all__ = ["NO_RNG", "Fleet", "descend", "local", "new_fleet", "pack", "plan_many", "tours_of", "value"]


# -- moves that raise the reward ----------------------------------------------------------------------------------
@njit(**JIT)
def _best_insertion(p: Problem, f: Fleet, rng: np.random.Generator, noise: float) -> tuple[int, int]:
    """The (robot, location) of the best reward / extra length ratio among the insertions that fit and add
    reward, ratios multiplied by a uniform draw in ``[1 - noise, 1 + noise]`` when ``noise > 0`` (one draw
    per candidate, in the order of the candidates, whether it fits or not); ``(-1, -1)`` if none fits."""
    m, L = p.access.shape
    best, bk, bv = -np.inf, -1, -1
    for k in range(m):
        slack = p.limit[k] - f.length[k]
        for v in range(L):
            if p.access[k, v] and not f.on[k, v]:
                r = p.region[v]
                g = p.gain[r, f.psi[r]]
                c = f.ins_cost[k, v]
                ratio = g / max(c, 1e-12)
                if noise > 0:
                    ratio = ratio * rng.uniform(1.0 - noise, 1.0 + noise)
                if g > 0 and c <= slack and ratio > best:
                    best, bk, bv = ratio, k, v
    return bk, bv


@njit(**JIT)
def insert(p: Problem, f: Fleet, dirty: np.ndarray, rng: np.random.Generator, noise: float) -> bool:
    """Cheapest insertions, best reward / extra length ratio over the whole fleet first, while any fits.

    With ``noise > 0`` every ratio is multiplied by a uniform draw in ``[1 - noise, 1 + noise]`` (the
    diversification of the iterated local search; the descent itself inserts without noise). The draws are
    made only when some insertion fits, so a search that ends draws nothing more.
    """
    changed = False
    for k in range(p.access.shape[0]):
        ensure_insertions(p, f, k)
    while True:
        bk, bv = _best_insertion(p, f, rng, 0.0)
        if bk < 0:
            return changed
        if noise > 0:
            bk, bv = _best_insertion(p, f, rng, noise)
        insert_vertex(p, f, bk, f.ins_pos[bk, bv], bv)
        dirty[bk] = True
        changed = True


@njit(**JIT)
def _three_cheapest(d: np.ndarray, seq: np.ndarray, n: int, c: int, val: np.ndarray, edge: np.ndarray) -> None:
    """The three cheapest insertion edges of ``c`` into ``seq[:n]`` (fewer if the tour has fewer edges)."""
    v0 = v1 = v2 = np.inf
    e0 = e1 = e2 = -1
    for e in range(n - 1):
        a, b = seq[e], seq[e + 1]
        x = (d[a, c] + d[c, b]) - d[a, b]
        if x < v2:
            if x < v1:
                v2, e2 = v1, e1
                if x < v0:
                    v1, e1 = v0, e0
                    v0, e0 = x, e
                else:
                    v1, e1 = x, e
            else:
                v2, e2 = x, e
    val[0], val[1], val[2] = v0, v1, v2
    edge[0], edge[1], edge[2] = e0, e1, e2


@njit(**JIT)
def _swap_fits(
    p: Problem,
    f: Fleet,
    k: int,
    seq: np.ndarray,
    n: int,
    pi: int,
    c: int,
    base: float,
    top_v: np.ndarray,
    top_e: np.ndarray,
    known: np.ndarray,
) -> bool:
    """Does location ``c`` fit tour ``k`` in place of the vertex at position ``pi``? It goes to the cheaper of
    the merged edge and its cheapest edge not touching the removed vertex; ``base`` is the tour's length
    without that vertex."""
    d = p.d
    other = f.ins_cost[k, c]
    at = f.ins_pos[k, c]
    if at == pi - 1 or at == pi:  # its cheapest edge touches the removed vertex: the next cheapest
        if not known[c]:
            _three_cheapest(d, seq, n, c, top_v[c], top_e[c])
            known[c] = True
        other = np.inf
        for j in range(3):
            ej = top_e[c, j]
            if ej >= 0 and ej != pi - 1 and ej != pi and top_v[c, j] < other:
                other = top_v[c, j]
    prev, nxt = seq[pi - 1], seq[pi + 1]
    merged = (d[prev, c] + d[c, nxt]) - d[prev, nxt]
    return base + min(other, merged) <= p.limit[k]


@njit(**JIT)
def replace(p: Problem, f: Fleet, dirty: np.ndarray) -> bool:
    """Best swap of a visited vertex for an unvisited one (same robot) that raises the reward and fits.

    The unvisited vertex goes to its cheapest position in the tour without the removed one: the cheapest
    of the merged edge and of the edges that do not touch the removed vertex. The swap taken is the one an
    exhaustive scan finds (largest gain; ties to the first robot, position and location), found faster:
    for each visited vertex either the candidates in order of their reward until one fits, or only those
    that can fit at all (cheapest insertion within the budget the removal frees, or near the gap it
    leaves), whichever list is shorter.
    """
    d = p.d
    m, L = p.access.shape
    best_delta = EPS * max(1.0, abs(value(p, f)))
    bk, bi, bv = -1, -1, -1
    top_v = np.empty((L, 3))
    top_e = np.empty((L, 3), dtype=np.int64)
    known = np.zeros(L, dtype=np.bool_)
    cand = np.empty(L, dtype=np.int64)
    g = np.empty(L)
    gc = np.empty(L)
    v0 = np.empty(L)
    is_cand = np.zeros(L + 2, dtype=np.bool_)
    near = np.empty(2 * p.nbr.shape[1], dtype=np.int64)  # candidates near the gap, from two lists
    for k in range(m):
        n = f.n[k]
        if n == 2:
            continue
        seq = f.seq[k]
        ensure_insertions(p, f, k)
        nc = 0
        for c in range(L):
            if p.access[k, c] and not f.on[k, c]:
                cand[nc] = c
                g[nc] = p.gain[p.region[c], f.psi[p.region[c]]]
                v0[nc] = f.ins_cost[k, c]
                known[c] = False
                is_cand[c] = True
                nc += 1
        if nc == 0:
            continue
        by_g = np.argsort(-g[:nc], kind="mergesort")  # by reward, then by location (stable)
        by_v = np.argsort(v0[:nc], kind="mergesort")  # by cheapest insertion
        gs = g[by_g]
        vs = v0[by_v]
        for o in range(nc):
            gc[cand[o]] = g[o]
        slack = p.limit[k] - f.length[k]
        for pi in range(1, n - 1):
            u = seq[pi]
            ru = p.region[u]
            loss = p.gain[ru, f.psi[ru] - 1]
            if not gs[0] - loss > best_delta:
                continue
            prev, nxt = seq[pi - 1], seq[pi + 1]
            rem = (d[prev, u] + d[u, nxt]) - d[prev, nxt]
            base = f.length[k] - rem
            # how many candidates could beat the best swap, and how many could fit at all
            lo, hi = 0, nc
            while lo < hi:
                mid = (lo + hi) // 2
                if gs[mid] - loss > best_delta:
                    lo = mid + 1
                else:
                    hi = mid
            n_gain = lo
            need = (slack + rem) * (1 + 1e-9) + 1e-9
            n_fit = np.searchsorted(vs, need, side="right")
            n_near = 0
            if n_fit < n_gain:
                radius = 0.5 * (d[prev, nxt] + need)
                for end in (prev, nxt):
                    got = 0
                    K = p.nbr.shape[1]
                    for j in range(K):
                        y = p.nbr[end, j]
                        if d[end, y] > radius * (1 + 1e-9) + 1e-9:
                            break
                        got += 1
                        if y < L and is_cand[y]:
                            near[n_near] = y
                            n_near += 1
                    if got == K and K < d.shape[0] - 1:
                        n_near = L + 1  # the list ends inside the radius: use the reward order
                        break
            if n_gain <= n_fit + n_near:
                for o in range(n_gain):
                    c = cand[by_g[o]]
                    if p.region[c] == ru:
                        continue  # the same region: its next visit is worth what u's was, no gain
                    if _swap_fits(p, f, k, seq, n, pi, c, base, top_v, top_e, known):
                        best_delta, bk, bi, bv = gs[o] - loss, k, pi - 1, c
                        break
            else:
                best_u, best_c = best_delta, -1
                for o in range(n_fit + n_near):
                    c = cand[by_v[o]] if o < n_fit else near[o - n_fit]
                    delta = gc[c] - loss
                    if p.region[c] == ru or not (delta > best_u or (delta == best_u and best_c >= 0 and c < best_c)):
                        continue
                    if _swap_fits(p, f, k, seq, n, pi, c, base, top_v, top_e, known):
                        best_u, best_c = delta, c
                if best_c >= 0:
                    best_delta, bk, bi, bv = best_u, k, pi - 1, best_c
        for o in range(nc):
            is_cand[cand[o]] = False
    if bk < 0:
        return False
    remove_at(p, f, bk, bi)
    ensure_insertions(p, f, bk)
    insert_vertex(p, f, bk, f.ins_pos[bk, bv], bv)
    dirty[bk] = True
    return True


@njit(**JIT)
def drop_useless(p: Problem, f: Fleet, dirty: np.ndarray) -> bool:
    """Remove visits whose region's last visit adds nothing (zero gain): same reward, shorter tours.

    Visits are dropped one at a time, re-reading the count, so a region keeps every visit that counts.
    """
    changed = False
    for k in range(f.n.size):
        n = f.n[k]
        if n == 2:
            continue
        seq = f.seq[k]
        useless = False
        for i in range(1, n - 1):
            r = p.region[seq[i]]
            if not p.gain[r, f.psi[r] - 1] > 0:
                useless = True
        if not useless:
            continue
        psi = f.psi.copy()
        cnt = 0
        for i in range(1, n - 1):
            v = seq[i]
            r = p.region[v]
            if p.gain[r, psi[r] - 1] <= 0:
                psi[r] -= 1  # dropped: the region's remaining visits are read with one fewer
            else:
                f.tmp[cnt] = v
                cnt += 1
        set_tour(p, f, k, f.tmp, cnt)
        dirty[k] = True
        changed = True
    return changed


@njit(**JIT)
def move_between(p: Problem, f: Fleet, dirty: np.ndarray) -> bool:
    """Best relocation of a vertex to another robot, or exchange of two robots' vertices, that shortens the
    fleet's total length and keeps both tours within budget (frees budget for later insertions)."""
    d = p.d
    m = f.n.size
    best_delta = 0.0
    kind, bk, bl, bi, bj = -1, -1, -1, -1, -1
    tol = EPS * max(1.0, pairwise_sum(f.length, 0, m))
    for k in range(m):
        nk = f.n[k]
        if nk == 2:
            continue
        sk = f.seq[k]
        for l in range(m):
            if l == k:
                continue
            nl = f.n[l]
            sl = f.seq[l]
            # relocate u from k into l: its cheapest insertion is in l's insertion table
            ensure_insertions(p, f, l)
            bd, bd_i = np.inf, 0
            for pi in range(1, nk - 1):
                u, prev, nxt = sk[pi], sk[pi - 1], sk[pi + 1]
                delta = np.inf
                if p.access[l, u] and not f.on[l, u]:
                    ins = f.ins_cost[l, u]
                    if f.length[l] + ins <= p.limit[l]:
                        delta = ins - ((d[prev, u] + d[u, nxt]) - d[prev, nxt])
                if delta < bd:
                    bd, bd_i = delta, pi - 1
            if bd < best_delta - tol:
                best_delta, kind, bk, bl, bi, bj = bd, 0, k, l, bd_i, -1
            if l > k and nl > 2:
                # exchange u (in k) and v (in l), each taking the other's place
                bt, bt_i, bt_j = np.inf, 0, 0
                for pi in range(1, nk - 1):
                    u, prev, nxt = sk[pi], sk[pi - 1], sk[pi + 1]
                    if not (p.access[l, u] and not f.on[l, u]):
                        continue
                    out_k = d[prev, u] + d[u, nxt]
                    for qi in range(1, nl - 1):
                        v, lprev, lnxt = sl[qi], sl[qi - 1], sl[qi + 1]
                        if not (p.access[k, v] and not f.on[k, v]):
                            continue
                        dk = (d[prev, v] + d[v, nxt]) - out_k
                        dl = (d[u, lprev] + d[u, lnxt]) - (d[lprev, v] + d[v, lnxt])
                        if f.length[k] + dk <= p.limit[k] and f.length[l] + dl <= p.limit[l]:
                            tot = dk + dl
                            if tot < bt:
                                bt, bt_i, bt_j = tot, pi - 1, qi - 1
                if bt < best_delta - tol:
                    best_delta, kind, bk, bl, bi, bj = bt, 1, k, l, bt_i, bt_j
    if kind < 0:
        return False
    if kind == 0:
        v = f.seq[bk, bi + 1]
        remove_at(p, f, bk, bi)
        ensure_insertions(p, f, bl)
        insert_vertex(p, f, bl, f.ins_pos[bl, v], v)
    else:
        u, v = f.seq[bk, bi + 1], f.seq[bl, bj + 1]
        cnt = f.n[bk] - 2
        for i in range(cnt):
            f.tmp[i] = f.seq[bk, i + 1]
        f.tmp[bi] = v
        set_tour(p, f, bk, f.tmp, cnt)
        cnt = f.n[bl] - 2
        for i in range(cnt):
            f.tmp[i] = f.seq[bl, i + 1]
        f.tmp[bj] = u
        set_tour(p, f, bl, f.tmp, cnt)
    dirty[bk] = True
    dirty[bl] = True
    return True


# -- the descent ------------------------------------------------------------------------------------------------------
@njit(**JIT)
def descend(p: Problem, f: Fleet, rng: np.random.Generator) -> None:
    """Apply improving moves until none is left: a local optimum for all the neighbourhoods above.

    (``rng`` is not drawn from; it is there so the insertion kernel has one signature.)
    """
    m = f.n.size
    dirty = np.ones(m, dtype=np.bool_)
    drop_useless(p, f, dirty)
    while True:
        for k in range(m):
            if dirty[k]:
                shorten(p, f, k)
        dirty[:] = False
        if insert(p, f, dirty, rng, 0.0):
            continue
        if replace(p, f, dirty):
            continue
        if move_between(p, f, dirty):
            continue
        return


def local(
    scenario: Scenario, w: np.ndarray, *, seed: int = 0, start: Sequence[Sequence[int]] | None = None, **_: object
) -> list[np.ndarray]:
    """The ``local`` solver (fast mode): the paper's greedy, then one descent to a local optimum.

    ``start`` (feasible tours, one per robot) replaces the greedy: the descent then returns tours at least as
    good as ``start`` under ``w``, a local optimum near them. Deterministic (``seed`` unused).
    """
    prob = problem(scenario, w)
    f = start_fleet(scenario, prob, start)
    descend(prob, f, NO_RNG)
    return tours_of(f)


@njit(**JIT)
def plan_batch(
    p0: Problem,
    greedy_access: np.ndarray,
    gains: np.ndarray,
    cums: np.ndarray,
    descent: bool,
    warm: bool,
    rng: np.random.Generator,
    tours: np.ndarray,
    counts: np.ndarray,
) -> None:
    """The ``greedy`` (``descent`` false) or ``local`` tours of every gain table ``gains[b]``: robot ``k``'s
    tour for table ``b`` is ``tours[b, k, :counts[b, k]]``. The same computation as one solve per table,
    in one call (``p0`` gives everything but the gains). With ``warm`` the descent starts from the tours
    already in ``tours[b]`` instead of the greedy."""
    m, L = p0.access.shape
    R = gains.shape[1]
    order = np.arange(m)
    for b in range(gains.shape[0]):
        if not warm:
            greedy_fleet(p0.d, p0.s, p0.t, p0.limit, greedy_access, p0.region, gains[b], order, tours[b], counts[b])
        if not descent:
            continue
        p = Problem(p0.d, p0.region, gains[b], cums[b], p0.access, p0.limit, p0.nbr, p0.s, p0.t)
        f = blank_fleet(m, L, R, p0.d.shape[0])
        load(p, f, tours[b], counts[b])
        descend(p, f, rng)
        for k in range(m):
            cnt = f.n[k] - 2
            for i in range(cnt):
                tours[b, k, i] = f.seq[k, i + 1]
            counts[b, k] = cnt


def plan_many(
    scenario: Scenario,
    weights: Sequence[np.ndarray],
    *,
    descent: bool = True,
    start: Sequence[Sequence[int]] | None = None,
) -> list[list[np.ndarray]]:
    """The ``local`` (or, without ``descent``, ``greedy``) tours for each weight vector, in one kernel call;
    ``start`` as in :func:`local` (every descent starts from those tours)."""
    from ..features import gain_table

    if start is not None and not descent:
        raise ValueError(NO_START)
    p0 = problem(scenario, weights[0])
    gains = np.ascontiguousarray(np.stack([gain_table(scenario, w) for w in weights]))
    cums = np.ascontiguousarray(np.concatenate([np.zeros(gains.shape[:2] + (1,)), np.cumsum(gains, axis=2)], axis=2))
    m, L = scenario.n_robots, scenario.n_points
    tours = np.zeros((len(weights), m, L + 2), dtype=np.int64)
    counts = np.zeros((len(weights), m), dtype=np.int64)
    if start is not None:
        tours[:], counts[:] = start_arrays(scenario, start)
    warm = start is not None
    plan_batch(p0, np.ascontiguousarray(scenario.access), gains, cums, descent, warm, NO_RNG, tours, counts)
    return [[tours[b, k, : counts[b, k]].copy() for k in range(m)] for b in range(len(weights))]
