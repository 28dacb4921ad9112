"""The soft posterior of the default learner (core/learning/posterior.py): its sequential Monte Carlo particles checked
against importance sampling from the prior, its cache against recomputation."""

import numpy as np
import pytest

from core.learning.moves import BETA_RANGE, CONCENTRATION_RANGE
from core.learning.posterior import ParticleCache, decay_samples, particles, simplex_samples

BETA = 20.0


def _loglik(w, cuts):
    return -np.logaddexp(0.0, -BETA * (w @ cuts.T)).sum(axis=1)


def _decay_prior_draws(R, G, n, rng, shared):
    """Exact draws of the one-decay-per-region prior (the reference the chains are compared to)."""
    v = rng.dirichlet(np.ones(R), size=n)
    if shared is None:
        c = rng.integers(G, size=(n, R))
    else:
        # Each region's decay drawn from the draw's shares p, all at once: the first decay whose cumulative
        # share exceeds a uniform number (what rng.choice(G, p=p) does one call at a time).
        p = rng.dirichlet(np.full(G, shared), size=n)
        c = (p.cumsum(axis=1)[:, None, :] < rng.random((n, R))[:, :, None]).sum(axis=2).clip(max=G - 1)
    w = np.zeros((n, R, G))
    w[np.arange(n)[:, None], np.arange(R)[None, :], c] = v
    return w.reshape(n, R * G)


def _weighted_mean(draws, cuts):
    ll = _loglik(draws, cuts)
    p = np.exp(ll - ll.max())
    return (p[:, None] * draws).sum(0) / p.sum()


def _hierarchical_prior_draws(prior, R, G, n, rng, beta_spread=None):
    """Exact draws of the prior with beta and the concentration unknown: (weights, log beta, log concentration);
    log beta uniform on the range, or normal around log 20 with ``beta_spread`` truncated to it (by rejection)."""
    if beta_spread is None:
        lb = rng.uniform(*np.log(BETA_RANGE), size=n)
    else:
        lb = np.log(20.0) + beta_spread * rng.standard_normal(4 * n)
        lb = lb[(lb >= np.log(BETA_RANGE[0])) & (lb <= np.log(BETA_RANGE[1]))][:n]
        assert lb.size == n
    la = rng.uniform(*np.log(CONCENTRATION_RANGE), size=n)
    dim = R * G if prior == "simplex" else R
    g = np.maximum(rng.standard_gamma(np.exp(la)[:, None], size=(n, dim)), 1e-300)
    v = g / g.sum(axis=1, keepdims=True)
    if prior == "simplex":
        return v, lb, la
    p = rng.dirichlet(np.ones(G), size=n)
    c = (p.cumsum(axis=1)[:, None, :] < rng.random((n, R))[:, :, None]).sum(axis=2).clip(max=G - 1)
    w = np.zeros((n, R, G))
    w[np.arange(n)[:, None], np.arange(R)[None, :], c] = v
    return w.reshape(n, R * G), lb, la


@pytest.fixture(scope="module")
def cuts():
    # Three answers of a person on 3 regions x 3 decays, feature differences of the size tours produce.
    rng = np.random.default_rng(4)
    return rng.normal(0.0, 0.15, size=(3, 9))


@pytest.mark.slow
@pytest.mark.parametrize("shared", [None, 1.0])
def test_decay_chains_match_importance_sampling(cuts, shared):
    rng = np.random.default_rng(0)
    ref = _weighted_mean(_decay_prior_draws(3, 3, 60_000, rng, shared), cuts)
    got = decay_samples(3, 3, cuts, BETA, 4000, 1, shared=shared)
    assert np.abs(got.mean(0) - ref).max() < 0.02
    # The posterior moved away from the prior mean (1/9 everywhere), so the check has teeth.
    assert np.abs(ref - 1 / 9).max() > 0.05


def test_simplex_chains_match_importance_sampling(cuts):
    rng = np.random.default_rng(2)
    ref = _weighted_mean(rng.dirichlet(np.ones(9), size=200_000), cuts)
    got = simplex_samples(9, cuts, BETA, 4000, 3)
    assert np.abs(got.mean(0) - ref).max() < 0.012
    assert np.abs(ref - 1 / 9).max() > 0.03


