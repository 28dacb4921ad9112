"""The compiled form of a GTOP instance, shared by the planning kernels.

Every kernel is compiled with numba (options and cache: :mod:`core._jit`). A problem is passed to the
kernels as a tuple of arrays, :class:`Problem`:

``d``        ``(N, N)`` distances over the scenario's nodes: locations ``0 .. L-1``, then the robots' distinct
             starts and ends (:mod:`core.scenario`; ``N = L + 2`` with a single depot)
``region``   ``(L,)`` region of each location
``gain``     ``(n, C)`` marginal gains: ``gain[i, c]`` is the reward of region ``i``'s ``(c + 1)``-th visit
``cum``      ``(n, C + 1)`` their running sums: ``cum[i, c]`` is the reward of ``c`` visits
``access``   ``(m, L)`` the locations each robot may visit, without those it cannot reach at all
``limit``    ``(m,)`` budgets with the round-off slack :data:`BUDGET_RTOL`
``nbr``      ``(N, K)`` for every node its ``K`` nearest other nodes, nearest first
``s, t``     ``(m,)`` the start and end node of each robot

The neighbour lists let a move search skip pairs of vertices too far apart to improve a tour: every
kernel that uses them proves the pairs it skips cannot be the best move, so it finds the same move as an
exhaustive scan, only sooner. The scenario-only part (distances, access, neighbour lists) is computed once
per scenario object and shared by every solve; only the gain table depends on the weights.

Sums over tours and regions use :func:`pairwise_sum`, the summation order of ``numpy.sum``, so a length or a
reward computed in a kernel is the same float as the one numpy reports for the same tour.
"""

from __future__ import annotations

import threading
import weakref
from typing import NamedTuple

import numpy as np
from numba import njit

from .._jit import JIT
from ..features import gain_table
from ..scenario import Scenario

#: Slack on budget comparisons, relative to the budget, so float round-off never rejects a tight tour.
BUDGET_RTOL = 1e-9

#: Improvements smaller than this (relative) are treated as ties, so float noise never makes a search cycle.
EPS = 1e-9


#: Length of every node's neighbour list; a search needing more neighbours scans the tour instead.
NEIGHBOURS = 32


class Problem(NamedTuple):
    d: np.ndarray
    region: np.ndarray
    gain: np.ndarray
    cum: np.ndarray
    access: np.ndarray
    limit: np.ndarray
    nbr: np.ndarray
    s: np.ndarray
    t: np.ndarray


class _Static(NamedTuple):
    d: np.ndarray
    region: np.ndarray
    access: np.ndarray
    limit: np.ndarray
    nbr: np.ndarray
    s: np.ndarray
    t: np.ndarray


_STATIC: weakref.WeakKeyDictionary[Scenario, _Static] = weakref.WeakKeyDictionary()
_STATIC_LOCK = threading.Lock()


def _budget_limit(scenario: Scenario) -> np.ndarray:
    """Each robot's budget with the round-off slack every feasibility test of the planner allows."""
    return scenario.budgets * (1 + BUDGET_RTOL) + 1e-12


def reachable(scenario: Scenario) -> np.ndarray:
    """``(m, L)``: the access sets less every location its robot cannot reach, ``start -> v -> end`` alone
    over the budget. By the triangle inequality no tour within the budget visits such a location, so every
    solver may leave it out; a fleet with none left plans only empty tours."""
    return scenario.access & (single_visit_lengths(scenario) <= _budget_limit(scenario)[:, None])


def single_visit_lengths(scenario: Scenario) -> np.ndarray:
    """``(m, L)``: the length of robot ``k``'s tour ``start_k -> v -> end_k`` visiting location ``v`` alone."""
    d = scenario.dist
    L = scenario.n_points
    return d[scenario.start_nodes, :L] + d[:L, scenario.end_nodes].T


def _static(scenario: Scenario) -> _Static:
    """The weight-independent arrays of ``scenario``, computed on first use and kept while it lives.

    A location that ``start -> v -> end`` alone does not fit can be in no tour (the distances are a metric):
    dropping it from a robot's access set is exact and makes every move cheaper under tight budgets.
    """
    with _STATIC_LOCK:
        hit = _STATIC.get(scenario)
    if hit is not None:
        return hit
    d = np.ascontiguousarray(scenario.dist, dtype=np.float64)
    limit = np.ascontiguousarray(_budget_limit(scenario))
    access = np.ascontiguousarray(reachable(scenario))
    region = np.ascontiguousarray(scenario.point_region, dtype=np.int64)
    s = np.ascontiguousarray(scenario.start_nodes, dtype=np.int64)
    t = np.ascontiguousarray(scenario.end_nodes, dtype=np.int64)
    hit = _Static(d, region, access, limit, neighbour_lists(d, NEIGHBOURS), s, t)
    with _STATIC_LOCK:
        _STATIC[scenario] = hit
    return hit


