"""Local search over the whole fleet: the descent of the ``local`` solver and of every ILS iteration.

The objective is the submodular reward: it depends on the tours only through the fleet's visit counts
``psi``, so the marginal value of one more visit of region ``i`` is ``gain[i, psi_i]`` and the value of a
robot's last visit there is ``gain[i, psi_i - 1]`` (the gain rows are non-increasing). The neighbourhoods,
each searched for its best move (best improvement):

- 2-opt (Croes 1958) and or-opt (Or 1976; segments of 1-3 vertices, both orientations) within a tour;
- cheapest insertion of an unvisited vertex, the best reward / extra length ratio over the fleet first;
- replacement of a visited vertex by an unvisited one (same robot) that raises the reward and fits;
- relocation of a vertex to another robot, or exchange of two robots' vertices, that shortens the fleet
  (frees budget for later insertions);
- dropping visits whose marginal reward is zero (same reward, shorter tours).

Each accepted move raises the reward, or keeps it and shortens a tour, so the descent terminates in a local
optimum of all of them. Distances must be symmetric (Euclidean, haversine).

The fleet state is a :class:`Fleet` of arrays that the compiled kernels update in place: robot ``k``'s tour
with its depots is ``seq[k, :n[k]]``. Every robot also keeps, for every location it may still visit, the
cheapest insertion edge and its cost; an insertion updates that table in O(1) per location (two new edges),
a removal or reordering recomputes it when it is next needed.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
from numba import njit

from ..scenario import Scenario
from ._compiled import EPS, JIT, Problem, pairwise_sum, path_length, problem
from .greedy import greedy_arrays

#: The descent draws no random numbers; its kernels take a generator so they compile once for both uses.
NO_RNG = np.random.default_rng(0)


class Fleet(NamedTuple):
    seq: np.ndarray        # (m, L + 2) int64: tour k with its depots is seq[k, :n[k]]
    n: np.ndarray          # (m,) int64
    length: np.ndarray     # (m,) float64, summed afresh whenever a tour changes
    on: np.ndarray         # (m, L) bool: robot k visits location v
    psi: np.ndarray        # (n_regions,) int64 visit counts of the whole fleet
    ins_valid: np.ndarray  # (m,) bool: the insertion table of robot k is up to date
    ins_pos: np.ndarray    # (m, L) int64: cheapest insertion edge of location v into tour k
    ins_cost: np.ndarray   # (m, L) float64: its extra length
    where: np.ndarray      # (m, L + 2) int64: position of node v in tour k (depots included), -1 if absent
    opt_seq: np.ndarray    # (m, L + 2) int64: tour k as the last shorten() left it (a 2-opt/or-opt optimum)
    opt_n: np.ndarray      # (m,) int64: its node count (0: none yet)
    tmp: np.ndarray        # (L + 2,) int64 scratch for building tours
    near: np.ndarray       # (L + 2,) int64 scratch for neighbour queries
    near2: np.ndarray      # (L + 2,) int64 scratch for neighbour queries inside another's loop
    buf: np.ndarray        # (max(L + 2, n_regions),) float64 scratch for sums


def new_fleet(prob: Problem, tours: np.ndarray, counts: np.ndarray) -> Fleet:
    """A fleet state holding robot ``k``'s tour ``tours[k, :counts[k]]`` (location indices)."""
    m, L = prob.access.shape
    R = prob.gain.shape[0]
    f = Fleet(
        seq=np.zeros((m, L + 2), dtype=np.int64), n=np.full(m, 2, dtype=np.int64), length=np.zeros(m),
        on=np.zeros((m, L), dtype=np.bool_), psi=np.zeros(R, dtype=np.int64),
        ins_valid=np.zeros(m, dtype=np.bool_), ins_pos=np.zeros((m, L), dtype=np.int64),
        ins_cost=np.zeros((m, L)), where=np.full((m, L + 2), -1, dtype=np.int64),
        opt_seq=np.zeros((m, L + 2), dtype=np.int64), opt_n=np.zeros(m, dtype=np.int64),
        tmp=np.zeros(L + 2, dtype=np.int64), near=np.zeros(L + 2, dtype=np.int64),
        near2=np.zeros(L + 2, dtype=np.int64), buf=np.zeros(max(L + 2, R)),
    )
    load(prob, f, np.ascontiguousarray(tours, dtype=np.int64), np.ascontiguousarray(counts, dtype=np.int64))
    return f


