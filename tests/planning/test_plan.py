"""Solving by name (core/planning/plan.py): validation, feasibility of every solver, multi-start."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from core import planning as P
from core import scenario as S
from core.features import tour_length
from core.io import geojson as G

from .instances import random_instance

HEURISTICS = ("greedy", "local", "ils", "default")


def test_unknown_solver_and_bad_weights_are_rejected():
    scen, w = random_instance(0)
    with pytest.raises(ValueError, match="unknown solver"):
        P.solve(scen, w, "nope")
    with pytest.raises(ValueError, match="features"):
        P.solve(scen, w[:-1])
    with pytest.raises(ValueError, match="non-negative"):
        P.solve(scen, -w - 1)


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
    scen = S.build(
        "line",
        [S.Region("a"), S.Region("b")],
        pts,
        [0, 0, 1],
        [0.0, 0.0],
        end=[10.0, 0.0],
        robots=1,
        budget=11.0,
        geographic=False,
    )
    w = np.ones(scen.n_features)
    for name in (*HEURISTICS, "exact"):
        plan = P.solve(scen, w, name)
        P.check_feasible(scen, plan.tours)
        # Both region-a points and the region-b point need 12.2 > 11; one region-a point, then (9, 0), then
        # the end needs 10.2 and is the best tour (the end depot at (10, 0) is what makes it short).
        assert len(plan.tours[0]) == 2 and 2 in plan.tours[0], name
        assert plan.lengths[0] == pytest.approx(np.hypot(5, 1) + np.hypot(4, 1) + 1.0)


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
    scen = S.build(
        "far",
        [S.Region("a")],
        np.array([[1.0, 0.0]]),
        [0],
        [0.0, 0.0],
        end=[10.0, 0.0],
        robots=2,
        budget=[5.0, 12.0],
        geographic=False,
    )
    for name in (*HEURISTICS, "exact"):
        plan = P.solve(scen, np.ones(scen.n_features), name)
        P.check_feasible(scen, plan.tours)
        assert plan.tours[0].size == 0 and plan.tours[1].tolist() == [0], name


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
        assert all(np.array_equal(x, y) for x, y in zip(best.tours, first.tours, strict=True))
        one = P.best_of(scen, w, "ils", seeds=1, iterations=15)
        assert all(np.array_equal(x, y) for x, y in zip(one.tours, runs[0].tours, strict=True))
        disagree |= top > runs[0].reward * (1 + 1e-9)
        if disagree:
            break
    assert disagree, "no instance where another seed beats seed 0: the test shows nothing"
    with pytest.raises(ValueError, match="seeds must be at least 1"):
        P.best_of(scen, w, "ils", seeds=0)


def test_gbr17_two_robots_all_solvers_feasible():
    scen = G.gbr17(robots=2)
    w = np.random.default_rng(0).uniform(size=scen.n_features)
    rewards = {}
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, iterations=10)
        P.check_feasible(scen, plan.tours)
        rewards[name] = plan.reward
    assert rewards["greedy"] <= rewards["local"] + 1e-12 <= rewards["ils"] + 2e-12


@pytest.mark.parametrize("seed", range(25))
def test_every_solver_is_feasible_on_random_heterogeneous_fleets(seed):
    """Random fleets of 1-5 robots with their own access sets and budgets (some too small to reach the
    end), distinct start and end, 5-60 locations: every tour within budget, in its robot's access set,
    each location at most once per robot; and the reported lengths are the tours' lengths."""
    rng = np.random.default_rng(500 + seed)
    n = int(rng.integers(5, 61))
    scen, w = random_instance(
        500 + seed,
        n_points=n,
        robots=int(rng.integers(1, 6)),
        n_regions=int(rng.integers(2, min(n, 20) + 1)),
        budget=(2.0, 35.0),
        hetero=seed % 4 != 0,
        distinct_end=seed % 3 != 0,
        gammas=S.GAMMAS if seed % 5 else (0.0,),
        per_robot=seed % 4 == 3,
    )
    for name in HEURISTICS:
        plan = P.solve(scen, w, name, seed=seed, iterations=15)
        P.check_feasible(scen, plan.tours)
        np.testing.assert_allclose(plan.lengths, [tour_length(scen, t, k) for k, t in enumerate(plan.tours)])


def test_check_feasible_names_what_is_wrong():
    scen, _ = random_instance(1, n_points=6, robots=2, hetero=False, budget=(15.0, 15.1))
    ok = [np.array([0]), np.array([], dtype=np.int64)]
    P.check_feasible(scen, ok)
    bad = {
        "tours for": [np.array([0])],
        "twice": [np.array([0, 0]), np.array([], dtype=np.int64)],
        "not a location": [np.array([scen.n_points]), np.array([], dtype=np.int64)],
        "exceeds budget": [np.arange(6), np.array([], dtype=np.int64)],
    }
    for words, tours in bad.items():
        with pytest.raises(P.InfeasiblePlan, match=words):
            P.check_feasible(scen, tours)
    hetero = scen.with_fleet(access=np.array([[False] * 6, [True] * 6]))
    with pytest.raises(P.InfeasiblePlan, match="outside its vertex set"):
        P.check_feasible(hetero, ok)


@pytest.mark.parametrize("solver", ["greedy", "local", "ils"])
def test_solve_many_gives_the_plans_of_solve(solver):
    """One kernel call for many weight vectors (greedy, local) or a loop (the others), on one thread or split
    over several: the same plans, in the order of the weights."""
    opts = {"iterations": 5} if solver == "ils" else {}
    for seed in range(6):
        scen, _ = random_instance(300 + seed, n_points=25, robots=1 + seed % 3, n_regions=6, hetero=seed % 2 == 0)
        rng = np.random.default_rng(seed)
        ws = [rng.uniform(size=scen.n_features) ** 2 for _ in range(5)] + [np.zeros(scen.n_features)]
        one = [P.solve(scen, w, solver, **opts) for w in ws]
        for threads in (1, 2, 4, 10):  # 10: more threads than weights
            many = P.solve_many(scen, ws, solver, threads=threads, **opts)
            assert len(many) == len(ws)
            for plan, ref in zip(many, one, strict=True):
                assert all(np.array_equal(a, b) for a, b in zip(plan.tours, ref.tours, strict=True)), threads
                assert plan.reward == ref.reward
    assert P.solve_many(scen, [], "local") == [] and P.solve_many(scen, [], "local", threads=2) == []
    with pytest.raises(ValueError, match="non-negative"):
        P.solve_many(scen, [ws[0], -ws[0]], "local", threads=2)
    with pytest.raises(ValueError, match="threads must be at least 1"):
        P.solve_many(scen, ws, "local", threads=0)
    with pytest.raises(ValueError, match="unknown solver"):
        P.solve_many(scen, ws, "nope", threads=2)


def test_check_feasible_raises_under_python_O():
    """Not an assert: ``python -O`` strips asserts, and an infeasible plan must never pass as feasible."""
    import subprocess
    import sys

    code = (
        "import numpy as np; from core import planning as P; from tests.planning.instances import random_instance\n"
        "scen, _ = random_instance(1, n_points=6, robots=2, hetero=False, budget=(15.0, 15.1))\n"
        "try:\n    P.check_feasible(scen, [np.array([0, 0]), np.array([], dtype=np.int64)])\n"
        "except P.InfeasiblePlan as exc:\n    print('refused:', exc)\nelse:\n    print('accepted')\n"
    )
    out = subprocess.run(
        [sys.executable, "-O", "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("refused:") and "twice" in out.stdout, out.stdout
