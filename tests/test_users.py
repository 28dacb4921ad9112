"""Simulated users (paper Section V-A): the user design and the two answer models (deterministic and Boltzmann)."""

import numpy as np
import pytest

from core.scenario import synthetic
from core.users import (
    USER_KINDS,
    USER_TYPES,
    BoltzmannUser,
    DeterministicUser,
    accept_probability,
    decays_of,
    design_weights,
    log_accept_probability,
    region_distances,
    user_weights,
)


@pytest.fixture(scope="module")
def sc():
    return synthetic(12, robots=2, seed=4)


def test_eight_user_types():
    assert len(USER_TYPES) == 8
    assert {t.sigma for t in USER_TYPES.values()} == {0.5, 10.0}
    assert {t.p for t in USER_TYPES.values()} == {
        (1 / 3, 1 / 3, 1 / 3),
        (0.7, 0.2, 0.1),
        (0.1, 0.2, 0.7),
        (0.2, 0.7, 0.1),
    }


def test_design_shape_normalisation_and_one_decay_per_region(sc):
    for ut in USER_TYPES.values():
        w = design_weights(sc, ut.sigma, ut.p, np.random.default_rng(1))
        assert w.shape == (sc.n_features,) and np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        W = w.reshape(sc.n_regions, 3)
        assert np.all((W > 0).sum(axis=1) <= 1)


def test_design_is_seeded_and_follows_decay_probabilities(sc):
    a = design_weights(sc, 0.5, (0.7, 0.2, 0.1), np.random.default_rng(7))
    b = design_weights(sc, 0.5, (0.7, 0.2, 0.1), np.random.default_rng(7))
    assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    counts = np.bincount(
        np.concatenate([decays_of(sc, design_weights(sc, 0.5, (0.1, 0.2, 0.7), rng)) for _ in range(300)]), minlength=3
    )
    assert np.allclose(counts / counts.sum(), (0.1, 0.2, 0.7), atol=0.03)


def test_small_sigma_correlates_weight_with_distance(sc):
    d = region_distances(sc)
    assert d.max() == pytest.approx(1.0) and d.min() >= 0
    rng = np.random.default_rng(0)
    W = np.mean([design_weights(sc, 0.5, (1 / 3, 1 / 3, 1 / 3), rng).reshape(-1, 3).sum(1) for _ in range(400)], 0)
    assert np.corrcoef(W, d)[0, 1] > 0.5


def test_boltzmann_probability_formula():
    w = np.array([0.5, 0.25, 0.25])
    p1, p2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    expected = 1 / (1 + np.exp(20 * (p2 - p1) @ w))
    assert BoltzmannUser.probability(p1, p2, w) == pytest.approx(expected)
    assert BoltzmannUser.probability(p1, p1, w) == pytest.approx(0.5)
    assert BoltzmannUser.probability(p1 * 1e4, p2, w) == pytest.approx(1.0)  # no overflow


def test_log_accept_probability_is_finite_where_the_probability_underflows():
    gains = np.array([-1e4, -50.0, 0.0, 50.0, 1e4])
    logp = log_accept_probability(gains, beta=20.0)
    assert np.all(np.isfinite(logp)) and logp[0] == pytest.approx(-2e5)  # log sigmoid(x) ~ x for x << 0
    assert logp[2] == pytest.approx(np.log(0.5)) and logp[-1] == 0.0
    assert np.array_equal(accept_probability(gains, 20.0), np.exp(logp))
    assert accept_probability(-1e4) == 0.0 and accept_probability(1e4) == 1.0


def test_boltzmann_answers_match_the_probability():
    w = np.array([0.5, 0.25, 0.25])
    cur, new = np.array([0, 1.0, 0]), np.array([1.0, 0, 0])
    u = BoltzmannUser(w, beta=4.0, seed=3)
    share = np.mean([u.choose(cur, new) for _ in range(20000)])
    assert share == pytest.approx(BoltzmannUser.probability(new, cur, w, 4.0), abs=0.01)


