"""Scenarios: distances, the budget rule, fleets, read-only arrays and the synthetic generator."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from core import scenario as S
from core.scenario import ScenarioError


def test_haversine_matches_known_distances():
    # One degree of latitude on the mean-radius sphere, and the equator quarter.
    assert S.haversine(np.array([0.0, 0.0]), np.array([0.0, 1.0])) == pytest.approx(np.pi * S.EARTH_RADIUS_M / 180)
    assert S.haversine(np.array([0.0, 0.0]), np.array([90.0, 0.0])) == pytest.approx(np.pi * S.EARTH_RADIUS_M / 2)


def test_distance_matrix_is_symmetric_metric():
    s = S.synthetic(8, robots=2, seed=1)
    d = s.dist
    assert np.allclose(d, d.T) and np.allclose(np.diag(d), 0)
    # Triangle inequality on all triples.
    assert np.all(d[:, None, :] <= d[:, :, None] + d[None, :, :] + 1e-9)


def test_budget_rule_is_a_factor_of_the_furthest_vertex():
    s = S.synthetic(10, robots=3, seed=2)
    far = s.dist[s.start_nodes[0], : s.n_points].max()
    assert np.allclose(s.budgets, 2 * far)
    assert np.allclose(s.with_budget_factor(1.0).budgets, far)


def test_fleet_changes_and_heterogeneous_access():
    s = S.synthetic(5, robots=2, seed=0)
    access = np.zeros((3, s.n_points), dtype=bool)
    access[0, ::2] = True
    access[1, 1::2] = True
    access[2] = True
    h = s.with_fleet(3, [10.0, 20.0, 30.0], access)
    assert h.n_robots == 3 and h.budgets.tolist() == [10.0, 20.0, 30.0]
    assert h.access.sum(axis=1).tolist() == [len(range(0, s.n_points, 2)), len(range(1, s.n_points, 2)), s.n_points]
    with pytest.raises(ScenarioError, match="budgets"):
        s.with_fleet(2, [1.0, 2.0, 3.0])
    with pytest.raises(ScenarioError, match="robots"):
        s.with_fleet(0)


def test_scenario_arrays_are_read_only():
    s = S.synthetic(3, robots=1)
    with pytest.raises(ValueError):
        s.points[0, 0] = 1.0


def test_an_unpickled_scenario_is_read_only_and_plans_with_the_compiled_kernels_already_there():
    # The app's prefetch process gets its scenarios pickled, with every job; writeable arrays there
    # made numba compile every planning kernel again (its machine code is per read-only flag).
    from core.planning import ils, plan

    s = S.synthetic(6, robots=2, seed=3)
    _ = s.dist, s.nodes  # cached arrays travel with the scenario
    w = np.linspace(1.0, 2.0, s.n_features)
    before = plan.solve(s, w, "ils", iterations=5)
    compiled = len(ils.iterate.signatures)
    copy = pickle.loads(pickle.dumps(s))
    arrays = {k: v for k, v in vars(copy).items() if isinstance(v, np.ndarray)}
    assert {"points", "dist", "nodes"} <= set(arrays)
    assert not any(a.flags.writeable for a in arrays.values())
    after = plan.solve(copy, w, "ils", iterations=5)
    assert len(ils.iterate.signatures) == compiled  # no second specialisation compiled
    assert [t.tolist() for t in after.tours] == [t.tolist() for t in before.tours]


def test_synthetic_generator_shape_and_geographic_variant():
    s = S.synthetic(20, robots=4, seed=5)
    counts = np.bincount(s.point_region, minlength=20)
    assert s.n_regions == 20 and s.n_robots == 4 and np.all((counts >= 1) & (counts <= 5))
    g = S.synthetic(20, robots=4, seed=5, geographic=True)
    assert g.geographic
    # The geographic layout is the planar one in km around the centre: same geometry, metres.
    assert np.allclose(g.dist / 1000, s.dist, rtol=0.01, atol=0.05)


def test_node_numbering_shares_a_node_between_robots_at_one_point():
    """Locations, then the distinct starts, then the distinct ends: a single depot is nodes L and L + 1 for any
    fleet, and robots sharing a start share its node."""
    pts = np.array([[1.0, 0.0], [2.0, 1.0], [0.0, 2.0]])
    one = S.build("one", [S.Region("a")], pts, [0, 0, 0], [0.0, 0.0], robots=3, budget=10.0, geographic=False)
    assert one.start_nodes.tolist() == [3, 3, 3] and one.end_nodes.tolist() == [4, 4, 4] and one.n_nodes == 5
    starts = [[0.0, 0.0], [5.0, 5.0], [0.0, 0.0]]
    ends = [[9.0, 9.0], [5.0, 5.0], [5.0, 5.0]]
    mixed = S.build("mixed", [S.Region("a")], pts, [0, 0, 0], starts, end=ends, robots=3, budget=30.0, geographic=False)
    assert mixed.start_nodes.tolist() == [3, 4, 3] and mixed.end_nodes.tolist() == [5, 6, 6]
    assert mixed.n_nodes == 7 and mixed.dist.shape == (7, 7)
    assert mixed.nodes[mixed.start_nodes].tolist() == starts and mixed.nodes[mixed.end_nodes].tolist() == ends
    # each robot's budget rule from its own start
    far = mixed.with_budget_factor(2.0).budgets
    assert far.tolist() == pytest.approx([2 * np.hypot(2, 1), 2 * np.hypot(4, 5), 2 * np.hypot(2, 1)])


def test_a_fleet_with_its_own_starts_keeps_its_size():
    pts = np.array([[1.0, 0.0], [2.0, 1.0]])
    mixed = S.build("m", [S.Region("a")], pts, [0, 0], [[0.0, 0.0], [3.0, 3.0]], robots=2, geographic=False)
    assert mixed.with_fleet(2, [5.0, 6.0]).starts.tolist() == [[0.0, 0.0], [3.0, 3.0]]
    with pytest.raises(ScenarioError, match="each of its 2 robots: plan it with 2 robots, not 3"):
        mixed.with_fleet(3)
    with pytest.raises(ScenarioError, match="one pair for each of the 2 robots"):
        S.build("m", [S.Region("a")], pts, [0, 0], [[0.0, 0.0]] * 3, robots=2, geographic=False)
