"""GTOP solvers: feasibility, the exact MILP against brute force, heuristics against the exact optimum."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core import planning as P
from core import scenario as S
from core.features import reward, tour_length

from .conftest import needs_gbr


def random_instance(seed: int, *, n_points: int = 7, robots: int = 2, distinct_end: bool = True,
                    hetero: bool = True, n_regions: int = 3) -> tuple[S.Scenario, np.ndarray]:
    """A small planar GTOP instance: random locations and regions, budgets, access sets and weights."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 10, size=(n_points, 2))
    region = np.concatenate([np.arange(n_regions), rng.integers(0, n_regions, n_points - n_regions)])
    access = rng.uniform(size=(robots, n_points)) < 0.75 if hetero else None
    start = rng.uniform(0, 10, 2)
    end = rng.uniform(0, 10, 2) if distinct_end else start
    scen = S.build(
        f"random-{seed}", [S.Region(f"r{i}") for i in range(n_regions)], pts, region, start,
        end=end, robots=robots, budget=list(rng.uniform(12, 30, robots)), access=access, geographic=False,
    )
    w = rng.uniform(0, 1, scen.n_features) * (rng.uniform(size=scen.n_features) < 0.7)
    return scen, w


def brute_force(scen: S.Scenario, w: np.ndarray) -> float:
    """Best reward by enumerating, per robot, every subset of its locations in its shortest order."""
    limit = scen.budgets * (1 + P.BUDGET_RTOL) + 1e-12
    options = []
    for k in range(scen.n_robots):
        V = np.flatnonzero(scen.access[k]).tolist()
        feasible = [()]
        for r in range(1, len(V) + 1):
            for sub in itertools.combinations(V, r):
                if any(tour_length(scen, np.array(p)) <= limit[k] for p in itertools.permutations(sub)):
                    feasible.append(sub)
        options.append(feasible)
    return max(reward(scen, [np.array(t, dtype=np.int64) for t in combo], w) for combo in itertools.product(*options))


HEURISTICS = ("greedy", "local", "ils", "default")


@pytest.mark.parametrize("seed", range(6))
def test_exact_matches_brute_force_on_tiny_instances(seed):
    scen, w = random_instance(seed, n_points=5, hetero=seed % 2 == 0, distinct_end=seed % 3 != 0)
    plan = P.solve(scen, w, "exact")
    P.check_feasible(scen, plan.tours)
    assert plan.reward == pytest.approx(brute_force(scen, w), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_heuristics_are_feasible_and_never_beat_exact(seed):
    scen, w = random_instance(100 + seed, n_points=6, hetero=seed % 2 == 0, distinct_end=seed % 3 != 0)
    opt = P.solve(scen, w, "exact")
    P.check_feasible(scen, opt.tours)
    got = {}
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, seed=seed, iterations=30)
        P.check_feasible(scen, plan.tours)
        assert plan.reward <= opt.reward + 1e-9, name
        np.testing.assert_allclose(plan.lengths, [tour_length(scen, t) for t in plan.tours])
        got[name] = plan.reward
    # local and ils start from the greedy and only accept improvements.
    assert got["local"] >= got["greedy"] - 1e-12
    assert got["ils"] >= got["local"] - 1e-12


def test_local_search_improves_on_the_greedy_somewhere():
    """The stronger solvers must do better than Algorithm 1 on some instances (else they are not needed)."""
    better = 0
    for seed in range(15):
        scen = S.synthetic(15, robots=2, seed=seed, budget_factor=0.8)
        w = np.random.default_rng(seed).uniform(size=scen.n_features)
        better += P.solve(scen, w, "default", iterations=20).reward > P.solve(scen, w, "greedy").reward + 1e-9
    assert better >= 3


def test_heterogeneous_access_is_respected():
    scen = S.synthetic(10, robots=3, seed=4, budget_factor=3.0)
    rng = np.random.default_rng(1)
    access = rng.uniform(size=(3, scen.n_points)) < 0.4
    scen = scen.with_fleet(access=access)
    w = rng.uniform(size=scen.n_features)
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, iterations=20)
        P.check_feasible(scen, plan.tours)
        for k, t in enumerate(plan.tours):
            assert access[k, t].all(), name


def test_distinct_start_and_end_are_used():
    pts = np.array([[5.0, 1.0], [5.0, -1.0], [9.0, 0.0]])
    scen = S.build("line", [S.Region("a"), S.Region("b")], pts, [0, 0, 1], [0.0, 0.0], end=[10.0, 0.0],
                   robots=1, budget=11.0, geographic=False)
    w = np.ones(scen.n_features)
    for name in (*HEURISTICS, "exact"):
        plan = P.solve(scen, w, name)
        P.check_feasible(scen, plan.tours)
        # Both region-a points and the region-b point need 12.2 > 11; one region-a point, then (9, 0), then
        # the end needs 10.2 and is the best tour (the end depot at (10, 0) is what makes it short).
        assert len(plan.tours[0]) == 2 and 2 in plan.tours[0], name
        assert plan.lengths[0] == pytest.approx(np.hypot(5, 1) + np.hypot(4, 1) + 1.0)


def test_ils_is_deterministic_for_a_seed():
    scen = S.synthetic(12, robots=2, seed=3, budget_factor=1.2)
    w = np.random.default_rng(0).uniform(size=scen.n_features)
    a = P.solve(scen, w, "ils", seed=7, iterations=40)
    b = P.solve(scen, w, "ils", seed=7, iterations=40)
    assert all(np.array_equal(x, y) for x, y in zip(a.tours, b.tours))
    assert a.reward == b.reward


