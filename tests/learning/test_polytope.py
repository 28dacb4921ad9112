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


def test_hit_and_run_stays_inside_and_matches_rejection_sampling():
    """On a cut 4-simplex the draws' means and spreads are those of exact (rejection) uniform draws."""
    rng = np.random.default_rng(0)
    cuts = np.array([[1.0, -1.0, 0.0, 0.0], [0.0, 1.0, -0.5, -0.2], [-0.3, 0.0, 1.0, -1.0]])
    P = Polytope(4, cuts)
    s = P.sample(3000, rng)
    assert s.shape == (3000, 4)
    assert np.all(s >= 0) and np.allclose(s.sum(axis=1), 1) and np.all(s @ cuts.T >= -1e-12)
    grid = np.random.default_rng(1).dirichlet(np.ones(4), size=400000)
    ref = grid[np.all(grid @ cuts.T >= 0, axis=1)]
    assert len(ref) > 10000
    assert np.allclose(s.mean(axis=0), ref.mean(axis=0), atol=0.006)
    assert np.allclose(s.std(axis=0), ref.std(axis=0), atol=0.006)


def test_hit_and_run_on_the_plain_simplex_is_like_independent_dirichlet_draws():
    """D = 51 (the 17 zones): 300 draws, as information gain takes them, have about the per-coordinate variance
    of Dirichlet(1) and consecutive draws are uncorrelated (one chain from the centre with burn-in
    5 D and thinning 2 gave lag-1 autocorrelation 0.97 and a fifth of the variance)."""
    D, rng = 51, np.random.default_rng(2)
    exact_var = (D - 1) / (D * D * (D + 1))
    ratios, lags = [], []
    for _ in range(6):
        s = Polytope(D).sample(300, rng)
        x = s - s.mean(axis=0)
        lags.append(np.mean((x[1:] * x[:-1]).sum(axis=0) / (x * x).sum(axis=0)))
        ratios.append(s.var(axis=0).mean() / exact_var)
        assert np.allclose(s.sum(axis=1), 1)
    assert 0.8 < np.mean(ratios) < 1.1
    assert abs(np.mean(lags)) < 0.15


def test_sampler_settings_are_checked():
    with pytest.raises(ValueError, match="thin"):
        Polytope(3).sample(5, np.random.default_rng(0), thin=0)
