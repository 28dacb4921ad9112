"""'About the same' answers: the tie model, the two cuts every learner reads, and simulated users who tie."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import learning
from core.features import features
from core.learning.polytope import Polytope
from core.users import SAME, BoltzmannUser, DeterministicUser, accept_probability, answer_probabilities

from .conftest import user_weights

LEARNERS = sorted(learning.GENERATORS)


@given(
    gain=st.floats(-5, 5, allow_nan=False),
    beta=st.floats(0.5, 200, allow_nan=False),
    band=st.floats(0, 1, allow_nan=False),
)
def test_tie_model_sums_to_one_and_is_two_boltzmann_terms(gain, beta, band):
    p = answer_probabilities(gain, beta, band)
    assert np.all(p >= 0) and p.sum() == pytest.approx(1.0, abs=1e-12)
    # the product form the learners use: P(same) = sig(b (e + g)) sig(b (e - g)) (1 - exp(-2 b e))
    two_cuts = accept_probability(band + gain, beta) * accept_probability(band - gain, beta)
    assert p[2] == pytest.approx(float(two_cuts * -np.expm1(-2 * beta * band)), abs=1e-12)


def test_tie_model_without_a_band_is_the_boltzmann_choice():
    g = np.linspace(-0.3, 0.3, 13)
    p = answer_probabilities(g, 20.0, 0.0)
    assert np.allclose(p[0], accept_probability(g)) and np.allclose(p[2], 0.0)


def test_simulated_users_answer_same_within_their_band():
    w = np.array([0.4, 0.4, 0.2])
    a, b, c = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    det = DeterministicUser(w, band=0.05)
    assert det.choose(a, b) == SAME  # rewards 0.4 and 0.4
    assert det.choose(a, c) == 0 and det.choose(c, a) == 1
    assert DeterministicUser(w).choose(a, b) == 0  # no band: forced choice, ties to T_curr
    # the noisy user's answers follow the tie model; without a band it never says "same"
    picks = [BoltzmannUser(w, seed=s, band=0.05).choose(a, b) for s in range(400)]
    assert 0.38 < picks.count(SAME) / 400 < 0.54  # P(same) at gain 0, beta 20, band 0.05: 0.462
    assert SAME not in [BoltzmannUser(w, seed=s).choose(a, b) for s in range(100)]


def test_same_keeps_t_curr_and_adds_the_two_band_cuts(small):
    state = learning.start(small, "random-uniform", seed=0, solver="greedy")
    q = learning.propose(small, state)
    tie = learning.record(small, state, q, SAME)
    d = features(small, q.new) - features(small, q.current)
    assert tie.current == state.current and tie.step == state.step + 1 and tie.answers[-1]["choice"] == SAME
    assert len(tie.cuts) == 2
    cuts = np.asarray(tie.cuts)
    assert np.allclose(cuts[0] + cuts[1], 2 * learning.TIE_BAND)
    # on the simplex the two cuts say |d . w| <= band
    w = np.random.default_rng(0).dirichlet(np.ones(small.n_features), size=2000)
    inside = np.all(w @ cuts.T >= 0, axis=1)
    assert np.array_equal(inside, np.abs(w @ d) <= learning.TIE_BAND)


@pytest.mark.parametrize("method", LEARNERS)
def test_every_learner_takes_same_answers(small, method):
    """Every registered learner proposes after "same" answers and never asks a pair called "same" again."""
    w_star = user_weights(small, 2)
    user = DeterministicUser(w_star, band=10.0)  # everything is "about the same" to this user
    state = learning.start(small, method, seed=3, solver="greedy")
    asked = []
    for _ in range(4):
        q = learning.propose(small, state)
        if q.converged:
            break
        assert not any(np.allclose(q.phi_new, p) for p in asked)
        asked.append(q.phi_new)
        state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
        w = learning.estimate(small, state)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    assert state.step >= 1 and all(a["choice"] == SAME for a in state.answers)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), band=st.sampled_from([0.0, 0.01, learning.TIE_BAND]))
def test_the_tie_rule_never_removes_a_deterministic_tie_users_weights(small, seed, band):
    """A deterministic user who says "same" within a band no wider than the learners' keeps its true weights
    inside every cut of the deterministic method (and of the default learner, whose cuts are the same)."""
    w_star = user_weights(small, seed)
    user = DeterministicUser(w_star, band=band)
    for method in ("max-regret-deterministic", "default"):
        state = learning.start(small, method, seed=seed, solver="greedy")
        for _ in range(6 if method == "default" else 10):
            q = learning.propose(small, state)
            if q.converged:
                break
            state = learning.record(small, state, q, user.choose(q.phi_current, q.phi_new))
            assert Polytope(small.n_features, state.cuts).contains(w_star)
