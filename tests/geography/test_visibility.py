"""The water-route kernels against plain references."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from core.geography import _visibility as K


@pytest.mark.parametrize("seed", range(40))
def test_pockets_of_an_open_chain_are_its_hull_edges(seed):
    """Every edge of the hull that skips vertices of the chain bounds a pocket, also where the hull meets the
    chain out of its order (a chain that hooks back)."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, size=(12, 2))
    order = ConvexHull(xy).vertices  # counterclockwise
    edges = {tuple(sorted((int(a), int(b)))) for a, b in zip(order, np.roll(order, -1), strict=True)}
    want = {(lo, hi) for lo, hi in edges if hi - lo >= 2}
    first, last = K.pockets(xy[:, 0].copy(), xy[:, 1].copy(), len(xy), len(xy), False)
    got = set(zip(first.tolist(), last.tolist(), strict=True))
    assert want <= got
    # Whatever else is returned joins two hull vertices with others of the chain between them.
    assert all(int(f) in order and int(g) in order and g - f >= 2 for f, g in got)


def test_pockets_of_a_closed_ring_wrap_past_its_start():
    """A square ring with a notch in one side, the ring starting inside the notch: the pocket between the side's
    two corners runs past the ring's end."""
    ring = np.array([(0.0, 0.0), (10, 0), (10, 10), (0, 10), (0, 6), (3, 5), (0, 4)])
    ring = np.roll(ring, -5, axis=0)  # start inside the notch, at (3, 5)
    first, last = K.pockets(ring[:, 0].copy(), ring[:, 1].copy(), len(ring), len(ring), True)
    pockets = set(zip(first.tolist(), last.tolist(), strict=True))
    n = len(ring)
    notch = [(f, g) for f, g in pockets if any((f + k) % n == 0 for k in range(1, g - f))]
    assert notch == [(5, n + 2)]  # from (0, 10) past (0, 6), (3, 5) and (0, 4) to (0, 0)
