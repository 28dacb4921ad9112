"""2-opt and or-opt within one tour (compiled): the moves that keep a tour's reward and shorten it.

2-opt (Croes 1958) replaces two edges by two others, reversing the path between them; or-opt (Or 1976)
moves a segment of 1-3 vertices, in either orientation, to another edge. :func:`shorten` takes improving
moves until neither neighbourhood has one, with neighbour lists and don't-look bits (Bentley 1992) for
speed and exhaustive passes over all pairs to confirm the local optimum.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._compiled import EPS, JIT, Problem
from .fleet import Fleet, set_tour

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
def _two_opt(
    d: np.ndarray, seq: np.ndarray, n: int, e: np.ndarray, i: int, j: int, best: float, bi: int, bj: int
) -> tuple[float, int, int]:
    """The better of the best 2-opt move so far and move ``(i, j)`` (edges ``i < j - 1``): lower delta, then
    lower ``(i, j)``. The move replaces edges (a_i, b_i), (a_j, b_j) by (a_i, a_j), (b_i, b_j)."""
    if i < 0 or j > n - 2 or j < i + 2:
        return best, bi, bj
    x = ((d[seq[i], seq[j]] + d[seq[i + 1], seq[j + 1]]) - e[i]) - e[j]
    if x < best or (x == best and (i < bi or (i == bi and j < bj))):
        return x, i, j
    return best, bi, bj


@njit(**JIT)
def _or_opt(
    d: np.ndarray,
    seq: np.ndarray,
    n: int,
    e: np.ndarray,
    q: int,
    L: int,
    P: int,
    best: float,
    bq: int,
    bL: int,
    bP: int,
    brev: bool,
) -> tuple[float, int, int, int, bool]:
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
def _apply(
    p: Problem, f: Fleet, k: int, two: bool, i: int, j: int, q: int, L: int, P: int, rev: bool, full: np.ndarray
) -> None:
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
def _near_moves(
    p: Problem, f: Fleet, k: int, x: int, e: np.ndarray
) -> tuple[float, bool, int, int, int, int, int, bool]:
    """The best 2-opt or or-opt move of tour ``k`` that makes node ``x`` adjacent to a near node ``y``.

    By the gain criterion of Lin & Kernighan (1973), every improving move has an end ``x`` of a new edge
    (x, y) that is shorter than a removed edge at ``x``, so ``y`` lies within ``x``'s longer tour edge:
    only neighbours that close are tried. For or-opt the new edge may also be the one that closes the gap
    the segment leaves; then the next step of the criterion bounds the target edge.
    Returns (delta, is 2-opt, i, j, q, L, P, reversed).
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
        best2, bi, bj = _two_opt(d, seq, n, e, lo, hi, best2, bi, bj)  # x, y as a_i, a_j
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
