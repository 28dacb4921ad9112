"""The exact MILP reference (core/planning/exact.py) against brute force, and the heuristics against it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core import planning as P
from core import scenario as S
from core.features import features, tour_length

from .instances import random_instance

HEURISTICS = ("greedy", "local", "ils", "default")


def brute_force(scen: S.Scenario, w: np.ndarray) -> float:
    """Best reward by enumerating, per robot, every subset of its locations in its shortest order."""
    limit = scen.budgets * (1 + P.BUDGET_RTOL) + 1e-12
    options = []
    for k in range(scen.n_robots):
        V = np.flatnonzero(scen.access[k]).tolist()
        feasible = [()]
        for r in range(1, len(V) + 1):
            for sub in itertools.combinations(V, r):
                if any(tour_length(scen, np.array(p), k) <= limit[k] for p in itertools.permutations(sub)):
                    feasible.append(sub)
        options.append(feasible)
    return max(
        float(features(scen, [np.array(t, dtype=np.int64) for t in combo]) @ w) for combo in itertools.product(*options)
    )


@pytest.mark.parametrize("seed", range(6))
def test_exact_matches_brute_force_on_tiny_instances(seed):
    scen, w = random_instance(seed, n_points=5, hetero=seed % 2 == 0, distinct_end=seed % 3 != 0)
    plan = P.solve(scen, w, "exact")
    P.check_feasible(scen, plan.tours)
    assert plan.reward == pytest.approx(brute_force(scen, w), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_exact_matches_brute_force_with_a_start_and_end_per_robot(seed):
    """A mixed fleet: every robot its own start and end (the GTOP's s_k, e_k)."""
    scen, w = random_instance(
        300 + seed, n_points=5, robots=2 + seed % 2, hetero=seed % 2 == 0, distinct_end=seed != 2, per_robot=True
    )
    assert len(set(scen.start_nodes.tolist())) == scen.n_robots  # the test is about distinct starts
    plan = P.solve(scen, w, "exact")
    P.check_feasible(scen, plan.tours)
    assert plan.reward == pytest.approx(brute_force(scen, w), rel=1e-9, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(14))
def test_heuristics_are_feasible_and_never_beat_exact(seed):
    per_robot = seed >= 10
    scen, w = random_instance(
        100 + seed, n_points=6, hetero=seed % 2 == 0, distinct_end=seed % 3 != 0, per_robot=per_robot
    )
    opt = P.solve(scen, w, "exact")
    P.check_feasible(scen, opt.tours)
    got = {}
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, seed=seed, iterations=30)
        P.check_feasible(scen, plan.tours)
        assert plan.reward <= opt.reward + 1e-9, name
        np.testing.assert_allclose(plan.lengths, [tour_length(scen, t, k) for k, t in enumerate(plan.tours)])
        got[name] = plan.reward
    # local and ils start from the greedy and only accept improvements.
    assert got["local"] >= got["greedy"] - 1e-12
    assert got["ils"] >= got["local"] - 1e-12


def test_exact_refuses_big_instances():
    scen = S.synthetic(20, robots=2, seed=0)
    with pytest.raises(ValueError, match="limited to 30"):
        P.solve(scen, np.ones(scen.n_features), "exact")


def test_exact_leaves_out_locations_no_robot_can_reach():
    """40 locations, of which only 6 fit a robot's budget: the MILP is built on those and solves the
    instance (more copies than its default cap), matching brute force over the reachable ones."""
    rng = np.random.default_rng(3)
    near = rng.uniform(-1.5, 1.5, size=(6, 2))
    far = rng.uniform(20, 30, size=(34, 2))
    pts = np.vstack([near, far])
    scen = S.build(
        "far-away",
        [S.Region(f"r{i}") for i in range(4)],
        pts,
        np.arange(40) % 4,
        [0.0, 0.0],
        robots=2,
        budget=[7.0, 6.0],
        geographic=False,
    )
    w = rng.uniform(size=scen.n_features)
    assert int(scen.access.sum()) > P.EXACT_MAX_VERTICES
    plan = P.solve(scen, w, "exact")
    P.check_feasible(scen, plan.tours)
    small = S.build(
        "near",
        [S.Region(f"r{i}") for i in range(4)],
        near,
        np.arange(6) % 4,
        [0.0, 0.0],
        robots=2,
        budget=[7.0, 6.0],
        geographic=False,
    )
    assert plan.reward == pytest.approx(brute_force(small, w), rel=1e-9, abs=1e-9)


def test_exact_drops_per_robot_unreachable_locations_and_loses_nothing():
    """Robots with different budgets reach different locations (one location neither): ``reachable`` removes
    exactly those whose out-and-back trip exceeds the robot's budget, and the MILP built on what is left
    scores the brute-force optimum of the whole instance."""
    radii = np.array([1.0, 2.0, 3.0, 3.5, 5.0, 6.0, 9.0])
    angles = np.linspace(0.0, 2 * np.pi, len(radii), endpoint=False)
    pts = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    scen = S.build(
        "rings",
        [S.Region(f"r{i}") for i in range(3)],
        pts,
        np.arange(7) % 3,
        [0.0, 0.0],
        robots=2,
        budget=[8.0, 14.0],
        geographic=False,
    )
    w = np.random.default_rng(4).uniform(size=scen.n_features)
    reach = P.reachable(scen)
    np.testing.assert_array_equal(reach, [2 * radii <= 8.0, 2 * radii <= 14.0])
    assert int(reach.sum()) < int(scen.access.sum())
    plan = P.solve(scen, w, "exact", max_vertices=int(reach.sum()))  # fits only because of the dropping
    P.check_feasible(scen, plan.tours)
    assert plan.reward == pytest.approx(brute_force(scen, w), rel=1e-9, abs=1e-9)
