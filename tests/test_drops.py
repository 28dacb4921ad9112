"""benchmarks.drops: trajectories from results.csv rows and the drop figures, on hand-made trajectories."""

import numpy as np
import pytest

from benchmarks.drops import summary, trajectories


def _rows(method, user_type, trial, ratios):
    return [dict(method=method, user_type=user_type, trial=trial, answers=k, ratio=r) for k, r in enumerate(ratios)]


def test_drops_and_best_held_count_only_falls_of_t_curr():
    rows = (
        _rows("default", "a", 1, [0.8, 0.9, 0.85, 0.95, 0.95])  # one drop (answer 2), best held 0.95
        + _rows("default", "a", 0, [0.8, 0.8, 1.0, 0.7, 0.9])  # one drop (answer 3), best held 1.0
        + _rows("other", "a", 0, [0.8, 0.8, 0.8, 0.8, 0.8])
    )
    traj = trajectories(rows[::-1])  # row order does not matter
    assert traj["default"].shape == (2, 5)
    np.testing.assert_array_equal(traj["default"][0], [0.8, 0.8, 1.0, 0.7, 0.9])  # sorted by (type, trial)
    cur, held, drops, share = summary(traj["default"], 4)
    assert cur == pytest.approx((0.95 + 0.9) / 2) and held == pytest.approx((0.95 + 1.0) / 2)
    assert drops == 1.0 and share == 1.0
    cur, held, drops, share = summary(traj["default"], 2)
    assert cur == pytest.approx((0.85 + 1.0) / 2) and held == pytest.approx((0.9 + 1.0) / 2)
    assert drops == 0.5 and share == 0.5
    assert summary(traj["other"], 4) == pytest.approx((0.8, 0.8, 0.0, 0.0))
