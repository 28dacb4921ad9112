"""The fleet local search (core/planning/local_search.py): its result is a local optimum of every
neighbourhood, checked move by move against exhaustive enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from core import planning as P
from core import scenario as S
from core.features import features, gain_table, tour_length
from core.io import geojson as G
from core.planning import _compiled
from core.planning import local_search as LS

from ..conftest import needs_green_zones
from .instances import random_instance

EPS = _compiled.EPS


def improving_moves(scen: S.Scenario, w: np.ndarray, tours: list[np.ndarray]) -> list[str]:
    """Every move of the descent's neighbourhoods that would still improve ``tours``, found by trying all
    of them (the definition of the local optimum ``local`` must return)."""
    d, s, t = scen.dist, scen.start_nodes, scen.end_nodes
    gain = gain_table(scen, w)
    region = scen.point_region
    limit = scen.budgets * (1 + P.BUDGET_RTOL) + 1e-12
    reach = d[s, : scen.n_points] + d[: scen.n_points, t].T
    access = scen.access & (reach <= limit[:, None])
    psi = np.bincount(
        region[np.concatenate([np.asarray(x, dtype=int) for x in tours] + [np.zeros(0, int)])], minlength=scen.n_regions
    )
    seqs = [[int(s[k]), *map(int, x), int(t[k])] for k, x in enumerate(tours)]
    lengths = [tour_length(scen, np.asarray(x, dtype=int), k) for k, x in enumerate(tours)]
    value = float(features(scen, tours) @ w)
    found = []

    def cheapest(seq: list[int], c: int) -> float:
        return min((d[seq[e], c] + d[c, seq[e + 1]]) - d[seq[e], seq[e + 1]] for e in range(len(seq) - 1))

    for k, seq in enumerate(seqs):
        n = len(seq)
        tol = EPS * max(1.0, lengths[k])
        e = [d[seq[i], seq[i + 1]] for i in range(n - 1)]
        for i in range(n - 1):
            for j in range(i + 2, n - 1):
                if ((d[seq[i], seq[j]] + d[seq[i + 1], seq[j + 1]]) - e[i]) - e[j] < -tol:
                    found.append(f"2-opt robot {k} edges {i}, {j}")
        for L in (1, 2, 3):
            for p in range(1, n - L):
                first, last, prev, nxt = seq[p], seq[p + L - 1], seq[p - 1], seq[p + L]
                rem = (d[prev, first] + d[last, nxt]) - d[prev, nxt]
                for q in range(n - 1):
                    if q < p - 1 or q > p + L - 1:
                        a, b = seq[q], seq[q + 1]
                        x = min((d[a, first] + d[last, b]) - e[q], (d[a, last] + d[first, b]) - e[q]) - rem
                        if x < -tol:
                            found.append(f"or-opt robot {k} segment {p}+{L} into edge {q}")
        visited = set(seq[1:-1])
        for v in range(scen.n_points):
            if access[k, v] and v not in visited and gain[region[v], psi[region[v]]] > 0:
                if cheapest(seq, v) <= limit[k] - lengths[k]:
                    found.append(f"insertion of {v} into robot {k}")
        for pi in range(1, n - 1):
            u = seq[pi]
            if not gain[region[u], psi[region[u]] - 1] > 0:
                found.append(f"robot {k} visit of {u} worth nothing")
            without = seq[:pi] + seq[pi + 1 :]
            base = lengths[k] - ((d[seq[pi - 1], u] + d[u, seq[pi + 1]]) - d[seq[pi - 1], seq[pi + 1]])
            for c in range(scen.n_points):
                if access[k, c] and c not in visited and region[c] != region[u]:
                    delta = gain[region[c], psi[region[c]]] - gain[region[u], psi[region[u]] - 1]
                    if delta > EPS * max(1.0, abs(value)) and base + cheapest(without, c) <= limit[k]:
                        found.append(f"replacement of {u} by {c} in robot {k}")
    tol = EPS * max(1.0, sum(lengths))
    for k, sk in enumerate(seqs):
        for l, sl in enumerate(seqs):
            if l == k:
                continue
            for pi in range(1, len(sk) - 1):
                u, prev, nxt = sk[pi], sk[pi - 1], sk[pi + 1]
                rem = (d[prev, u] + d[u, nxt]) - d[prev, nxt]
                if access[l, u] and u not in sl:
                    ins = cheapest(sl, u)
                    if lengths[l] + ins <= limit[l] and ins - rem < -tol:
                        found.append(f"relocation of {u} from robot {k} to {l}")
                if l > k:
                    for qi in range(1, len(sl) - 1):
                        v, lprev, lnxt = sl[qi], sl[qi - 1], sl[qi + 1]
                        if access[k, v] and v not in sk and access[l, u] and u not in sl:
                            dk = (d[prev, v] + d[v, nxt]) - (d[prev, u] + d[u, nxt])
                            dl = (d[u, lprev] + d[u, lnxt]) - (d[lprev, v] + d[v, lnxt])
                            if lengths[k] + dk <= limit[k] and lengths[l] + dl <= limit[l] and dk + dl < -tol:
                                found.append(f"exchange of {u} (robot {k}) and {v} (robot {l})")
    return found


@pytest.mark.parametrize("seed", range(20))
def test_local_returns_a_local_optimum_of_every_neighbourhood(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 40))
    scen, w = random_instance(
        900 + seed,
        n_points=n,
        robots=int(rng.integers(1, 5)),
        n_regions=int(rng.integers(1, min(n, 12) + 1)),
        budget=(5.0, 40.0),
        hetero=seed % 2 == 0,
        distinct_end=seed % 3 != 0,
        gammas=S.GAMMAS if seed % 4 else (0.0,),
        per_robot=seed % 5 == 1,
    )
    tours = list(P.solve(scen, w, "local").tours)
    assert improving_moves(scen, w, tours) == []
    assert float(features(scen, tours) @ w) >= P.solve(scen, w, "greedy").reward - 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_long_tours_beyond_the_neighbour_lists_are_local_optima(seed):
    """Tours of 70-120 vertices, every robot visiting almost everything: the neighbourhoods are searched
    through neighbour lists of 32 nodes that often end inside the search radius."""
    scen = S.synthetic(40, robots=3, seed=seed, budget_factor=6.0)
    w = np.random.default_rng(seed).uniform(size=scen.n_features)
    tours = list(P.solve(scen, w, "local").tours)
    assert max(len(t) for t in tours) > _compiled.NEIGHBOURS + 10
    assert improving_moves(scen, w, tours) == []


@needs_green_zones
def test_a_reef_map_is_a_local_optimum():
    scen = G.green_zones(40, robots=4, budget_km=1500)
    w = np.random.default_rng(1).uniform(size=scen.n_features)
    tours = list(P.solve(scen, w, "local").tours)
    assert improving_moves(scen, w, tours) == []


def test_local_search_improves_on_the_greedy_somewhere():
    """The stronger solvers must do better than Algorithm 1 on some instances (else they are not needed)."""
    better = 0
    for seed in range(15):
        scen = S.synthetic(15, robots=2, seed=seed, budget_factor=0.8)
        w = np.random.default_rng(seed).uniform(size=scen.n_features)
        better += P.solve(scen, w, "local").reward > P.solve(scen, w, "greedy").reward + 1e-9
    assert better >= 3


def test_descent_drops_visits_worth_nothing():
    """Two robots at one location under gamma = 0: the second visit earns nothing and is dropped."""
    pts = np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    scen = S.build(
        "dup",
        [S.Region(f"r{i}") for i in range(3)],
        pts,
        [0, 1, 2],
        [0.0, 0.0],
        robots=2,
        budget=4.5,
        gammas=(0.0,),
        geographic=False,
    )
    w = np.array([1.0, 0.0, 0.5])  # region 1 is worth nothing
    prob = _compiled.problem(scen, w)
    fleet = LS.new_fleet(prob, *LS.pack([[0, 1], [0]], scen.n_points))
    LS.descend(prob, fleet, LS.NO_RNG)
    tours = LS.tours_of(fleet)
    visited = sorted(int(v) for t in tours for v in t)
    assert visited.count(0) == 1 and 1 not in visited
    assert LS.value(prob, fleet) == pytest.approx(float(features(scen, tours) @ w))
    P.check_feasible(scen, tours)


def test_reported_sums_are_numpys():
    """Kernel lengths and rewards are summed in numpy's pairwise order, so they equal numpy's floats."""
    rng = np.random.default_rng(0)
    for n in (0, 1, 7, 8, 9, 127, 128, 129, 300, 1001):
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3, n)
        assert _compiled.pairwise_sum(a, 0, n) == a.sum()


# -- warm starts ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_a_warm_start_ends_in_a_local_optimum_no_worse_than_its_start(seed):
    """``start=`` tours planned for other weights: the descent keeps them feasible, never loses reward under
    the new weights and ends where no move of any neighbourhood improves (the same optimum definition as a
    cold start)."""
    rng = np.random.default_rng(50 + seed)
    n = int(rng.integers(5, 30))
    scen, w = random_instance(
        1300 + seed, n_points=n, robots=int(rng.integers(1, 4)), n_regions=int(rng.integers(1, min(n, 8) + 1))
    )
    other = rng.uniform(size=scen.n_features)
    start = P.solve(scen, other, "local").tours
    warm = P.solve(scen, w, "local", start=start)
    P.check_feasible(scen, warm.tours)
    assert warm.reward >= float(features(scen, start) @ w) - 1e-12
    assert improving_moves(scen, w, list(warm.tours)) == []
    batched = P.solve_many(scen, [w, other], "local", start=start)
    assert [t.tolist() for t in batched[0].tours] == [t.tolist() for t in warm.tours]
    assert [t.tolist() for t in batched[1].tours] == [t.tolist() for t in start]  # already optimal for them


@pytest.mark.parametrize("seed", range(6))
def test_a_warm_start_from_the_optimum_stays_optimal(seed):
    """Started from the exact MILP optimum, the local search (and ILS) return a plan of the same reward."""
    scen, w = random_instance(1400 + seed, n_points=7, robots=2)
    best = P.solve(scen, w, "exact")
    assert P.solve(scen, w, "local", start=best.tours).reward == pytest.approx(best.reward, abs=1e-9)
    assert P.solve(scen, w, "ils", iterations=20, start=best.tours).reward == pytest.approx(best.reward, abs=1e-9)


def test_a_bad_warm_start_is_refused_and_named():
    scen, w = random_instance(1500, n_points=8, robots=2)
    with pytest.raises(P.InfeasiblePlan, match="robot 0 visits a location twice"):
        P.solve(scen, w, "local", start=[[0, 0], []])
    with pytest.raises(P.InfeasiblePlan, match="1 tours for 2 robots"):
        P.solve_many(scen, [w], "local", start=[[0]])
    with pytest.raises(ValueError, match="greedy builds its tours from empty ones"):
        P.solve(scen, w, "greedy", start=[[], []])
    with pytest.raises(ValueError, match="greedy builds its tours from empty ones"):
        P.solve_many(scen, [w], "greedy", start=[[], []])