def tours_of(f: Fleet) -> list[np.ndarray]:
    """The fleet's tours as location arrays (copies)."""
    return [f.seq[k, 1 : f.n[k] - 1].copy() for k in range(len(f.n))]


def pack(tours: Sequence[Sequence[int]], L: int) -> tuple[np.ndarray, np.ndarray]:
    """Tours as the ``(tours, counts)`` arrays the kernels take."""
    arr = np.zeros((len(tours), L + 2), dtype=np.int64)
    counts = np.zeros(len(tours), dtype=np.int64)
    for k, t in enumerate(tours):
        arr[k, : len(t)] = t
        counts[k] = len(t)
    return arr, counts


# -- bookkeeping ------------------------------------------------------------------------------------------------
@njit(**JIT)
def set_tour(p: Problem, f: Fleet, k: int, tour: np.ndarray, cnt: int) -> None:
    """Robot ``k`` takes the locations ``tour[:cnt]`` (which must not be ``f.seq[k]`` itself)."""
    seq, where = f.seq[k], f.where[k]
    for i in range(1, f.n[k] - 1):
        v = seq[i]
        f.psi[p.region[v]] -= 1
        f.on[k, v] = False
        where[v] = -1
    seq[0] = p.s
    where[p.s] = 0
    for i in range(cnt):
        v = tour[i]
        seq[i + 1] = v
        where[v] = i + 1
        f.psi[p.region[v]] += 1
        f.on[k, v] = True
    seq[cnt + 1] = p.t
    where[p.t] = cnt + 1
    f.n[k] = cnt + 2
    # Summed afresh (not from move deltas) so the stored length is exactly what is reported.
    f.length[k] = path_length(p.d, seq, cnt + 2, f.buf)
    f.ins_valid[k] = False


@njit(**JIT)
def load(p: Problem, f: Fleet, tours: np.ndarray, counts: np.ndarray) -> None:
    """Every robot ``k`` takes ``tours[k, :counts[k]]``."""
    for k in range(f.n.size):
        set_tour(p, f, k, tours[k], counts[k])


@njit(**JIT)
def remove_at(p: Problem, f: Fleet, k: int, i: int) -> None:
    """Remove the ``i``-th visited location (0-based) from tour ``k``."""
    cnt = 0
    for j in range(1, f.n[k] - 1):
        if j - 1 != i:
            f.tmp[cnt] = f.seq[k, j]
            cnt += 1
    set_tour(p, f, k, f.tmp, cnt)


@njit(**JIT)
def value(p: Problem, f: Fleet) -> float:
    """The fleet's reward ``R(T, w)``: the sum over regions of the reward of their visit counts."""
    R = f.psi.size
    for i in range(R):
        f.buf[i] = p.cum[i, f.psi[i]]
    return pairwise_sum(f.buf, 0, R)


@njit(**JIT)
def cheapest_edge(d: np.ndarray, seq: np.ndarray, n: int, c: int) -> tuple[int, float]:
    """The edge of ``seq[:n]`` where inserting ``c`` adds the least length (lowest index on ties)."""
    best, at = np.inf, 0
    for e in range(n - 1):
        a, b = seq[e], seq[e + 1]
        x = (d[a, c] + d[c, b]) - d[a, b]
        if x < best:
            best, at = x, e
    return at, best


@njit(**JIT)
def ensure_insertions(p: Problem, f: Fleet, k: int) -> None:
    """Bring robot ``k``'s insertion table up to date."""
    if f.ins_valid[k]:
        return
    seq, n = f.seq[k], f.n[k]
    for v in range(f.on.shape[1]):
        if p.access[k, v] and not f.on[k, v]:
            f.ins_pos[k, v], f.ins_cost[k, v] = cheapest_edge(p.d, seq, n, v)
    f.ins_valid[k] = True