def test_best_of_seeds_is_the_best_single_run_and_one_seed_is_seed_zero():
    """Multi-start: the plan of the seed with the largest reward (the lowest such seed), never worse than
    any single run; ``seeds=1`` is ``solve(seed=0)``. Searched over instances until the seeds disagree, so
    the test also shows that the choice matters."""
    disagree = False
    for inst in range(12):
        scen = S.synthetic(12, robots=2, seed=inst, budget_factor=1.2)
        w = np.random.default_rng(inst).uniform(size=scen.n_features) ** 4  # sparse-ish weights stall the ILS
        runs = [P.solve(scen, w, "ils", seed=s, iterations=15) for s in range(4)]
        best = P.best_of(scen, w, "ils", seeds=4, iterations=15)
        top = max(r.reward for r in runs)
        first = next(r for r in runs if r.reward >= top * (1 - 1e-9) - 1e-9)
        assert best.reward == pytest.approx(top, rel=1e-9)
        assert all(np.array_equal(x, y) for x, y in zip(best.tours, first.tours))
        one = P.best_of(scen, w, "ils", seeds=1, iterations=15)
        assert all(np.array_equal(x, y) for x, y in zip(one.tours, runs[0].tours))
        disagree |= top > runs[0].reward * (1 + 1e-9)
        if disagree:
            break
    assert disagree, "no instance where another seed beats seed 0: the test shows nothing"
    with pytest.raises(ValueError, match="seeds must be at least 1"):
        P.best_of(scen, w, "ils", seeds=0)


def test_second_visit_worth_nothing_with_gamma_zero():
    """With the step function gamma = 0 (TOP), no solver keeps two robots at one location."""
    scen = S.synthetic(6, robots=3, seed=2, budget_factor=3.0)
    scen = S.Scenario(**{**scen.__dict__, "gammas": (0.0,)})
    w = np.random.default_rng(2).uniform(0.5, 1.0, scen.n_features)
    for name in HEURISTICS:
        tours = P.solve(scen, w, name, iterations=20).tours
        visited = np.concatenate(tours)
        assert len(np.unique(visited)) == len(visited), name


def test_a_robot_that_cannot_reach_the_end_stays_put():
    scen = S.build("far", [S.Region("a")], np.array([[1.0, 0.0]]), [0], [0.0, 0.0], end=[10.0, 0.0],
                   robots=2, budget=[5.0, 12.0], geographic=False)
    for name in (*HEURISTICS, "exact"):
        plan = P.solve(scen, np.ones(scen.n_features), name)
        P.check_feasible(scen, plan.tours)
        assert plan.tours[0].size == 0 and plan.tours[1].tolist() == [0], name


def test_exact_refuses_big_instances():
    scen = S.synthetic(20, robots=2, seed=0)
    with pytest.raises(ValueError, match="limited to 30"):
        P.solve(scen, np.ones(scen.n_features), "exact")


def test_unknown_solver_and_bad_weights_are_rejected():
    scen, w = random_instance(0)
    with pytest.raises(ValueError, match="unknown solver"):
        P.solve(scen, w, "nope")
    with pytest.raises(ValueError, match="features"):
        P.solve(scen, w[:-1])
    with pytest.raises(ValueError, match="non-negative"):
        P.solve(scen, -w - 1)


def test_zero_time_limit_still_returns_a_feasible_local_optimum():
    scen = S.synthetic(10, robots=2, seed=5, budget_factor=1.0)
    w = np.random.default_rng(5).uniform(size=scen.n_features)
    local = P.solve(scen, w, "local").reward
    for cap in ({"time_limit": 0.0}, {"cpu_time_limit": 0.0}):
        plan = P.solve(scen, w, "ils", **cap)
        P.check_feasible(scen, plan.tours)
        assert plan.reward == pytest.approx(local)  # no iteration ran: the descent from the greedy


@needs_gbr
def test_gbr17_two_robots_all_solvers_feasible():
    scen = S.gbr17(robots=2)
    w = np.random.default_rng(0).uniform(size=scen.n_features)
    rewards = {}
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, iterations=10)
        P.check_feasible(scen, plan.tours)
        rewards[name] = plan.reward
    assert rewards["greedy"] <= rewards["local"] + 1e-12 <= rewards["ils"] + 2e-12


def test_descent_drops_visits_worth_nothing():
    """Two robots at one location under gamma = 0: the second visit earns nothing and is dropped."""
    from core.planning import _compiled, local_search as LS

    pts = np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    scen = S.build("dup", [S.Region(f"r{i}") for i in range(3)], pts, [0, 1, 2], [0.0, 0.0], robots=2,
                   budget=4.5, gammas=(0.0,), geographic=False)
    w = np.array([1.0, 0.0, 0.5])  # region 1 is worth nothing
    prob = _compiled.problem(scen, w)
    fleet = LS.new_fleet(prob, *LS.pack([[0, 1], [0]], scen.n_points))
    LS.descend(prob, fleet, LS.NO_RNG)
    tours = LS.tours_of(fleet)
    visited = sorted(int(v) for t in tours for v in t)
    assert visited.count(0) == 1 and 1 not in visited
    assert LS.value(prob, fleet) == pytest.approx(reward(scen, tours, w))
    P.check_feasible(scen, tours)