def test_decay_samples_put_weight_on_one_decay_per_region(cuts):
    w = decay_samples(3, 3, cuts, BETA, 500, 5, moves=5).reshape(500, 3, 3)
    assert np.all((w > 0).sum(axis=2) <= 1)
    assert np.allclose(w.sum(axis=(1, 2)), 1.0) and np.all(w >= 0)


def test_without_answers_the_samples_are_prior_draws():
    w = decay_samples(4, 3, np.zeros((0, 12)), BETA, 3000, 6, shared=1.0)
    # Symmetric prior: every basis function carries weight 1/12 on average.
    assert np.abs(w.mean(0) - 1 / 12).max() < 0.01
    s = simplex_samples(12, [], BETA, 3000, 7)
    assert np.abs(s.mean(0) - 1 / 12).max() < 0.01


def test_shared_decay_shares_generalise_across_regions():
    """Answers saying regions 0-2 value repeat visits linearly make region 3's linear decay likelier too."""
    R, G = 4, 3
    cuts = []
    for i in range(3):
        d = np.zeros((R, G))
        d[i] = (0.0, 0.0, 0.6)  # a tour with more visits to region i is preferred only under gamma = 1
        d[i, 0] = -0.3
        cuts.append(d.reshape(-1))
    cuts = np.array(cuts)
    shared = decay_samples(R, G, cuts, BETA, 3000, 8, shared=1.0).reshape(-1, R, G)
    indep = decay_samples(R, G, cuts, BETA, 3000, 9, shared=None).reshape(-1, R, G)
    p_linear = lambda w: float((w[:, 3].argmax(1) == 2)[w[:, 3].sum(1) > 0].mean())  # noqa: E731
    assert p_linear(shared) > p_linear(indep) + 0.1
    assert abs(p_linear(indep) - 1 / 3) < 0.05


def test_contradictory_answers_keep_the_samples_on_the_simplex():
    d = np.random.default_rng(9).normal(size=(1, 6))
    cuts = np.vstack([d, -d, d])
    for w in (decay_samples(2, 3, cuts, BETA, 200, 0), simplex_samples(6, cuts, BETA, 200, 0)):
        assert np.all(np.isfinite(w)) and np.all(w >= 0) and np.allclose(w.sum(1), 1.0)


@pytest.mark.slow
def test_many_answers_match_importance_sampling():
    """Twelve answers, each one reweighting, resampling and moving the particles: the particle mean still
    matches importance sampling from the prior (where one long chain of updates could drift)."""
    rng = np.random.default_rng(11)
    w_true = np.zeros((3, 3))
    w_true[[0, 1, 2], [2, 0, 1]] = (0.5, 0.3, 0.2)
    cuts = rng.normal(0.0, 0.12, size=(12, 9))
    cuts *= np.sign(cuts @ w_true.reshape(-1))[:, None]  # answers of a person who agrees with w_true
    ref = _weighted_mean(_decay_prior_draws(3, 3, 300_000, np.random.default_rng(12), 1.0), cuts)
    got = decay_samples(3, 3, cuts, BETA, 4000, 13, shared=1.0)
    assert np.abs(got.mean(0) - ref).max() < 0.02
    assert np.abs(ref - 1 / 9).max() > 0.1


@pytest.mark.parametrize("beta, concentration", [(BETA, 1.0), (None, None)])
def test_the_cache_only_saves_work(beta, concentration):
    """Particles continued from a cached prefix are the particles computed from scratch, bit for bit, and a
    prefix's particles do not depend on the answers after it (also with beta and the concentration inferred)."""
    cuts = np.random.default_rng(14).normal(0.0, 0.15, size=(5, 12))
    cache = ParticleCache()
    kw = dict(concentration=concentration)

    def draw(c, cache=None):
        return particles("decay", 4, 3, c, beta, 300, 2, cache=cache, **kw).weights(3)

    direct = draw(cuts)
    for k in (2, 3, 5):  # a session answering one question after another
        step = draw(cuts[:k], cache)
        np.testing.assert_array_equal(step, draw(cuts[:k]))
    np.testing.assert_array_equal(step, direct)
    other = draw(np.vstack([cuts[:3], -cuts[3:]]), cache)
    assert not np.array_equal(other, direct)
    np.testing.assert_array_equal(draw(cuts[:3], cache), draw(cuts[:3]))


