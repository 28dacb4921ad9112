"""The cut polytope: LPs, Chebyshev centre, hit-and-run samples and emptiness handling."""

import numpy as np
import pytest

from core.learning.polytope import Polytope


def test_simplex_centre_is_uniform_and_minimize_finds_a_vertex():
    P = Polytope(4)
    w, r = P.chebyshev_centre()
    assert np.allclose(w, 0.25)
    # inscribed radius of the standard 3-simplex within its hyperplane: 1 / sqrt(D (D - 1))
    assert r == pytest.approx(1 / np.sqrt(12), rel=1e-6)
    v = P.minimize([3.0, 1.0, 2.0, 5.0])
    assert np.allclose(v, [0, 1, 0, 0])


def test_cut_restricts_the_lp_and_the_centre():
    # w0 >= w1 as the cut (1, -1, 0) . w >= 0
    P = Polytope(3, [[1.0, -1.0, 0.0]])
    v = P.minimize([-1.0, -2.0, 0.0])  # wants w1 large, the cut forces w0 >= w1
    assert v[0] >= v[1] - 1e-9 and np.allclose(v, [0.5, 0.5, 0.0])
    c, r = P.chebyshev_centre()
    assert P.contains(c) and c[0] > c[1] and r > 0


def test_lp_and_centre_agree_with_brute_force_on_random_polytopes():
    rng = np.random.default_rng(3)
    grid = rng.dirichlet(np.ones(3), size=20000)
    checked = 0
    for _ in range(30):
        cuts = rng.normal(size=(3, 3))
        P = Polytope(3, cuts)
        inside = grid[(grid @ cuts.T >= 0).all(axis=1)]
        c = rng.normal(size=3)
        w = P.minimize(c)
        if len(inside) == 0:  # the grid has no point in P: nothing to compare with
            continue
        assert w is not None and P.contains(w, tol=1e-7)
        assert c @ w <= (inside @ c).min() + 1e-9
        checked += 1
    assert checked >= 8  # random cuts empty the polytope often; enough cases must remain to mean something


def test_empty_polytope_is_reported_not_raised():
    P = Polytope(3, [[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, -1.0, 1.0]])
    assert not P.feasible()
    assert P.minimize([1.0, 0.0, 0.0]) is None
    assert P.chebyshev_centre() is None
    assert P.sample(5, np.random.default_rng(0)).shape == (0, 3)
    C = P.consistent()
    assert C.has_interior() and len(C) < len(P)
    # newest cuts are kept first
    assert np.allclose(C.cuts[-1], P.cuts[-1])


def test_cut_constant_on_the_simplex():
    assert Polytope(3, [[1.0, 1.0, 1.0]]).feasible()
    assert not Polytope(3, [[-1.0, -1.0, -1.0]]).feasible()


def test_hit_and_run_stays_inside_and_is_roughly_uniform():
    rng = np.random.default_rng(0)
    P = Polytope(3, [[1.0, -1.0, 0.0]])  # half of the simplex, w0 >= w1
    s = P.sample(4000, rng, thin=3)
    assert s.shape == (4000, 3)
    assert np.all(s >= 0) and np.allclose(s.sum(axis=1), 1) and np.all(s @ P.cuts[0] >= -1e-12)
    # uniform on {w0 >= w1} within the 2-simplex: E[w2] = 1/3, E[w0] = 1/3 + 1/6 * (something) > E[w1]
    grid = np.random.default_rng(1).dirichlet(np.ones(3), size=200000)
    ref = grid[grid[:, 0] >= grid[:, 1]].mean(axis=0)
    assert np.allclose(s.mean(axis=0), ref, atol=0.02)
