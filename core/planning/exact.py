"""The exact reference: GTOP as a mixed-integer program solved by HiGHS, for small instances.

The tests and ``tourpref bench exact`` check the heuristics against it. Locations a robot cannot reach at
all (``start -> v -> end`` alone over its budget) are left out of its copy set before the model is built,
which is exact and keeps tight-budget instances small. :func:`exact_max_min` is the same model with a
max-min objective over several weight vectors: the fair plan of a group (:mod:`core.consensus`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ..features import gain_table
from ..scenario import Scenario
from ._compiled import BUDGET_RTOL, reachable

#: Largest instance ``exact`` accepts by default: robot-vertex copies (sum of the access sets).
EXACT_MAX_VERTICES = 30


def exact(
    scenario: Scenario,
    w: np.ndarray,
    *,
    seed: int = 0,
    max_vertices: int = EXACT_MAX_VERTICES,
    time_limit: float = 120.0,
    **_: object,
) -> list[np.ndarray]:
    """Optimal tours from a mixed-integer program solved with scipy's HiGHS ``milp`` (small instances only).

    Per robot ``k``: binaries ``x_k(a, b)`` on the arcs of the directed graph start -> V_k -> end (no arc into
    the start or out of the end), visit binaries ``y_k(v)``, one arc out of the start and one into the end,
    in-degree = out-degree = ``y_k(v)``, and the budget on the arc lengths. Subtours are cut off by the
    generalized subtour elimination constraints of orienteering (Fischetti, Salazar-Gonzalez & Toth,
    INFORMS J. Comput. 1998): ``x_k(S) <= y_k(S) - y_k(u)`` for a vertex set ``S`` and ``u`` in ``S``; the
    two-vertex ones are in the model from the start, larger ones are added for every subtour a solution
    shows and the program is solved again (a few rounds on small instances; far faster than MTZ orders).
    The concave per-region reward is linearised with ordered visit-count variables ``0 <= z(i, c) <= 1``,
    ``sum_c z(i, c) = psi_i``, objective ``sum gain[i, c] z(i, c)``: the gain rows are non-increasing, so an
    optimal ``z`` fills the counts in order and the objective equals R(T, w) exactly.

    Raises ``ValueError`` when the instance has more than ``max_vertices`` robot-vertex copies and
    ``RuntimeError`` when HiGHS does not prove optimality within ``time_limit`` seconds (over all rounds).
    """
    return _milp(scenario, [w], None, max_vertices=max_vertices, time_limit=time_limit)


def exact_max_min(
    scenario: Scenario,
    ws: Sequence[np.ndarray],
    scale: Sequence[float],
    *,
    max_vertices: int = EXACT_MAX_VERTICES,
    time_limit: float = 120.0,
) -> list[np.ndarray]:
    """Tours maximising ``min_p R(T, ws[p]) / scale[p]`` exactly: the model of :func:`exact` with one more
    variable ``t`` (maximised) and a row ``t <= sum_ic gain_p[i, c] z(i, c) / scale[p]`` per weight vector.

    The shared ``z`` stays exact: for fixed visit counts, filling each region's ``z`` in order maximises
    every person's reward at once (every gain row is non-increasing), so no other ``z`` can raise the
    minimum. ``scale`` must be positive. Limits and errors as :func:`exact`.
    """
    if len(ws) != len(scale) or not len(ws):
        raise ValueError(f"{len(ws)} weight vectors for {len(scale)} scales; give one scale per vector, at least one")
    if any(not np.isfinite(c) or c <= 0 for c in scale):
        raise ValueError("every scale must be a positive number")
    return _milp(scenario, ws, [float(c) for c in scale], max_vertices=max_vertices, time_limit=time_limit)


def _milp(
    scenario: Scenario,
    ws: Sequence[np.ndarray],
    scale: list[float] | None,
    *,
    max_vertices: int,
    time_limit: float,
) -> list[np.ndarray]:
    """The MILP of :func:`exact`: its objective ``R(T, ws[0])`` when ``scale`` is None, else the max-min of
    :func:`exact_max_min`."""
    import time

    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    d = np.asarray(scenario.dist)
    starts, ends = scenario.start_nodes.tolist(), scenario.end_nodes.tolist()
    access = reachable(scenario)
    copies = int(access.sum())
    if copies > max_vertices:
        raise ValueError(
            f"exact: the instance has {copies} reachable robot-vertex copies ({scenario.n_points} locations, "
            f"{scenario.n_robots} robots); the MILP reference is limited to {max_vertices} "
            "(about 15 locations with 2 robots); pass max_vertices= to override"
        )
    t0 = time.perf_counter()
    gains = [gain_table(scenario, w) for w in ws]
    region = scenario.point_region
    m = scenario.n_robots
    out: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * m
    # A robot whose budget does not even cover start -> end stays put (empty tour).
    usable = [k for k in range(m) if d[starts[k], ends[k]] <= scenario.budgets[k] * (1 + BUDGET_RTOL) + 1e-12]
    if not usable:
        return out

    cost: list[float] = []  # objective coefficients (minimised)
    integ: list[int] = []

    def var(c: float, integer: bool) -> int:
        cost.append(c)
        integ.append(int(integer))
        return len(cost) - 1

    rows: list[tuple[dict[int, float], float, float]] = []
    budget_rows: list[int] = []
    xj: dict[int, dict[tuple[int, int], int]] = {}
    yvar: dict[tuple[int, int], int] = {}
    for k in usable:
        s, t = starts[k], ends[k]
        V = np.flatnonzero(access[k]).tolist()
        arc_list = [(s, t)] + [(s, v) for v in V] + [(v, t) for v in V] + [(a, b) for a in V for b in V if a != b]
        xk = xj[k] = {arc: var(0.0, True) for arc in arc_list}
        for v in V:
            yvar[k, v] = var(0.0, True)
        rows.append(({j: 1.0 for (a, _), j in xk.items() if a == s}, 1, 1))
        rows.append(({j: 1.0 for (_, b), j in xk.items() if b == t}, 1, 1))
        for v in V:
            rows.append(({**{j: 1.0 for (_, b), j in xk.items() if b == v}, yvar[k, v]: -1.0}, 0, 0))
            rows.append(({**{j: 1.0 for (a, _), j in xk.items() if a == v}, yvar[k, v]: -1.0}, 0, 0))
        budget_rows.append(len(rows))
        rows.append(({j: float(d[a, b]) for (a, b), j in xk.items()}, -np.inf, float(scenario.budgets[k])))
        for a, b in itertools.combinations(V, 2):  # |S| = 2 subtour cuts
            rows.append(({xk[a, b]: 1.0, xk[b, a]: 1.0, yvar[k, a]: -1.0}, -np.inf, 0.0))
    # With one objective the z carry its gains; for the max-min, t carries the objective and each weight
    # vector gets a row t - sum gain_p z / scale_p <= 0.
    zvar: dict[tuple[int, int], int] = {}
    for i in range(scenario.n_regions):
        ys = [j for (k, v), j in yvar.items() if region[v] == i]
        if ys:
            for c in range(len(ys)):
                zvar[i, c] = var(-float(gains[0][i, c]) if scale is None else 0.0, False)
            rows.append(({**{j: -1.0 for j in ys}, **{zvar[i, c]: 1.0 for c in range(len(ys))}}, 0, 0))
    n_var = len(cost)
    ub = np.ones(n_var)
    if scale is not None:
        tvar = var(-1.0, False)
        n_var = len(cost)
        ub = np.append(ub, np.inf)
        for gain, c_p in zip(gains, scale, strict=True):
            coef = {z: -float(gain[i, c]) / c_p for (i, c), z in zvar.items()}
            rows.append(({**coef, tvar: 1.0}, -np.inf, 0.0))

    while True:
        left = time_limit - (time.perf_counter() - t0)
        r_idx = [r for r, (coef, _, _) in enumerate(rows) for _ in coef]
        c_idx = [j for coef, _, _ in rows for j in coef]
        vals = [a for coef, _, _ in rows for a in coef.values()]
        A = coo_matrix((vals, (r_idx, c_idx)), shape=(len(rows), n_var)).tocsr()
        lo = np.array([r[1] for r in rows], dtype=float)
        hi = np.array([r[2] for r in rows], dtype=float)
        res = milp(
            c=np.array(cost),
            constraints=LinearConstraint(A, lo, hi),
            integrality=np.array(integ),
            bounds=Bounds(np.zeros(n_var), ub),
            options={"time_limit": max(left, 0.01), "mip_rel_gap": 0.0},
        )
        if res.status != 0 or res.x is None:
            raise RuntimeError(f"exact: HiGHS did not prove optimality ({res.message})")
        x = res.x
        cuts = 0
        over = 0.0
        for k in usable:
            s, t = starts[k], ends[k]
            succ = {a: b for (a, b), j in xj[k].items() if x[j] > 0.5}
            tour, node = [], succ[s]
            while node != t:
                tour.append(node)
                node = succ[node]
            out[k] = np.asarray(tour, dtype=np.int64)
            nodes = [s, *tour, t]
            over = max(over, float(d[nodes[:-1], nodes[1:]].sum()) - float(scenario.budgets[k]) * (1 + BUDGET_RTOL))
            # Vertices with an arc that the start -> end path does not reach lie on subtours.
            rest = set(succ) - {s, *tour}
            while rest:
                cyc, node = [], next(iter(rest))
                while node in rest:
                    rest.discard(node)
                    cyc.append(node)
                    node = succ[node]
                for kk in usable:  # the same set is a subtour candidate for every robot holding it
                    if all((kk, v) in yvar for v in cyc):
                        inside = {xj[kk][a, b]: 1.0 for a in cyc for b in cyc if a != b}
                        for u in cyc:
                            rows.append(({**inside, **{yvar[kk, v]: -1.0 for v in cyc if v != u}}, -np.inf, 0.0))
                            cuts += 1
        if cuts:
            continue
        if over <= 0:
            return out
        # HiGHS's tolerances let a rounded tour overrun its budget by a hair: tighten and solve again.
        for r in budget_rows:
            coef, lo_r, hi_r = rows[r]
            rows[r] = (coef, lo_r, hi_r - 2 * over)