@pytest.mark.slow
@pytest.mark.parametrize("prior, beta_spread", [("decay", None), ("simplex", None), ("decay", 1.0), ("simplex", 1.0)])
def test_inferred_beta_and_concentration_match_importance_sampling(prior, beta_spread):
    """With beta and the concentration unknown the particles carry both, and the joint posterior they sample
    (weights, log beta, log concentration) is the one importance sampling from the hierarchical prior gives,
    with beta's prior log-uniform or log-normal."""
    rng = np.random.default_rng(21)
    w_true = rng.dirichlet(np.full(9, 0.3))
    d = rng.normal(0.0, 0.3, size=(10, 9))
    cuts = d * np.sign(d @ w_true)[:, None]
    w, lb, la = _hierarchical_prior_draws(prior, 3, 3, 400_000, rng, beta_spread)
    ll = -np.logaddexp(0.0, -np.exp(lb)[:, None] * (w @ cuts.T)).sum(axis=1)
    p = np.exp(ll - ll.max())
    p /= p.sum()
    R, G = (3, 3) if prior == "decay" else (9, 1)
    shared = 1.0 if prior == "decay" else None
    got = particles(prior, R, G, cuts, None, 4000, 22, shared=shared, concentration=None, beta_spread=beta_spread)
    assert np.abs(got.weights(G).mean(0) - p @ w).max() < 0.02
    assert abs(got.lb.mean() - p @ lb) < 0.1 and abs(got.la.mean() - p @ la) < 0.15
    # The answers moved beta away from its prior mean, so the check has teeth.
    assert abs(p @ lb - lb.mean()) > 0.25


@pytest.mark.slow
@pytest.mark.parametrize("beta", [5.0, 100.0])
def test_beta_is_recovered_within_a_factor_2_from_120_answers(beta):
    """A hasty and a careful person: 120 Boltzmann answers to random pairs of feature vectors of the size tours
    produce; the posterior median of beta lies within a factor 2 of the truth. (The prior's median, 20, is a
    factor 4 and 5 away: a posterior that learned nothing fails both. Over seeds 1-3 and this one the medians
    were 0.59-1.24 times the truth, as with 200 answers, 0.62-1.54, at a third of the time.)"""
    rng = np.random.default_rng(int(beta))
    R, G = 6, 3
    w_true = np.zeros((R, G))
    w_true[np.arange(R), rng.integers(G, size=R)] = rng.dirichlet(np.ones(R))
    d = rng.normal(0.0, 0.4, size=(120, R * G))
    prefers = rng.random(120) < 1.0 / (1.0 + np.exp(-beta * (d @ w_true.reshape(-1))))
    cuts = np.where(prefers[:, None], d, -d)
    got = particles("decay", R, G, cuts, None, 300, 3, moves=10, concentration=None)
    assert beta / 2 <= float(np.median(got.betas)) <= beta * 2


@pytest.mark.slow
def test_the_answers_tell_a_focused_person_from_one_whose_value_spreads():
    """The hierarchical prior learns how concentrated a person's region weights are: 100 answers of a person
    who values 2 of 10 regions put the posterior concentration well below 1, those of a person whose value
    spreads over all 10 well above it. (The prior's median, 0.71, fails both bounds. Over seeds 1-3 the medians
    were 0.11-0.26 and 4.1-5.5, each a factor 2 inside its bound; with 150 answers 0.09-0.15 and 6.1-7.2, at
    three times the time.)"""
    R, G = 10, 3
    medians = {}
    for name in ("focused", "spread"):
        rng = np.random.default_rng(1)
        v = np.zeros(R)
        if name == "focused":
            v[[2, 7]] = (0.6, 0.4)
        else:
            v = rng.dirichlet(np.full(R, 20.0))
        w = np.zeros((R, G))
        w[np.arange(R), rng.integers(G, size=R)] = v
        d = rng.normal(0.0, 0.4, size=(100, R * G))
        prefers = rng.random(100) < 1.0 / (1.0 + np.exp(-BETA * (d @ w.reshape(-1))))
        got = particles("decay", R, G, np.where(prefers[:, None], d, -d), None, 300, 3, moves=10, concentration=None)
        medians[name] = float(np.median(np.exp(got.la)))
    assert medians["focused"] < 0.5 and medians["spread"] > 2.0


