"""Random GTOP instances for the planning tests."""

from __future__ import annotations

import numpy as np

from core import scenario as S


def random_instance(
    seed: int,
    *,
    n_points: int = 7,
    robots: int = 2,
    distinct_end: bool = True,
    hetero: bool = True,
    n_regions: int = 3,
    budget: tuple[float, float] = (12.0, 30.0),
    gammas: tuple[float, ...] = S.GAMMAS,
    per_robot: bool = False,
) -> tuple[S.Scenario, np.ndarray]:
    """A planar instance: random locations and regions, budgets, access sets (75 % of the locations per
    robot when ``hetero``), start and end (with ``per_robot`` one of each per robot: a mixed fleet), and sparse
    random weights."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 10, size=(n_points, 2))
    region = np.concatenate([np.arange(n_regions), rng.integers(0, n_regions, n_points - n_regions)])
    access = rng.uniform(size=(robots, n_points)) < 0.75 if hetero else None
    start = rng.uniform(0, 10, 2)
    end = rng.uniform(0, 10, 2) if distinct_end else start
    if per_robot:  # drawn after the rest, so the instances without it stay what they were
        start = rng.uniform(0, 10, (robots, 2))
        end = rng.uniform(0, 10, (robots, 2)) if distinct_end else start
    scen = S.build(
        f"random-{seed}",
        [S.Region(f"r{i}") for i in range(n_regions)],
        pts,
        region,
        start,
        end=end,
        robots=robots,
        budget=list(rng.uniform(*budget, robots)),
        access=access,
        geographic=False,
        gammas=gammas,
    )
    w = rng.uniform(0, 1, scen.n_features) * (rng.uniform(size=scen.n_features) < 0.7)
    return scen, w
