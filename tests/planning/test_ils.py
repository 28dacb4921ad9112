"""The iterated local search (core/planning/ils.py): determinism, caps, never worse than its start."""

from __future__ import annotations

import numpy as np
import pytest

from core import planning as P
from core import scenario as S

from .instances import random_instance


def test_ils_is_deterministic_for_a_seed():
    scen = S.synthetic(12, robots=2, seed=3, budget_factor=1.2)
    w = np.random.default_rng(0).uniform(size=scen.n_features)
    a = P.solve(scen, w, "ils", seed=7, iterations=40)
    b = P.solve(scen, w, "ils", seed=7, iterations=40)
    assert all(np.array_equal(x, y) for x, y in zip(a.tours, b.tours, strict=True))
    assert a.reward == b.reward


def test_zero_time_limit_still_returns_a_feasible_local_optimum():
    scen = S.synthetic(10, robots=2, seed=5, budget_factor=1.0)
    w = np.random.default_rng(5).uniform(size=scen.n_features)
    local = P.solve(scen, w, "local").reward
    for cap in ({"time_limit": 0.0}, {"cpu_time_limit": 0.0}):
        plan = P.solve(scen, w, "ils", **cap)
        P.check_feasible(scen, plan.tours)
        assert plan.reward == pytest.approx(local)  # no iteration ran: the descent from the greedy


@pytest.mark.parametrize("seed", range(8))
def test_ils_never_ends_below_its_local_start(seed):
    scen, w = random_instance(700 + seed, n_points=30, robots=3, n_regions=8, budget=(8.0, 25.0))
    local = P.solve(scen, w, "local").reward
    for s in range(3):
        assert P.solve(scen, w, "ils", seed=s, iterations=40).reward >= local - 1e-12


def test_more_iterations_of_one_seed_never_lose_the_best():
    """The search keeps its best tours: 80 iterations end at least where the first 20 did (same seed)."""
    scen = S.synthetic(25, robots=3, seed=9, budget_factor=0.9)
    w = np.random.default_rng(9).uniform(size=scen.n_features) ** 3
    short = P.solve(scen, w, "ils", seed=4, iterations=20).reward
    assert P.solve(scen, w, "ils", seed=4, iterations=80).reward >= short - 1e-12


def test_bad_options_are_rejected():
    scen, w = random_instance(0)
    with pytest.raises(ValueError, match="noise"):
        P.solve(scen, w, "ils", noise=1.0)
    with pytest.raises(ValueError, match="reseed"):
        P.solve(scen, w, "ils", reseed=2.0)


@pytest.mark.parametrize("seed", range(6))
def test_ils_returns_a_local_optimum(seed):
    """The best tours are kept after a descent, so they are a local optimum of every neighbourhood."""
    from .test_local_search import improving_moves

    scen, w = random_instance(
        800 + seed, n_points=35, robots=1 + seed % 3, n_regions=9, budget=(8.0, 30.0), hetero=seed % 2 == 0
    )
    tours = list(P.solve(scen, w, "ils", seed=seed, iterations=25).tours)
    assert improving_moves(scen, w, tours) == []


@pytest.mark.parametrize("seed", range(4))
def test_ils_from_its_own_local_start_is_the_ils_from_scratch(seed):
    """``start=`` the ``local`` tours is exactly where the ILS starts by itself: the same tours for the seed
    (the default learner polishes its candidates this way)."""
    scen = S.synthetic(20, robots=3, seed=seed)
    w = np.random.default_rng(seed).uniform(size=scen.n_features)
    local = P.solve(scen, w, "local").tours
    cold = P.solve(scen, w, "ils", iterations=30, seed=seed)
    warm = P.solve(scen, w, "ils", iterations=30, seed=seed, start=local)
    assert [t.tolist() for t in warm.tours] == [t.tolist() for t in cold.tours]