def test_deterministic_user_prefers_higher_reward_and_ties_keep_current():
    u = DeterministicUser(np.array([0.2, 0.8]))
    assert u.choose(np.array([1.0, 0]), np.array([0, 1.0])) == 1
    assert u.choose(np.array([0, 1.0]), np.array([1.0, 0])) == 0
    assert u.choose(np.array([1.0, 1.0]), np.array([1.0, 1.0])) == 0


def test_user_kinds_start_with_the_design_types_and_name_unknown_kinds(sc):
    assert USER_KINDS[: len(USER_TYPES)] == tuple(USER_TYPES)
    assert set(USER_KINDS[len(USER_TYPES) :]) == {"focused", "dense", "two-decays"}
    w = user_weights(sc, "s10-step", np.random.default_rng(3))
    assert np.array_equal(w, design_weights(sc, 10.0, (0.7, 0.2, 0.1), np.random.default_rng(3)))
    with pytest.raises(ValueError, match="unknown user kind 'lazy'"):
        user_weights(sc, "lazy", np.random.default_rng(0))


def test_focused_scientists_value_a_handful_of_regions_each_with_its_own_decay_mix(sc):
    rng = np.random.default_rng(5)
    sizes, mixed = [], 0
    for _ in range(200):
        W = user_weights(sc, "focused", rng).reshape(sc.n_regions, 3)
        assert W.sum() == pytest.approx(1.0) and np.all(W >= 0)
        valued = W.sum(axis=1) > 0
        sizes.append(int(valued.sum()))
        mixed += int(np.all(W[valued] > 0))  # every valued region mixes all three decays
        shares = W[valued] / W[valued].sum(axis=1, keepdims=True)
        assert len({tuple(np.round(s, 9)) for s in shares}) == valued.sum()  # each its own mix
    assert set(sizes) == {2, 3, 4, 5}
    assert mixed == 200


def test_dense_users_mix_every_decay_in_every_region(sc):
    W = np.array([user_weights(sc, "dense", np.random.default_rng(s)) for s in range(300)])
    assert np.all(W > 0) and np.allclose(W.sum(axis=1), 1.0)
    assert W.mean(axis=0) == pytest.approx(np.full(sc.n_features, 1 / sc.n_features), abs=0.01)


def test_two_decay_users_split_each_region_evenly_over_two_decays(sc):
    W = user_weights(sc, "two-decays", np.random.default_rng(2)).reshape(sc.n_regions, 3)
    assert W.sum() == pytest.approx(1.0)
    for row in W:
        nz = row[row > 0]
        assert len(nz) == 2 and nz[0] == pytest.approx(nz[1])


def test_marks_name_favourites_and_regions_of_little_weight_and_slips_swap_them(sc):
    """A person's right marks: "matters" on favourites (at least twice the average share), "not of interest"
    on regions of little weight; with every mark a slip the words swap; never a region twice; a person with
    nothing left to mark stops; bad arguments are clear errors."""
    from core.users import FAVOURITE_SHARE, LOW_SHARE, choose_marks, region_weights, user_weights

    R = sc.n_regions
    for seed in range(20):
        rng = np.random.default_rng(seed)
        w = user_weights(sc, "focused", rng)
        v = region_weights(sc, w) / region_weights(sc, w).sum()
        for wrong, flip in ((0.0, False), (1.0, True)):
            marks = choose_marks(sc, w, 6, rng, wrong=wrong)
            regions = [r for r, _ in marks]
            assert len(set(regions)) == len(regions) and 1 <= len(marks) <= 6
            for r, word in marks:
                favourite, low = v[r] >= FAVOURITE_SHARE / R, v[r] <= LOW_SHARE / R
                assert favourite if (word == "matters") != flip else low, (seed, r, word, v[r])
    w = np.zeros(sc.n_features)
    w[0] = 1.0  # one favourite, every other region worth nothing
    assert len(choose_marks(sc, w, R + 5, np.random.default_rng(0))) == R
    with pytest.raises(ValueError, match="probabilities"):
        choose_marks(sc, w, 1, np.random.default_rng(0), wrong=1.5)
    with pytest.raises(ValueError, match="k must be"):
        choose_marks(sc, w, -1, np.random.default_rng(0))
