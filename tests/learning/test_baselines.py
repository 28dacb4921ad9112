"""Richer-input baselines: fixed weights derived from the true weights."""

import numpy as np

from core.learning import baselines

from .conftest import user_weights


def test_richer_input_baselines(small):
    w_star = user_weights(small, 2)
    W = w_star.reshape(small.n_regions, 3)
    dec = baselines.baseline_weights("decay", small, w_star).reshape(-1, 3)
    assert np.array_equal(dec.argmax(1), W.argmax(1)) and np.all(dec.sum(1) == 1)
    rk = baselines.baseline_weights("ranking-decay", small, w_star).reshape(-1, 3).sum(1)
    assert sorted(rk) == list(range(1, small.n_regions + 1))
    assert rk[np.argmax(W.sum(1))] == small.n_regions
    rw = baselines.baseline_weights("reward", small, w_star).reshape(-1, 3)
    assert np.allclose(rw, W.sum(1, keepdims=True))
    assert np.array_equal(baselines.baseline_weights("reward-decay", small, w_star), w_star)
