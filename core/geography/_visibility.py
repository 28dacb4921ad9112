"""Compiled kernels of the water routes: which straight segments cross the land's edges.

The land is a set of polygons in a plane (:mod:`core.geography.gnomonic`); each edge carries the index of its
polygon (its "chunk"), so that a test can leave out polygons (:mod:`core.geography.water` says why). Its edges are
binned in a uniform grid, and a segment is tested against
the edges of the cells it passes through (Amanatides & Woo, "A Fast Voxel Traversal Algorithm for Ray
Tracing", Eurographics 1987), each edge only if its chunk is in the mask the caller passes. A crossing is a
proper one (the two segments' endpoints strictly on opposite sides of each other): every point the kernels
test lies off the land's boundary, so touching does not arise.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._jit import JIT

#: What :meth:`Grid.args` gives a kernel: edges, their chunks, the cell lists, the origin, cell size and shape.
GridArgs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, float, int, int]


class Grid:
    """The land's edges binned in square cells: the arrays the kernels take."""

    def __init__(self, ex: np.ndarray, ey: np.ndarray, chunk: np.ndarray, cell: float) -> None:
        # ex, ey: (E, 2) x and y of each edge's two ends; chunk: (E,) the chunk of each edge.
        self.ex, self.ey, self.chunk = ex, ey, chunk
        lo = np.array([ex.min(), ey.min()]) - cell if len(ex) else np.zeros(2)
        hi = np.array([ex.max(), ey.max()]) + cell if len(ex) else np.ones(2)
        self.origin = lo
        self.cell = float(cell)
        self.shape = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        self.start, self.items = _bin(ex, ey, lo[0], lo[1], self.cell, int(self.shape[0]), int(self.shape[1]))

    def args(self) -> GridArgs:
        return (
            self.ex,
            self.ey,
            self.chunk,
            self.start,
            self.items,
            float(self.origin[0]),
            float(self.origin[1]),
            self.cell,
            int(self.shape[0]),
            int(self.shape[1]),
        )