@njit(**JIT)
def insert_vertex(p: Problem, f: Fleet, k: int, e: int, v: int) -> None:
    """Insert location ``v`` into edge ``e`` of tour ``k`` (between ``seq[e]`` and ``seq[e + 1]``).

    A valid insertion table stays valid: only edge ``e`` changed, into ``(a, v)`` at ``e`` and ``(v, b)`` at
    ``e + 1``, and the later edges moved up by one, so each location compares its old cheapest edge with
    the two new ones, unless its cheapest edge was ``e`` itself.
    """
    d, seq = p.d, f.seq[k]
    n = f.n[k]
    a, b = seq[e], seq[e + 1]
    where = f.where[k]
    for i in range(n, e + 1, -1):
        seq[i] = seq[i - 1]
        where[seq[i]] = i
    seq[e + 1] = v
    where[v] = e + 1
    n += 1
    f.n[k] = n
    f.psi[p.region[v]] += 1
    f.on[k, v] = True
    f.length[k] = path_length(d, seq, n, f.buf)
    if not f.ins_valid[k]:
        return
    for c in range(f.on.shape[1]):
        if not p.access[k, c] or f.on[k, c]:
            continue
        q = f.ins_pos[k, c]
        if q == e:
            f.ins_pos[k, c], f.ins_cost[k, c] = cheapest_edge(d, seq, n, c)
            continue
        cq = f.ins_cost[k, c]
        if q > e:
            q += 1
        c1 = (d[a, c] + d[c, v]) - d[a, v]
        if c1 < cq or (c1 == cq and e < q):
            cq, q = c1, e
        c2 = (d[v, c] + d[c, b]) - d[v, b]
        if c2 < cq or (c2 == cq and e + 1 < q):
            cq, q = c2, e + 1
        f.ins_pos[k, c], f.ins_cost[k, c] = q, cq


# -- moves that raise the reward ----------------------------------------------------------------------------------
@njit(**JIT)
def insert(p: Problem, f: Fleet, dirty: np.ndarray, rng: np.random.Generator, noise: float) -> bool:
    """Cheapest insertions, best reward / extra length ratio over the whole fleet first, while any fits.

    With ``noise > 0`` every ratio is multiplied by a uniform draw in ``[1 - noise, 1 + noise]`` (the
    diversification of the iterated local search; the descent itself inserts without noise).
    """
    m, L = p.access.shape
    changed = False
    for k in range(m):
        ensure_insertions(p, f, k)
    while True:
        any_ok = False
        best, bk, bv = -np.inf, -1, -1
        for k in range(m):
            slack = p.limit[k] - f.length[k]
            for v in range(L):
                if p.access[k, v] and not f.on[k, v]:
                    r = p.region[v]
                    g = p.gain[r, f.psi[r]]
                    c = f.ins_cost[k, v]
                    if g > 0 and c <= slack:
                        any_ok = True
                        if noise <= 0:
                            ratio = g / max(c, 1e-12)
                            if ratio > best:
                                best, bk, bv = ratio, k, v
        if not any_ok:
            return changed
        if noise > 0:
            # One draw per candidate, in the order of the candidates, whether it fits or not.
            for k in range(m):
                slack = p.limit[k] - f.length[k]
                for v in range(L):
                    if p.access[k, v] and not f.on[k, v]:
                        r = p.region[v]
                        g = p.gain[r, f.psi[r]]
                        c = f.ins_cost[k, v]
                        ratio = g / max(c, 1e-12)
                        ratio = ratio * rng.uniform(1.0 - noise, 1.0 + noise)
                        if g > 0 and c <= slack and ratio > best:
                            best, bk, bv = ratio, k, v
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
def _swap_fits(p: Problem, f: Fleet, k: int, seq: np.ndarray, n: int, pi: int, c: int, base: float,
               top_v: np.ndarray, top_e: np.ndarray, known: np.ndarray) -> bool:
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


# -- moves that keep the reward and shorten the fleet ---------------------------------------------------------------
#: Relative slack on the radius of a neighbour query, so float round-off never hides an improving move.
_RADIUS_RTOL = 1e-9


@njit(**JIT)
def near_in_tour(p: Problem, f: Fleet, k: int, x: int, r: float, out: np.ndarray) -> int:
    """The nodes of tour ``k`` (depots included) within distance ``r`` of node ``x``, ``x`` excluded, written
    to ``out``; returns their count. Uses ``x``'s neighbour list, or the tour itself when the list ends
    before the radius does."""
    d, nbr, where = p.d, p.nbr, f.where[k]
    r = r * (1 + _RADIUS_RTOL) + 1e-12
    cnt = 0
    K = nbr.shape[1]
    for j in range(K):
        y = nbr[x, j]
        if d[x, y] > r:
            return cnt
        if where[y] >= 0:
            out[cnt] = y
            cnt += 1
    if K == d.shape[0] - 1:
        return cnt
    cnt = 0
    seq = f.seq[k]
    for i in range(f.n[k]):
        y = seq[i]
        if y != x and d[x, y] <= r:
            out[cnt] = y
            cnt += 1
    return cnt


