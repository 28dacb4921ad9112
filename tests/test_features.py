"""Basis functions, features and reward: closed forms and the submodularity the paper proves (Observation 1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import features as F
from core import scenario as S

GAMMAS = np.array(S.GAMMAS)


def test_basis_matches_the_sum_definition():
    for gamma in (0.0, 0.001, 0.3, 0.5, 1.0):
        for psi in range(8):
            direct = sum(gamma ** (a - 1) for a in range(1, psi + 1))
            assert F.basis(np.array(psi), [gamma])[0] == pytest.approx(direct)


def test_gamma_zero_is_an_exact_step_and_gamma_one_counts():
    psi = np.arange(5)
    assert F.basis(psi, [0.0])[:, 0].tolist() == [0, 1, 1, 1, 1]
    assert F.basis(psi, [1.0])[:, 0].tolist() == [0, 1, 2, 3, 4]


@pytest.fixture(scope="module")
def scen() -> S.Scenario:
    return S.synthetic(6, robots=2, seed=3)


def random_tours(scen: S.Scenario, rng: np.random.Generator, p: float) -> list[np.ndarray]:
    return [rng.permutation(np.flatnonzero(rng.random(scen.n_points) < p)) for _ in range(scen.n_robots)]


def test_visit_counts_count_every_robot_copy(scen):
    t = [np.array([0, 1]), np.array([0])]
    psi = F.visit_counts(scen, t)
    assert psi.sum() == 3 and psi[scen.point_region[0]] >= 2


def test_features_are_region_major(scen):
    v = int(scen.region_vertices[2][0])
    phi = F.features(scen, [np.array([v]), np.empty(0, int)])
    G = len(scen.gammas)
    assert np.allclose(phi[2 * G : 3 * G], 1.0) and np.count_nonzero(phi) == G
    assert scen.feature_labels()[2 * G] == (scen.regions[2].name, scen.gammas[0])


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_reward_is_normalised_monotone_and_submodular(seed):
    scen = S.synthetic(5, robots=2, seed=seed % 7)
    rng = np.random.default_rng(seed)
    w = rng.random(scen.n_features) * (rng.random(scen.n_features) < 0.6)
    empty = [np.empty(0, int)] * scen.n_robots
    assert float(F.features(scen, empty) @ w) == 0.0
    # A subset A of B (as vertex sets of the fleet), and one more vertex v added to both.
    big = random_tours(scen, rng, 0.6)
    small = [t[rng.random(len(t)) < 0.5] for t in big]
    k = int(rng.integers(scen.n_robots))
    free = np.setdiff1d(np.arange(scen.n_points), big[k])
    assert float(F.features(scen, big) @ w) >= float(F.features(scen, small) @ w) - 1e-12
    if free.size:
        v = int(rng.choice(free))

        def add(tours):
            return [np.append(t, v) if i == k else t for i, t in enumerate(tours)]

        gain_small = float(F.features(scen, add(small)) @ w) - float(F.features(scen, small) @ w)
        gain_big = float(F.features(scen, add(big)) @ w) - float(F.features(scen, big) @ w)
        assert gain_small >= gain_big - 1e-12 >= -1e-12


def test_gain_table_is_the_marginal_reward(scen):
    rng = np.random.default_rng(0)
    w = rng.random(scen.n_features)
    table = F.gain_table(scen, w)
    assert np.all(np.diff(table, axis=1) <= 1e-12)  # diminishing returns
    W = w.reshape(scen.n_regions, -1)
    for c in range(6):
        step = F.basis(np.full(scen.n_regions, c + 1), scen.gammas) - F.basis(np.full(scen.n_regions, c), scen.gammas)
        assert np.allclose(table[:, c], (step * W).sum(axis=1))


def test_tour_length_closes_at_the_end_depot():
    s = S.synthetic(4, robots=1, seed=0)
    t = np.array([0, 1])
    expected = s.dist[s.start_nodes[0], 0] + s.dist[0, 1] + s.dist[1, s.end_nodes[0]]
    assert F.tour_length(s, t, 0) == pytest.approx(expected)
    assert F.tour_length(s, np.empty(0, int), 0) == pytest.approx(s.dist[s.start_nodes[0], s.end_nodes[0]])