@njit(**JIT)
def _bin(ex, ey, ox, oy, cell, nx, ny):
    """CSR lists of the edges whose bounding box meets each cell (cell index ``ix * ny + iy``)."""
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for e in range(ex.shape[0]):
        x0 = int((min(ex[e, 0], ex[e, 1]) - ox) / cell)
        x1 = int((max(ex[e, 0], ex[e, 1]) - ox) / cell)
        y0 = int((min(ey[e, 0], ey[e, 1]) - oy) / cell)
        y1 = int((max(ey[e, 0], ey[e, 1]) - oy) / cell)
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                counts[ix * ny + iy + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    items = np.empty(start[-1], dtype=np.int64)
    for e in range(ex.shape[0]):
        x0 = int((min(ex[e, 0], ex[e, 1]) - ox) / cell)
        x1 = int((max(ex[e, 0], ex[e, 1]) - ox) / cell)
        y0 = int((min(ey[e, 0], ey[e, 1]) - oy) / cell)
        y1 = int((max(ey[e, 0], ey[e, 1]) - oy) / cell)
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                c = ix * ny + iy
                items[fill[c]] = e
                fill[c] += 1
    return start, items


@njit(**JIT)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(**JIT)
def _proper(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether segments ab and cd cross at a point inside both."""
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    if (o1 > 0 and o2 > 0) or (o1 < 0 and o2 < 0) or o1 == 0 or o2 == 0:
        return False
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    return (o3 > 0 and o4 < 0) or (o3 < 0 and o4 > 0)


@njit(**JIT)
def _walk(ax, ay, bx, by, ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, hits, stop):
    """Test segment ab against the masked edges of every cell it passes through. Marks ``hits[chunk]`` for each
    crossing (``hits`` may be empty); returns whether any was found, at the first one when ``stop``."""
    fx, fy = (ax - ox) / cell, (ay - oy) / cell
    gx, gy = (bx - ox) / cell, (by - oy) / cell
    ix, iy = int(fx), int(fy)
    jx, jy = int(gx), int(gy)
    dx, dy = gx - fx, gy - fy
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    inf = np.inf
    tdx = abs(1.0 / dx) if dx != 0 else inf
    tdy = abs(1.0 / dy) if dy != 0 else inf
    tx = ((ix + 1 - fx) if dx > 0 else (fx - ix)) * tdx if dx != 0 else inf
    ty = ((iy + 1 - fy) if dy > 0 else (fy - iy)) * tdy if dy != 0 else inf
    found = False
    steps = abs(jx - ix) + abs(jy - iy) + 1
    for _ in range(steps):
        if 0 <= ix < nx and 0 <= iy < ny:
            c = ix * ny + iy
            for p in range(start[c], start[c + 1]):
                e = items[p]
                k = chunk[e]
                if not mask[k]:
                    continue
                if _proper(ax, ay, bx, by, ex[e, 0], ey[e, 0], ex[e, 1], ey[e, 1]):
                    found = True
                    if stop:
                        return True
                    if hits.shape[0] > 0:
                        hits[k] = True
        if ix == jx and iy == jy:
            break
        if tx < ty:
            tx += tdx
            ix += sx
        else:
            ty += tdy
            iy += sy
    return found


@njit(**JIT)
def blocked_pairs(x, y, ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, rows):
    """For each ``i = rows[r]``, whether the segment to each point ``j > i`` crosses a masked edge (``out[r, j]``),
    and the chunks that block any of them."""
    n = x.shape[0]
    out = np.zeros((rows.shape[0], n), dtype=np.bool_)
    hits = np.zeros(mask.shape[0], dtype=np.bool_)
    for r in range(rows.shape[0]):
        i = rows[r]
        for j in range(i + 1, n):
            if _walk(x[i], y[i], x[j], y[j], ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, hits, False):
                out[r, j] = True
    return out, hits


@njit(**JIT)
def visible(x, y, prev, nxt, ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, rows, j0, cap):
    """Visibility among points: for each ``i = rows[r]``, the ``j > i`` with ``j >= j0`` such that the segment
    between them is tangent at both ends and crosses no masked edge. A line is tangent at a corner when it
    leaves both of the corner's ring neighbours (``prev``, ``nxt``) on one side: only such a line can be part of
    a shortest path that bends there. A node, its own neighbours, is tangent every way. Returns ``(count,
    found)``: row ``r`` found ``count[r]`` of them, the first ``cap`` in ``found[r]`` (ask again for a row over).
    """
    n = x.shape[0]
    # Each point's ring neighbours relative to it: the tangent tests below are then a few products a pair, with
    # no branch, so that the loop over j runs on vector instructions.
    px, py = prev[:, 0] - x, prev[:, 1] - y
    qx, qy = nxt[:, 0] - x, nxt[:, 1] - y
    found = np.empty((rows.shape[0], cap), dtype=np.int64)
    count = np.zeros(rows.shape[0], dtype=np.int64)
    none = np.zeros(0, dtype=np.bool_)
    ok = np.empty(n, dtype=np.bool_)
    for r in range(rows.shape[0]):
        i = rows[r]
        lo = max(i + 1, j0)
        for j in range(lo, n):
            dx, dy = x[j] - x[i], y[j] - y[i]
            at_i = (dx * py[i] - dy * px[i]) * (dx * qy[i] - dy * qx[i])
            at_j = (dx * py[j] - dy * px[j]) * (dx * qy[j] - dy * qx[j])
            ok[j] = (at_i >= 0.0) & (at_j >= 0.0)
        k = 0
        for j in range(lo, n):
            if ok[j] and not _walk(
                x[i], y[i], x[j], y[j], ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, none, True
            ):
                if k < cap:
                    found[r, k] = j
                k += 1
        count[r] = k
    return count, found


@njit(**JIT)
def clear(ax, ay, bx, by, ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask):
    """For each segment ``(a[s], b[s])`` whether it crosses no masked edge."""
    m = ax.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    none = np.zeros(0, dtype=np.bool_)
    for s in range(m):
        hit = _walk(ax[s], ay[s], bx[s], by[s], ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, none, True)
        out[s] = not hit
    return out


@njit(**JIT)
def crossings(ax, ay, bx, by, ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask):
    """For each segment ``(a[s], b[s])`` whether it crosses a masked edge, and every chunk any of them crosses."""
    m = ax.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    hits = np.zeros(mask.shape[0], dtype=np.bool_)
    for s in range(m):
        out[s] = _walk(ax[s], ay[s], bx[s], by[s], ex, ey, chunk, start, items, ox, oy, cell, nx, ny, mask, hits, False)
    return out, hits


@njit(**JIT)
def trace(pred, row, pi, pj):
    """The graph vertices strictly between ``pi[p]`` and ``pj[p]`` on each pair's shortest path, in order from
    ``pi[p]``, as CSR (``offsets``, ``items``); ``pred`` holds the predecessors of the sources, ``row[i]`` the row
    of source ``i``. An unreachable pair has no path (its offsets are equal)."""
    n = pi.shape[0]
    counts = np.zeros(n + 1, dtype=np.int64)
    for p in range(n):
        r = row[pi[p]]
        v = pred[r, pj[p]]
        k = 0
        while v >= 0 and v != pi[p]:
            k += 1
            v = pred[r, v]
        counts[p + 1] = k
    offsets = np.cumsum(counts)
    items = np.empty(offsets[-1], dtype=np.int64)
    for p in range(n):
        r = row[pi[p]]
        v = pred[r, pj[p]]
        k = offsets[p + 1] - 1
        while v >= 0 and v != pi[p]:
            items[k] = v
            k -= 1
            v = pred[r, v]
    return offsets, items


@njit(**JIT)
def legs(pi, pj, offsets, items):
    """The legs ``(from, to)`` of every pair's path: ``pi[p]``, the vertices between, ``pj[p]``."""
    n = pi.shape[0]
    total = items.shape[0] + n
    a = np.empty(total, dtype=np.int64)
    b = np.empty(total, dtype=np.int64)
    s = 0
    for p in range(n):
        here = pi[p]
        for q in range(offsets[p], offsets[p + 1]):
            a[s] = here
            b[s] = items[q]
            here = items[q]
            s += 1
        a[s] = here
        b[s] = pj[p]
        s += 1
    return a, b


@njit(**JIT)
def _cross(o, a, b, x, y):
    return (x[a] - x[o]) * (y[b] - y[o]) - (y[a] - y[o]) * (x[b] - x[o])


@njit(**JIT)
def pockets(x, y, window, step, closed):
    """Bays of a ring: for windows of ``window`` consecutive vertices (every ``step``; the whole ring when
    ``closed``), each edge of the window's convex hull whose two ends have others between them on the ring.
    Returns ``(first, last)`` ring indices (``last`` may pass ``n``: indices run mod ``n``).

    Every vertex of the window lies on one side of a hull edge, so the chain between its ends and the chord
    that joins them bound a simple pocket (of a closed ring, the arc between them with no other hull vertex).
    An open chain's hull need not meet its vertices in the chain's order, so the edges are taken from the hull
    itself; the caller keeps the pockets that are bays."""
    n = x.shape[0]
    starts = np.arange(0, n, step) if not closed else np.zeros(1, dtype=np.int64)
    m = n if closed else min(window, n)
    first = np.empty(2 * starts.shape[0] * m + 1, dtype=np.int64)
    last = np.empty_like(first)
    f = 0
    idx = np.empty(m, dtype=np.int64)
    hull = np.empty(2 * m + 1, dtype=np.int64)
    for s in starts:
        for k in range(m):
            idx[k] = (s + k) % n
        # Andrew's monotone chain on the window's points, keeping positions in the window.
        order = np.argsort(x[idx] + 1e-12 * y[idx])
        h = 0
        for t in range(m):
            p = order[t]
            while h >= 2 and _cross(idx[hull[h - 2]], idx[hull[h - 1]], idx[p], x, y) <= 0:
                h -= 1
            hull[h] = p
            h += 1
        lower = h + 1
        for t in range(m - 2, -1, -1):
            p = order[t]
            while h >= lower and _cross(idx[hull[h - 2]], idx[hull[h - 1]], idx[p], x, y) <= 0:
                h -= 1
            hull[h] = p
            h += 1
        # How many hull vertices lie at or before each window position, to ask whether an edge skips any.
        upto = np.zeros(m + 1, dtype=np.int64)
        for t in range(h - 1):
            upto[hull[t] + 1] = 1
        upto = np.cumsum(upto)
        total = upto[m]
        for t in range(h - 1):
            lo, hi = min(hull[t], hull[t + 1]), max(hull[t], hull[t + 1])
            if hi - lo < 2:
                continue
            between = upto[hi] - upto[lo + 1]
            if between == 0 or not closed:
                first[f] = s + lo
                last[f] = s + hi
                f += 1
            elif closed and total - between == 2 and lo + m - hi > 1:  # the edge spans the ring's start
                first[f] = s + hi
                last[f] = s + lo + m
                f += 1
        # Hull vertices next to each other along the chain bound a pocket too when the chord between them is
        # clear, whether or not it is a hull edge (the caller tests every pocket).
        prev = -1
        for k in range(m):
            if upto[k + 1] > upto[k]:
                if prev >= 0 and k - prev > 1:
                    first[f] = s + prev
                    last[f] = s + k
                    f += 1
                prev = k
    return first[:f], last[:f]


@njit(**JIT)
def _dijkstra(indptr, indices, weights, source, need, dist, pred, heap_d, heap_v):
    """One source's shortest paths (Dijkstra 1959, a binary heap with lazy deletion), stopping once every vertex
    ``v`` with ``need[v]`` is settled. The vertices below ``need``'s length are the nodes; the others, corners."""
    dist[:] = np.inf
    pred[:] = -1
    done = np.zeros(dist.shape[0], dtype=np.bool_)
    t = need.shape[0]
    dist[source] = 0.0
    heap_d[0], heap_v[0] = 0.0, source
    size = 1
    left = 0
    for v in range(t):
        if need[v]:
            left += 1
    while size > 0 and left > 0:
        d, u = heap_d[0], heap_v[0]
        size -= 1
        heap_d[0], heap_v[0] = heap_d[size], heap_v[size]
        i = 0
        while True:  # sift down
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and heap_d[c + 1] < heap_d[c]:
                c += 1
            if heap_d[c] >= heap_d[i]:
                break
            heap_d[i], heap_d[c] = heap_d[c], heap_d[i]
            heap_v[i], heap_v[c] = heap_v[c], heap_v[i]
            i = c
        if done[u]:
            continue
        done[u] = True
        if u < t:
            if need[u]:
                left -= 1
            if u != source:
                # A shortest path never turns at a node (it is no obstacle): nodes other than the source end
                # paths, they do not carry them on, and their many legs in sight are not followed.
                continue
        for p in range(indptr[u], indptr[u + 1]):
            v = indices[p]
            if v < t and not need[v]:
                continue  # a node no path is asked for ends nothing
            nd = d + weights[p]
            if nd < dist[v]:
                dist[v] = nd
                pred[v] = u
                if size == heap_d.shape[0]:
                    continue  # full: unreachable in practice, the heap holds every edge once at most
                heap_d[size], heap_v[size] = nd, v
                i = size
                size += 1
                while i > 0:  # sift up
                    q = (i - 1) // 2
                    if heap_d[q] <= heap_d[i]:
                        break
                    heap_d[i], heap_d[q] = heap_d[q], heap_d[i]
                    heap_v[i], heap_v[q] = heap_v[q], heap_v[i]
                    i = q


@njit(**JIT)
def shortest(indptr, indices, weights, sources, need):
    """Shortest paths from each source ``sources[k]`` until the vertices with ``need[k]`` are settled
    (:func:`_dijkstra`): distances to the vertices ``0 .. T - 1`` (``need`` is ``(S, T)``; infinite where not
    reached) and every vertex's predecessor ``(S, V)`` (-1 where none)."""
    s = sources.shape[0]
    targets = need.shape[1]
    v = indptr.shape[0] - 1
    dist = np.empty((s, targets))
    pred = np.empty((s, v), dtype=np.int32)
    for k in range(s):
        d = np.empty(v)
        p = np.empty(v, dtype=np.int64)
        heap_d = np.empty(indices.shape[0] + 1)
        heap_v = np.empty(indices.shape[0] + 1, dtype=np.int64)
        _dijkstra(indptr, indices, weights, sources[k], need[k], d, p, heap_d, heap_v)
        dist[k] = d[:targets]
        pred[k] = p
    return dist, pred