@njit(**JIT)
def _two_opt(d: np.ndarray, seq: np.ndarray, n: int, e: np.ndarray, i: int, j: int,
             best: float, bi: int, bj: int) -> tuple[float, int, int]:
    """The better of the best 2-opt move so far and move ``(i, j)`` (edges ``i < j - 1``): lower delta, then
    lower ``(i, j)``. The move replaces edges (a_i, b_i), (a_j, b_j) by (a_i, a_j), (b_i, b_j)."""
    if i < 0 or j > n - 2 or j < i + 2:
        return best, bi, bj
    x = ((d[seq[i], seq[j]] + d[seq[i + 1], seq[j + 1]]) - e[i]) - e[j]
    if x < best or (x == best and (i < bi or (i == bi and j < bj))):
        return x, i, j
    return best, bi, bj


@njit(**JIT)
def _or_opt(d: np.ndarray, seq: np.ndarray, n: int, e: np.ndarray, q: int, L: int, P: int,
            best: float, bq: int, bL: int, bP: int, brev: bool) -> tuple[float, int, int, int, bool]:
    """The better of the best or-opt move so far and moving ``seq[P .. P+L-1]`` into edge ``q`` (either
    orientation): lower delta, then lower ``(q, L, P)``."""
    if P < 1 or P + L > n - 1 or q < 0 or q > n - 2 or not (q < P - 1 or q > P + L - 1):
        return best, bq, bL, bP, brev
    first, last, a, b = seq[P], seq[P + L - 1], seq[q], seq[q + 1]
    prev, nxt = seq[P - 1], seq[P + L]
    rem = (d[prev, first] + d[last, nxt]) - d[prev, nxt]
    fwd = (d[a, first] + d[last, b]) - e[q]
    rev = (d[a, last] + d[first, b]) - e[q]
    x = min(fwd, rev) - rem
    if x < best or (x == best and (q < bq or (q == bq and (L < bL or (L == bL and P < bP))))):
        return x, q, L, P, rev < fwd
    return best, bq, bL, bP, brev


@njit(**JIT)
def _apply(p: Problem, f: Fleet, k: int, two: bool, i: int, j: int, q: int, L: int, P: int, rev: bool,
           full: np.ndarray) -> None:
    """Apply a 2-opt move ``(i, j)`` (``two``) or an or-opt move ``(q, L, P, rev)`` to tour ``k``."""
    seq, n, tmp = f.seq[k], f.n[k], f.tmp
    if two:
        for x in range(1, n - 1):
            tmp[x - 1] = seq[i + 1 + j - x] if i + 1 <= x <= j else seq[x]
    else:
        # The sequence without the segment, with the segment put back at index `at` of it.
        at = q + 1 if q < P else q + 1 - L
        cnt, ri = 0, 0
        for x in range(n):
            if P <= x < P + L:
                continue
            if ri == at:
                for y in range(L):
                    full[cnt] = seq[P + L - 1 - y] if rev else seq[P + y]
                    cnt += 1
            full[cnt] = seq[x]
            cnt += 1
            ri += 1
        for x in range(1, n - 1):
            tmp[x - 1] = full[x]
    set_tour(p, f, k, tmp, n - 2)


@njit(**JIT)
def _edges(d: np.ndarray, seq: np.ndarray, n: int, e: np.ndarray) -> None:
    for x in range(n - 1):
        e[x] = d[seq[x], seq[x + 1]]


