import numpy as np

from core.geography.gnomonic import Gnomonic
from core.scenario import EARTH_RADIUS_M


def _slerp(a, b, t):
    """Points on the great circle from a to b (lon/lat degrees)."""

    def vec(ll):
        lon, lat = np.radians(ll)
        return np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])

    u, v = vec(a), vec(b)
    w = np.arccos(np.clip(u @ v, -1, 1))
    p = (np.sin((1 - t)[:, None] * w) * u + np.sin(t[:, None] * w) * v) / np.sin(w)
    return np.degrees(np.c_[np.arctan2(p[:, 1], p[:, 0]), np.arcsin(p[:, 2])])


def test_inverse_undoes_forward():
    g = Gnomonic(146.5, -18.5)
    ll = np.random.default_rng(0).uniform((140, -25), (153, -11), size=(200, 2))
    assert np.allclose(g.inverse(g.forward(ll)), ll, atol=1e-9)


def test_great_circles_are_straight_lines():
    g = Gnomonic(146.5, -18.5)
    a, b = (142.0, -11.0), (152.5, -24.0)
    xy = g.forward(_slerp(a, b, np.linspace(0, 1, 50)))
    d = xy[-1] - xy[0]
    off = np.abs(d[0] * (xy[:, 1] - xy[0, 1]) - d[1] * (xy[:, 0] - xy[0, 0])) / np.hypot(*d)
    assert off.max() < 1e-3  # metres off the straight line through the ends
    # A rhumb line (straight in lon/lat) is not straight here: the test can tell the two apart.
    rhumb = g.forward(np.c_[np.linspace(a[0], b[0], 50), np.linspace(a[1], b[1], 50)])
    off_r = np.abs(d[0] * (rhumb[:, 1] - xy[0, 1]) - d[1] * (rhumb[:, 0] - xy[0, 0])) / np.hypot(*d)
    assert off_r.max() > 1000


def test_the_centre_maps_to_the_origin_at_the_earths_scale():
    g = Gnomonic(10.0, 45.0)
    assert np.allclose(g.forward(np.array([10.0, 45.0])), 0.0)
    one = g.forward(np.array([10.0, 45.001]))
    assert abs(np.hypot(*one) - EARTH_RADIUS_M * np.radians(0.001)) < 0.01
