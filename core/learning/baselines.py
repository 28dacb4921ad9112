"""Richer-input baselines (paper Section V-C): fixed weights derived from the user's true weights ``w*``, as
if the person had stated decays, a ranking or rewards instead of answering queries."""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from ..users import decays_of, region_weights


def baseline_weights(name: str, scenario: Scenario, w_star: np.ndarray) -> np.ndarray:
    """The fixed weights of a richer-input baseline: ``decay``, ``ranking-decay``, ``reward``, ``reward-decay``."""
    n, G = scenario.n_regions, len(scenario.gammas)
    region_w = region_weights(scenario, w_star)
    decay = decays_of(scenario, w_star)
    out = np.zeros((n, G))
    if name == "decay":
        out[np.arange(n), decay] = 1.0
    elif name == "ranking-decay":
        # rank 1 (largest weight) gets n, rank n gets 1; stable order so ties are deterministic
        order = np.argsort(-region_w, kind="stable")
        score = np.empty(n)
        score[order] = np.arange(n, 0, -1)
        out[np.arange(n), decay] = score
    elif name == "reward":
        out[:] = region_w[:, None]
    elif name == "reward-decay":
        out = np.asarray(w_star, dtype=float).reshape(n, G).copy()
    else:
        raise ValueError(f"unknown baseline {name!r}; choose one of {sorted(BASELINES)}")
    return out.reshape(-1)


BASELINES: tuple[str, ...] = ("decay", "ranking-decay", "reward", "reward-decay")