@njit(**JIT)
def _scan_all(p: Problem, f: Fleet, k: int, e: np.ndarray, full: np.ndarray) -> bool:
    """One exhaustive pass: the best 2-opt or or-opt move over all pairs of tour ``k``; applied if it
    shortens the tour by more than the tolerance. True if a move was applied."""
    d, seq, n = p.d, f.seq[k], f.n[k]
    _edges(d, seq, n, e)
    best2, bi, bj = 0.0, 0, 0
    for i in range(n - 1):
        ai, bi_ = seq[i], seq[i + 1]
        for j in range(i + 2, n - 1):
            x = ((d[ai, seq[j]] + d[bi_, seq[j + 1]]) - e[i]) - e[j]
            if x < best2:
                best2, bi, bj = x, i, j
    best_or, oq, oL, oP, orev = 0.0, 0, 0, 0, False
    for q in range(n - 1):
        a, b, eq = seq[q], seq[q + 1], e[q]
        for L in range(1, 4):
            for P in range(1, n - L):
                if not (q < P - 1 or q > P + L - 1):
                    continue
                first, last, prev, nxt = seq[P], seq[P + L - 1], seq[P - 1], seq[P + L]
                rem = (d[prev, first] + d[last, nxt]) - d[prev, nxt]
                fwd = (d[a, first] + d[last, b]) - eq
                rev = (d[a, last] + d[first, b]) - eq
                x = min(fwd, rev) - rem
                if x < best_or:
                    best_or, oq, oL, oP, orev = x, q, L, P, rev < fwd
    if min(best2, best_or) >= -EPS * max(1.0, f.length[k]):
        return False
    _apply(p, f, k, best2 <= best_or, bi, bj, oq, oL, oP, orev, full)
    return True


@njit(**JIT)
def _near_moves(p: Problem, f: Fleet, k: int, x: int, e: np.ndarray) -> tuple[float, bool, int, int, int, int, int, bool]:
    """The best 2-opt or or-opt move of tour ``k`` that makes node ``x`` adjacent to a near node ``y``.

    By the gain criterion of Lin & Kernighan (1973), every improving move has an end ``x`` of a new edge
    (x, y) that is shorter than a removed edge at ``x``, so ``y`` lies within ``x``'s longer tour edge:
    only neighbours that close are tried. For or-opt the new edge may also be the one that closes the gap
    the segment leaves; then the next step of the criterion bounds the target edge. Returns (delta, is 2-opt, i, j, q, L, P, reversed).
    """
    d, seq, n, where, near = p.d, f.seq[k], f.n[k], f.where[k], f.near
    px = where[x]
    radius = 0.0
    if px > 0:
        radius = max(radius, e[px - 1])
    if px < n - 1:
        radius = max(radius, e[px])
    cnt = near_in_tour(p, f, k, x, radius, near)
    best2, bi, bj = 0.0, 0, 0
    best_or, oq, oL, oP, orev = 0.0, 0, 0, 0, False
    for c in range(cnt):
        py = where[near[c]]
        lo, hi = min(px, py), max(px, py)
        best2, bi, bj = _two_opt(d, seq, n, e, lo, hi, best2, bi, bj)          # x, y as a_i, a_j
        best2, bi, bj = _two_opt(d, seq, n, e, lo - 1, hi - 1, best2, bi, bj)  # x, y as b_i, b_j
        for L in range(1, 4):
            for u, v in ((px, py), (py, px)):  # u on the edge, v an end of the moved segment
                for q in (u, u - 1):
                    for P in (v, v - L + 1):
                        best_or, oq, oL, oP, orev = _or_opt(d, seq, n, e, q, L, P, best_or, oq, oL, oP, orev)
        if 2 <= hi - lo <= 4:
            # x, y close the gap the segment between them leaves. Then the gain criterion's next step puts an
            # end of the target edge within the segment's saving `rem` of the segment's far end.
            L, P = hi - lo - 1, lo + 1
            rem = (d[seq[P - 1], seq[P]] + d[seq[P + L - 1], seq[P + L]]) - d[seq[P - 1], seq[P + L]]
            for end in (seq[P], seq[P + L - 1]):
                cnt2 = near_in_tour(p, f, k, end, rem, f.near2)
                for c2 in range(cnt2):
                    at = where[f.near2[c2]]
                    for q in (at, at - 1):
                        best_or, oq, oL, oP, orev = _or_opt(d, seq, n, e, q, L, P, best_or, oq, oL, oP, orev)
    if best2 <= best_or:
        return best2, True, bi, bj, 0, 0, 0, False
    return best_or, False, 0, 0, oq, oL, oP, orev


