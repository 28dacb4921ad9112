"""The paper's learners (Section IV-V): the information-gain score."""

import numpy as np

from core.learning import paper


def test_mutual_information_prefers_a_query_that_splits_the_samples():
    rng = np.random.default_rng(0)
    samples = rng.dirichlet(np.ones(2), size=300)
    a = np.array([0.0, 0.0])
    split = np.array([1.0, -1.0])  # half the samples prefer each option
    agree = np.array([1.0, 1.0])  # every sample prefers it: no information
    assert paper.mutual_information(a, split, samples) > 5 * paper.mutual_information(a, agree, samples)
    assert 0 <= paper.mutual_information(a, split, samples) <= 1