def neighbour_lists(d: np.ndarray, k: int) -> np.ndarray:
    """For every node the ``k`` (at most all other) nodes nearest to it, nearest first (ties: lower index)."""
    n = d.shape[0]
    k = min(k, n - 1)
    far = d + np.diag(np.full(n, np.inf))  # a node is not its own neighbour
    if k < n - 1:
        part = np.argpartition(far, k - 1, axis=1)[:, :k]
    else:
        part = np.broadcast_to(np.arange(n), (n, n)).copy()
    # sort the kept ones by (distance, index), so equal distances keep a fixed order
    keyd = np.take_along_axis(far, part, axis=1)
    order = np.lexsort((part, keyd), axis=1)
    out = np.take_along_axis(part, order, axis=1)[:, :k]
    return np.ascontiguousarray(out, dtype=np.int64)


def problem(scenario: Scenario, w: np.ndarray) -> Problem:
    """The kernels' view of ``scenario`` planned for weights ``w``."""
    st = _static(scenario)
    gain = np.ascontiguousarray(gain_table(scenario, w))
    cum = np.ascontiguousarray(np.hstack([np.zeros((gain.shape[0], 1)), np.cumsum(gain, axis=1)]))
    return Problem(st.d, st.region, gain, cum, st.access, st.limit, st.nbr, st.s, st.t)


@njit(**JIT)
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of at most 128 numbers: 8 interleaved accumulators, then the rest in order."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - (n % 8)
    while i < stop:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(**JIT)
def pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """``a[lo : lo + n].sum()`` in numpy's pairwise order: blocks of at most 128 summed by
    :func:`_block_sum`, longer runs split at half (rounded down to a multiple of 8) and the halves added.

    Written with an explicit stack: numba's on-disk cache does not hold recursive functions safely.
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    depth = 64
    s_lo = np.empty(depth, dtype=np.int64)
    s_n = np.empty(depth, dtype=np.int64)
    s_stage = np.zeros(depth, dtype=np.int64)
    s_left = np.zeros(depth)
    s_lo[0], s_n[0], s_stage[0] = lo, n, 0
    sp = 1
    out = 0.0
    while sp > 0:
        top = sp - 1
        m = s_n[top]
        if m <= 128 or s_stage[top] == 2:
            val = _block_sum(a, s_lo[top], m) if m <= 128 else s_left[top] + out
            sp -= 1
            if sp > 0 and s_stage[sp - 1] == 1:
                s_left[sp - 1] = val
            out = val
            continue
        half = m // 2
        half -= half % 8
        if s_stage[top] == 0:
            s_stage[top] = 1
            s_lo[sp], s_n[sp], s_stage[sp] = s_lo[top], half, 0
        else:  # the left half is done (its sum is in s_left[top]); now the right half
            s_stage[top] = 2
            s_lo[sp], s_n[sp], s_stage[sp] = s_lo[top] + half, m - half, 0
        sp += 1
    return out


@njit(**JIT)
def path_length(d: np.ndarray, seq: np.ndarray, n: int, buf: np.ndarray) -> float:
    """Length of the node sequence ``seq[:n]`` (``buf`` holds the edge lengths, at least ``n - 1`` long)."""
    for i in range(n - 1):
        buf[i] = d[seq[i], seq[i + 1]]
    return pairwise_sum(buf, 0, n - 1)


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
def edge_after_insertion(
    d: np.ndarray, seq: np.ndarray, n: int, c: int, q: int, cq: float, e: int, a: int, v: int, b: int
) -> tuple[int, float]:
    """``c``'s cheapest edge of ``seq[:n]`` after ``v`` went into edge ``e`` = (a, b), from its cheapest edge
    ``q`` (extra length ``cq``) before: only edge ``e`` changed, into (a, v) at ``e`` and (v, b) at ``e + 1``,
    and the later edges moved up by one, so the old best competes with the two new edges (lowest index on
    ties), unless the old best was ``e`` itself; then every edge is tried."""
    if q == e:
        return cheapest_edge(d, seq, n, c)
    if q > e:
        q += 1
    c1 = (d[a, c] + d[c, v]) - d[a, v]
    if c1 < cq or (c1 == cq and e < q):
        cq, q = c1, e
    c2 = (d[v, c] + d[c, b]) - d[v, b]
    if c2 < cq or (c2 == cq and e + 1 < q):
        cq, q = c2, e + 1
    return q, cq