def _marks_loglik(v, marks, slip=0.1):
    """The marks' log-likelihood written out independently of the kernels: "matters" marks as a Plackett-Luce
    list with random slips, "not of interest" as exp(-n share), per draw (rows of region weights ``v``)."""
    n = v.shape[1]
    out = np.zeros(len(v))
    named = np.zeros(len(v))
    count = 0
    for r, word in marks:
        if word == "matters":
            out += np.log(slip / (n - count) + (1 - slip) * np.minimum(v[:, r] / np.maximum(1 - named, 1e-300), 1.0))
            named += v[:, r]
            count += 1
        else:
            out += np.log(slip + (1 - slip) * np.exp(-n * v[:, r]))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("with_cuts", [False, True])
def test_marks_match_importance_sampling(with_cuts):
    """Marks (two "matters" in order, one "not of interest") move the posterior as importance sampling from the
    hierarchical prior says, alone and with answers; the check has teeth: the marks move the reference."""
    from core.learning.marks import Marks

    rng = np.random.default_rng(5)
    R, G = 4, 3
    marks = [(2, "matters"), (0, "matters"), (3, "not-of-interest")]
    w_true = np.zeros((R, G))
    w_true[np.arange(R), rng.integers(G, size=R)] = [0.3, 0.1, 0.5, 0.1]
    d = rng.normal(0.0, 0.3, size=(6 if with_cuts else 0, R * G))
    cuts = d * np.sign(d @ w_true.reshape(-1))[:, None]
    w, lb, la = _hierarchical_prior_draws("decay", R, G, 400_000, rng)
    v = w.reshape(-1, R, G).sum(axis=2)
    ll_cuts = -np.logaddexp(0.0, -np.exp(lb)[:, None] * (w @ cuts.T)).sum(axis=1)
    ll = ll_cuts + _marks_loglik(v, marks)
    p = np.exp(ll - ll.max())
    p /= p.sum()
    got = particles("decay", R, G, cuts, None, 4000, 6, concentration=None, marks=Marks.of(marks))
    got_v = got.v.mean(axis=0)
    assert np.abs(got_v - p @ v).max() < 0.02
    assert abs(got.la.mean() - p @ la) < 0.15
    assert np.abs(got.weights(G).mean(0) - p @ w).max() < 0.02
    q = np.exp(ll_cuts - ll_cuts.max())
    assert np.abs(p @ v - (q / q.sum()) @ v).max() > 0.08


def test_without_marks_the_particles_are_those_of_the_answers_alone():
    """No marks, or marks on the simplex prior (which ignores them): the very particles of the cuts alone."""
    from core.learning.marks import Marks

    rng = np.random.default_rng(8)
    cuts = rng.normal(0.0, 0.3, size=(3, 12))
    plain = particles("decay", 4, 3, cuts, None, 200, 1, moves=3, concentration=None)
    none = particles("decay", 4, 3, cuts, None, 200, 1, moves=3, concentration=None, marks=Marks.of([]))
    for a, b in zip(plain, none, strict=True):
        np.testing.assert_array_equal(a, b)
    marked = Marks.of([(1, "matters")])
    s1 = particles("simplex", 12, 1, cuts, None, 200, 1, moves=3, shared=None, concentration=None)
    s2 = particles("simplex", 12, 1, cuts, None, 200, 1, moves=3, shared=None, concentration=None, marks=marked)
    np.testing.assert_array_equal(s1.v, s2.v)
    with pytest.raises(ValueError, match="region must be in 0..3"):
        particles("decay", 4, 3, cuts, None, 20, 1, marks=Marks.of([(4, "matters")]))


def test_the_cache_keeps_marked_and_unmarked_particles_apart():
    from core.learning.marks import Marks

    rng = np.random.default_rng(9)
    cuts = rng.normal(0.0, 0.3, size=(2, 12))
    cache = ParticleCache()
    plain = particles("decay", 4, 3, cuts, None, 100, 1, moves=3, concentration=None, cache=cache)
    marks = Marks.of([(0, "matters")])
    marked = particles("decay", 4, 3, cuts, None, 100, 1, moves=3, concentration=None, cache=cache, marks=marks)
    fresh = particles("decay", 4, 3, cuts, None, 100, 1, moves=3, concentration=None, marks=marks)
    np.testing.assert_array_equal(marked.v, fresh.v)
    assert not np.array_equal(marked.v, plain.v)
