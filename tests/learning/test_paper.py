"""The paper's learners (Section IV-V): the information-gain score, the deterministic method's fallback weights."""

import numpy as np
import pytest

from core.learning import paper
from core.learning.polytope import Polytope


def test_mutual_information_prefers_a_query_that_splits_the_samples():
    rng = np.random.default_rng(0)
    samples = rng.dirichlet(np.ones(2), size=300)
    a = np.array([0.0, 0.0])
    split = np.array([1.0, -1.0])  # half the samples prefer each option
    agree = np.array([1.0, 1.0])  # every sample prefers it: no information
    assert paper.mutual_information(a, split, samples) > 5 * paper.mutual_information(a, agree, samples)
    assert 0 <= paper.mutual_information(a, split, samples) <= 1


def test_mutual_information_is_the_entropy_of_the_answer_less_its_mean_entropy_given_the_weights():
    """Eq. 4 equals H(mean p) - mean H(p) for a two-answer query (binary entropy H), whichever option is first."""
    rng = np.random.default_rng(3)
    samples, betas = rng.dirichlet(np.ones(4), size=250), rng.uniform(2.0, 200.0, size=250)
    a, b = rng.uniform(0, 1, 4), rng.uniform(0, 1, 4)
    p = 1.0 / (1.0 + np.exp(-betas * (samples @ (a - b))))
    h = lambda q: -(q * np.log2(q) + (1 - q) * np.log2(1 - q))  # noqa: E731
    expected = h(p.mean()) - np.mean(h(np.clip(p, 1e-300, 1 - 1e-16)))
    assert paper.mutual_information(a, b, samples, betas) == pytest.approx(expected, abs=1e-9)
    assert paper.mutual_information(b, a, samples, betas) == pytest.approx(expected, abs=1e-9)


def test_the_deterministic_method_samples_only_after_the_vertex_the_midpoint_and_the_centre(monkeypatch) -> None:
    # Hit-and-run's burn-in grows as D^2: drawn for every question, it took seconds on a map of 161 regions.
    poly = Polytope(6, [[1.0, -1.0, 0.0, 0.0, 0.0, 0.0]])  # w_0 >= w_1
    vertex = poly.minimize(np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0]))
    centre, _ = poly.chebyshev_centre()
    calls: list[int] = []
    real = Polytope.sample
    monkeypatch.setattr(Polytope, "sample", lambda self, n, rng, **kw: calls.append(n) or real(self, n, rng, **kw))
    tries = paper._weights_to_try(poly, vertex, centre, np.random.default_rng(0))
    first = [next(tries) for _ in range(3)]
    assert calls == []
    np.testing.assert_allclose(first[0], vertex)
    np.testing.assert_allclose(first[1], 0.5 * (vertex + centre))
    np.testing.assert_allclose(first[2], centre)
    rest = list(tries)
    assert calls == [paper.DETERMINISTIC_SAMPLES] and len(rest) == paper.DETERMINISTIC_SAMPLES
    for w in rest:  # uniform samples of P: on the simplex and inside the cut
        assert w.sum() == pytest.approx(1.0) and np.all(w >= 0) and w[0] >= w[1] - 1e-12
