"""Scenarios and simulated users shared by the learning tests."""

import numpy as np
import pytest

from core.scenario import synthetic
from core.users import USER_TYPES, design_weights


@pytest.fixture(scope="module")
def tiny():
    return [synthetic(4, robots=1, seed=s, vertices=(1, 3), budget_factor=1.6) for s in range(6)]


@pytest.fixture(scope="module")
def small():
    return synthetic(8, robots=2, seed=1)


def user_weights(sc, seed, kind="s10-uniform"):
    ut = USER_TYPES[kind]
    return design_weights(sc, ut.sigma, ut.p, np.random.default_rng(seed))
