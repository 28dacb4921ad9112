"""The paper's Algorithm 1 (core/planning/greedy.py) against a plain transcription of it."""

from __future__ import annotations

import numpy as np
import pytest

from core import planning as P
from core import scenario as S
from core.features import gain_table

from .instances import random_instance


def algorithm_1(scen: S.Scenario, w: np.ndarray, order=None) -> list[list[int]]:
    """Algorithm 1 as the paper states it, one robot after another, written for clarity, not speed.

    Each robot: repeatedly insert the location with the best marginal reward / marginal length ratio at
    its cheapest position (the first such position, the lowest location on ties) while the budget holds and
    the reward grows; then keep the best single-location tour instead if it is worth more (generalized
    cost-benefit, Zhang & Vorobeychik 2016). Marginal rewards count the visits of the robots planned before.
    """
    gain = gain_table(scen, w)
    d = scen.dist
    psi = np.zeros(scen.n_regions, dtype=int)
    tours: list[list[int]] = [[] for _ in range(scen.n_robots)]
    for k in range(scen.n_robots) if order is None else order:
        s, t = scen.start_nodes[k], scen.end_nodes[k]
        limit = scen.budgets[k] * (1 + P.BUDGET_RTOL) + 1e-12
        allowed = [v for v in range(scen.n_points) if scen.access[k, v]]
        length = d[s, t]
        if not allowed or length > limit:
            continue
        tour: list[int] = []
        counts = psi.copy()
        cand = list(allowed)
        while cand:
            best = None
            for c in cand:
                seq = [s, *tour, t]
                extra = [(d[seq[p], c] + d[c, seq[p + 1]]) - d[seq[p], seq[p + 1]] for p in range(len(seq) - 1)]
                pos = int(np.argmin(extra))
                g = gain[scen.point_region[c], counts[scen.point_region[c]]]
                if length + extra[pos] <= limit and g > 0:
                    ratio = g / max(extra[pos], 1e-12)
                    if best is None or ratio > best[0]:
                        best = (ratio, c, pos, extra[pos])
            if best is None:
                break
            _, c, pos, cost = best
            tour.insert(pos, c)
            length += cost
            counts[scen.point_region[c]] += 1
            cand.remove(c)
        value, seen = 0.0, psi.copy()
        for v in tour:
            value += gain[scen.point_region[v], seen[scen.point_region[v]]]
            seen[scen.point_region[v]] += 1
        singles = [
            (gain[scen.point_region[v], psi[scen.point_region[v]]] if d[s, v] + d[v, t] <= limit else -np.inf, v)
            for v in allowed
        ]
        top = max(g for g, _ in singles)
        if top > value + 1e-12:
            tour = [next(v for g, v in singles if g == top)]
        tours[k] = tour
        for v in tour:
            psi[scen.point_region[v]] += 1
    return tours


@pytest.mark.parametrize("seed", range(30))
def test_greedy_is_algorithm_1_exactly(seed):
    """The compiled greedy keeps each candidate's cheapest edge between insertions instead of recomputing
    it; the tours must be those of the transcription, location for location."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 45))
    scen, w = random_instance(
        seed,
        n_points=n,
        robots=int(rng.integers(1, 5)),
        n_regions=int(rng.integers(1, min(n, 12) + 1)),
        budget=(4.0, 40.0),
        hetero=seed % 2 == 0,
        distinct_end=seed % 3 != 0,
        gammas=S.GAMMAS if seed % 4 else (0.0,),
        per_robot=seed % 5 == 2,
    )
    got = [t.tolist() for t in P.solve(scen, w, "greedy").tours]
    assert got == algorithm_1(scen, w)


def test_greedy_on_the_grid_with_ties():
    """Locations on a grid make many insertion costs and ratios equal: ties must break the same way."""
    xy = np.array([[x, y] for x in range(4) for y in range(4)], dtype=float)
    scen = S.build(
        "grid",
        [S.Region(f"r{i}") for i in range(4)],
        xy,
        np.arange(16) % 4,
        [1.5, 1.5],
        robots=3,
        budget=[6.0, 8.0, 5.0],
        geographic=False,
    )
    w = np.ones(scen.n_features)
    assert [t.tolist() for t in P.solve(scen, w, "greedy").tours] == algorithm_1(scen, w)


def test_robot_order_is_an_option():
    scen = S.synthetic(12, robots=3, seed=2, budget_factor=0.7)
    w = np.random.default_rng(2).uniform(size=scen.n_features)
    from core.planning.greedy import greedy

    got = [t.tolist() for t in greedy(scen, w, order=[2, 0, 1])]
    assert got == algorithm_1(scen, w, order=[2, 0, 1])
    assert got != [t.tolist() for t in greedy(scen, w)]  # the order matters here, so the test shows something
