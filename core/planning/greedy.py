"""The paper's planner, Algorithm 1: robots one after another, each by generalized cost-benefit greedy.

Wilde, Sadeghi & Smith (RA-L 2022), Section III-B: the fleet is planned robot by robot, and each robot
maximises its marginal reward given the visit counts the robots before it collected. The single-robot step
is the generalized cost-benefit greedy for submodular orienteering of Zhang & Vorobeychik (AAAI 2016):
repeatedly insert the vertex with the best marginal reward / marginal length ratio at its cheapest position
while the budget holds, then keep the better of that tour and the best single-vertex tour (the comparison
its approximation guarantee needs).

Each candidate's cheapest position is kept between insertions and updated in O(1) for the two new edges
(recomputed only when its cheapest edge was the one split), so a step costs O(candidates), not
O(candidates x tour length). Ties go to the lowest position and the lowest location index.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from ..features import gain_table
from ..scenario import Scenario
from ._compiled import BUDGET_RTOL, JIT, edge_after_insertion


@njit(**JIT)
def gcb_single(
    d: np.ndarray,
    s: int,
    t: int,
    limit: float,
    allowed: np.ndarray,
    region: np.ndarray,
    gain: np.ndarray,
    psi0: np.ndarray,
    out: np.ndarray,
) -> tuple[int, float]:
    """One robot's generalized cost-benefit tour given the fleet's visit counts ``psi0`` (not modified).

    Writes the tour's locations to ``out`` and returns (their count, the tour length).
    """
    psi = psi0.copy()
    L = allowed.size
    seq = np.empty(L + 2, dtype=np.int64)
    seq[0], seq[1] = s, t
    n = 2
    length = d[s, t]
    cand = np.flatnonzero(allowed)
    alive = cand.size
    if alive == 0 or length > limit:
        return 0, length
    pos = np.zeros(alive, dtype=np.int64)
    cost = np.empty(alive)
    for j in range(alive):
        c = cand[j]
        cost[j] = (d[s, c] + d[c, t]) - d[s, t]
    while alive:
        best, bj = -np.inf, -1
        for j in range(alive):
            c = cand[j]
            g = gain[region[c], psi[region[c]]]
            if length + cost[j] <= limit and g > 0:
                ratio = g / max(cost[j], 1e-12)
                if ratio > best:
                    best, bj = ratio, j
        if bj < 0:
            break
        v, p = cand[bj], pos[bj]
        a, b = seq[p], seq[p + 1]
        for i in range(n, p + 1, -1):
            seq[i] = seq[i - 1]
        seq[p + 1] = v
        n += 1
        length += cost[bj]
        psi[region[v]] += 1
        for j in range(bj, alive - 1):
            cand[j], pos[j], cost[j] = cand[j + 1], pos[j + 1], cost[j + 1]
        alive -= 1
        for j in range(alive):
            pos[j], cost[j] = edge_after_insertion(d, seq, n, cand[j], pos[j], cost[j], p, a, v, b)
    # Generalized cost-benefit: compare with the best single vertex (its guarantee needs this step).
    total = 0.0
    cnt = psi0.copy()
    for i in range(1, n - 1):
        r = region[seq[i]]
        total += gain[r, cnt[r]]
        cnt[r] += 1
    single_best, single_v = -np.inf, -1
    for v in range(L):
        if allowed[v]:
            g = gain[region[v], psi0[region[v]]] if d[s, v] + d[v, t] <= limit else -np.inf
            if g > single_best:
                single_best, single_v = g, v
    if single_v >= 0 and single_best > total + 1e-12:
        out[0] = single_v
        return 1, d[s, single_v] + d[single_v, t]
    for i in range(1, n - 1):
        out[i - 1] = seq[i]
    return n - 2, length


@njit(**JIT)
def greedy_fleet(
    d: np.ndarray,
    s: np.ndarray,
    t: np.ndarray,
    limit: np.ndarray,
    access: np.ndarray,
    region: np.ndarray,
    gain: np.ndarray,
    order: np.ndarray,
    tours: np.ndarray,
    counts: np.ndarray,
) -> None:
    """Algorithm 1: robots in ``order``, each planned on the visit counts of the robots before it.

    Robot ``k`` runs from node ``s[k]`` to ``t[k]``; its tour is written to ``tours[k, :counts[k]]``.
    """
    psi = np.zeros(gain.shape[0], dtype=np.int64)
    counts[:] = 0
    for k in order:
        cnt, _ = gcb_single(d, s[k], t[k], limit[k], access[k], region, gain, psi, tours[k])
        counts[k] = cnt
        for i in range(cnt):
            psi[region[tours[k, i]]] += 1


def greedy_arrays(
    scenario: Scenario, gain: np.ndarray, order: Sequence[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1 on a gain table: ``(tours, counts)`` arrays, robot ``k``'s tour ``tours[k, :counts[k]]``."""
    m, L = scenario.n_robots, scenario.n_points
    order_arr = np.arange(m, dtype=np.int64) if order is None else np.asarray(order, dtype=np.int64)
    tours = np.zeros((m, L + 2), dtype=np.int64)
    counts = np.zeros(m, dtype=np.int64)
    limit = np.ascontiguousarray(scenario.budgets * (1 + BUDGET_RTOL) + 1e-12)
    greedy_fleet(
        np.ascontiguousarray(scenario.dist),
        np.ascontiguousarray(scenario.start_nodes, dtype=np.int64),
        np.ascontiguousarray(scenario.end_nodes, dtype=np.int64),
        limit,
        np.ascontiguousarray(scenario.access),
        np.ascontiguousarray(scenario.point_region, dtype=np.int64),
        gain,
        order_arr,
        tours,
        counts,
    )
    return tours, counts


#: Why a warm start is refused: Algorithm 1 builds every tour from an empty one.
NO_START = "greedy builds its tours from empty ones; a start is for the local search"


def greedy(
    scenario: Scenario,
    w: np.ndarray,
    *,
    seed: int = 0,
    order: Sequence[int] | None = None,
    start: object = None,
    **_: object,
) -> list[np.ndarray]:
    """The paper's Algorithm 1 (sequential single-robot GCB greedy). Deterministic; ``seed`` is unused.

    ``order`` plans the robots in another order than ``0 .. m-1``. The greedy builds its tours from empty
    ones, so a warm ``start`` (an option of ``local`` and ``ils``) is an error here.
    """
    if start is not None:
        raise ValueError(NO_START)
    tours, counts = greedy_arrays(scenario, gain_table(scenario, w), order)
    return [tours[k, : counts[k]].copy() for k in range(scenario.n_robots)]
