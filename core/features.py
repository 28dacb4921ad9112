"""Submodular basis functions, features and reward (paper Section III).

For region ``i`` visited ``psi_i`` times and decay ``gamma_j``::

    r_ij(T) = sum_{a=1..psi_i} gamma_j ** (a - 1) = (1 - gamma_j ** psi_i) / (1 - gamma_j)   (psi_i for gamma_j = 1)

The feature vector ``phi(T)`` stacks all ``r_ij`` region-major (index ``i * |Gamma| + j``), and the reward is
``R(T, w) = phi(T) . w``. A tour set is a sequence of integer arrays, one per robot, of location indices in
visiting order (the depots are implicit).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .scenario import Scenario

Tours = Sequence[np.ndarray]


def visit_counts(scenario: Scenario, tours: Tours) -> np.ndarray:
    """``psi``: how many visited vertices of all tours lie in each region."""
    if len(tours) == 0:
        return np.zeros(scenario.n_regions, dtype=np.int64)
    idx = np.concatenate([np.asarray(t, dtype=np.int64).reshape(-1) for t in tours])
    return np.bincount(scenario.point_region[idx], minlength=scenario.n_regions)


def basis(psi: np.ndarray, gammas: Sequence[float]) -> np.ndarray:
    """``r_ij`` for visit counts ``psi`` (any shape ``S``) and decays ``gammas``: shape ``S + (|Gamma|,)``."""
    psi = np.asarray(psi, dtype=float)[..., None]
    g = np.asarray(gammas, dtype=float)
    modular = g == 1.0
    # (1 - g^psi) / (1 - g) for g < 1; numpy's 0.0 ** 0 == 1 makes g = 0 an exact step function.
    safe = np.where(modular, 0.5, g)
    geometric = (1.0 - safe**psi) / (1.0 - safe)
    return np.where(modular, psi, geometric)


def features(scenario: Scenario, tours: Tours) -> np.ndarray:
    """``phi(T)``, length ``n * |Gamma|``."""
    return basis(visit_counts(scenario, tours), scenario.gammas).reshape(-1)


def gain_table(scenario: Scenario, w: np.ndarray, max_count: int | None = None) -> np.ndarray:
    """Marginal reward of a region's next visit: ``gain[i, c] = sum_j w_ij * gamma_j ** c``.

    ``gain[i, c]`` is the reward added by the ``(c + 1)``-th visit of region ``i``. Because every
    ``gamma_j <= 1`` and ``w >= 0`` the rows are non-increasing: this is the diminishing return that makes
    ``R`` submodular, and it is all a planner needs to evaluate insertions in O(1).
    Columns run to ``max_count`` (default: the most visits any region can receive) plus one zero column.
    """
    w = np.asarray(w, dtype=float).reshape(scenario.n_regions, len(scenario.gammas))
    if max_count is None:
        per_region = np.bincount(scenario.point_region, minlength=scenario.n_regions)
        max_count = int(per_region.max()) * scenario.n_robots
    c = np.arange(max_count + 1, dtype=float)
    g = np.asarray(scenario.gammas, dtype=float)
    table = w @ (g[:, None] ** c[None, :])  # (n, max_count + 1)
    return np.hstack([table, np.zeros((scenario.n_regions, 1))])


def tour_length(scenario: Scenario, tour: np.ndarray, robot: int) -> float:
    """Length of robot ``robot``'s tour: its start -> ``tour`` -> its end, in the scenario's distance unit."""
    ends = [scenario.start_nodes[robot]], np.asarray(tour, dtype=np.int64), [scenario.end_nodes[robot]]
    nodes = np.concatenate(ends)
    return float(scenario.dist[nodes[:-1], nodes[1:]].sum())


def tour_lengths(scenario: Scenario, tours: Tours) -> np.ndarray:
    """The length of every robot's tour (tour ``k`` is robot ``k``'s)."""
    return np.array([tour_length(scenario, t, k) for k, t in enumerate(tours)])
