"""A group's plan (core/consensus.py): the documented mean of normalised weights, and the fair max-min plan
against brute force over every feasible plan of tiny instances."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core import consensus as C
from core import planning as P
from core.features import features, tour_length
from tests.planning.instances import random_instance


def every_plan(scen) -> list[list[np.ndarray]]:
    """Every feasible plan: per robot, every subset of its locations that some order fits in its budget."""
    limit = scen.budgets * (1 + P.BUDGET_RTOL) + 1e-12
    options = []
    for k in range(scen.n_robots):
        V = np.flatnonzero(scen.access[k]).tolist()
        feasible: list[tuple[int, ...]] = [()]
        for r in range(1, len(V) + 1):
            for sub in itertools.combinations(V, r):
                fits = [p for p in itertools.permutations(sub) if tour_length(scen, np.array(p), k) <= limit[k]]
                if fits:
                    feasible.append(fits[0])
        options.append(feasible)
    return [[np.array(t, dtype=np.int64) for t in combo] for combo in itertools.product(*options)]


def people(scen, seed: int, n: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 1, (n, scen.n_features)) * (rng.uniform(size=(n, scen.n_features)) < 0.6)


def test_consensus_weights_are_the_mean_of_the_normalised_weights() -> None:
    W = np.array([[2.0, 0.0, 2.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    # (0.5, 0, 0.5), (0, 1, 0) and nothing at all (uniform): their mean
    expected = (np.array([0.5, 0, 0.5]) + np.array([0, 1, 0]) + np.full(3, 1 / 3)) / 3
    np.testing.assert_allclose(C.mean_weights(W), expected)
    assert C.mean_weights(W).sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="non-negative"):
        C.mean_weights(-W)


def test_consensus_plans_for_the_mean_and_reports_each_share() -> None:
    scen, _ = random_instance(3, n_points=6)
    W = people(scen, 3)
    best = np.array([p.reward for p in C.own_best(scen, W, "local")])
    plan = C.consensus(scen, W, best, "local")
    expected = P.solve(scen, C.mean_weights(W), "local")
    assert [t.tolist() for t in plan.tours] == [t.tolist() for t in expected.tours]
    phi = features(scen, plan.tours)
    np.testing.assert_allclose(plan.shares, (C.normalised(W) @ phi) / best)


@pytest.mark.parametrize("seed", range(5))
def test_fair_plan_is_the_brute_force_max_min(seed: int) -> None:
    scen, _ = random_instance(40 + seed, n_points=5, hetero=seed % 2 == 0, distinct_end=seed % 2 == 1)
    W = C.normalised(people(scen, seed))
    best = np.array([p.reward for p in C.own_best(scen, W, "local")])
    plans = every_plan(scen)
    brute = max(C.shares(scen, t, W, best)[best > 0].min() for t in plans)
    fair = C.fair(scen, W, best, "local")
    assert fair.method == "exact"
    P.check_feasible(scen, fair.tours)
    assert fair.worst == pytest.approx(brute, rel=1e-7, abs=1e-9)
    # The heuristic (forced by allowing the MILP no vertices) is feasible, never beats the optimum and never
    # falls below the best plan it started from.
    starts = [C.consensus(scen, W, best, "local").tours, *(p.tours for p in C.own_best(scen, W, "local"))]
    heur = C.fair(scen, W, best, "local", candidates=starts, max_vertices=0)
    assert heur.method == "heuristic"
    P.check_feasible(scen, heur.tours)
    assert heur.worst <= brute + 1e-9
    assert heur.worst >= max(C.shares(scen, t, W, best).min() for t in starts) - 1e-12


def test_a_person_with_nothing_to_lose_does_not_constrain_the_fair_plan() -> None:
    scen, _ = random_instance(7, n_points=5)
    W = C.normalised(people(scen, 7, n=2))
    best = np.array([p.reward for p in C.own_best(scen, W, "local")])
    best[1] = 0.0
    fair = C.fair(scen, W, best, "local")
    assert fair.shares[1] == 1.0
    brute = max(C.shares(scen, t, W, best)[0] for t in every_plan(scen))
    assert fair.shares[0] == pytest.approx(brute, rel=1e-7, abs=1e-9)