@njit(**JIT)
def shorten(p: Problem, f: Fleet, k: int) -> bool:
    """2-opt (Croes 1958) and or-opt (Or 1976; segments of 1-3, both orientations) on tour ``k`` to a local
    optimum of both.

    A neighbour-list descent with don't-look bits (Bentley 1992) does most of the work: every node whose
    tour neighbours changed since the tour was last a local optimum tries the moves that join it to a near
    node (:func:`_near_moves`) and takes the best that shortens the tour; the nodes a move gives new tour
    neighbours are tried again. Exhaustive passes over all pairs then take any improving move left, so the
    result is a local optimum of the full neighbourhoods; a tour unchanged since its last optimum costs
    one comparison.
    """
    d = p.d
    changed = False
    seq = f.seq[k]
    size = seq.size
    e = np.empty(size)
    full = np.empty(size, dtype=np.int64)
    ends = np.empty(6, dtype=np.int64)
    queue = np.empty(size + 8, dtype=np.int64)
    queued = np.zeros(d.shape[0], dtype=np.bool_)
    n = f.n[k]
    if n < 4:
        return False
    # Queue the nodes whose predecessor or successor differs from the tour's last local optimum.
    old, on_ = f.opt_seq[k], f.opt_n[k]
    prev_old = np.full(d.shape[0], -1, dtype=np.int64)
    next_old = np.full(d.shape[0], -1, dtype=np.int64)
    for i in range(on_):
        if i > 0:
            prev_old[old[i]] = old[i - 1]
        if i < on_ - 1:
            next_old[old[i]] = old[i + 1]
    head, tail = 0, 0
    for i in range(n):
        x = seq[i]
        pv = seq[i - 1] if i > 0 else -1
        nx = seq[i + 1] if i < n - 1 else -1
        same = (prev_old[x] == pv and next_old[x] == nx) or (prev_old[x] == nx and next_old[x] == pv)
        if not same:
            queue[tail] = x
            queued[x] = True
            tail += 1
    if tail == 0 and on_ == n:
        return False  # the same tour as its last local optimum (up to orientation)
    while True:
        n = f.n[k]
        _edges(d, seq, n, e)
        while head != tail:
            x = queue[head]
            head = (head + 1) % queue.size
            queued[x] = False
            delta, two, i, j, q, L, P, rev = _near_moves(p, f, k, x, e)
            if delta >= -EPS * max(1.0, f.length[k]):
                continue
            # The nodes whose tour neighbours change: the ends of every removed edge.
            if two:
                ends[0], ends[1], ends[2], ends[3] = seq[i], seq[i + 1], seq[j], seq[j + 1]
                m_ = 4
            else:
                ends[0], ends[1], ends[2], ends[3] = seq[P - 1], seq[P], seq[P + L - 1], seq[P + L]
                ends[4], ends[5] = seq[q], seq[q + 1]
                m_ = 6
            _apply(p, f, k, two, i, j, q, L, P, rev, full)
            changed = True
            n = f.n[k]
            _edges(d, seq, n, e)
            for c in range(m_):
                y = ends[c]
                if not queued[y]:
                    queued[y] = True
                    queue[tail] = y
                    tail = (tail + 1) % queue.size
        if not _scan_all(p, f, k, e, full):
            break
        changed = True
        # queue the nodes around the move the scan made: their neighbourhoods changed
        head, tail = 0, 0
        n = f.n[k]
        for i in range(n):
            x = seq[i]
            queue[tail] = x
            queued[x] = True
            tail += 1
    n = f.n[k]
    f.opt_seq[k, :n] = seq[:n]
    f.opt_n[k] = n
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
            movable = False
            for pi in range(1, nk - 1):
                u = sk[pi]
                if p.access[l, u] and not f.on[l, u]:
                    movable = True
                    break
            if movable:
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
                any_ok = False
                for pi in range(1, nk - 1):
                    u = sk[pi]
                    if p.access[l, u] and not f.on[l, u]:
                        for qi in range(1, nl - 1):
                            v = sl[qi]
                            if p.access[k, v] and not f.on[k, v]:
                                any_ok = True
                                break
                    if any_ok:
                        break
                if not any_ok:
                    continue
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


def local(scenario: Scenario, w: np.ndarray, *, seed: int = 0, **_: object) -> list[np.ndarray]:
    """The ``local`` solver (fast mode): the paper's greedy, then one descent to a local optimum.

    Deterministic (``seed`` unused).
    """
    prob = problem(scenario, w)
    f = new_fleet(prob, *greedy_arrays(scenario, prob.gain))
    descend(prob, f, NO_RNG)
    return tours_of(f)
