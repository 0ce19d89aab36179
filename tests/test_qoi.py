"""Convex hull volume and area of known point sets; the CQI formula."""

import math

import numpy as np
import pytest

import warpnet
from warpnet.qoi import hull_volume_area, hulls


def cube(side):
    g = np.array(np.meshgrid(*[[0.0, side]] * 3)).reshape(3, -1).T
    rng = np.random.default_rng(0)
    return np.vstack([g, rng.uniform(0, side, (200, 3))])  # interior points must not matter


def test_cube_and_box():
    v, s = hull_volume_area(cube(2.0))
    assert v == pytest.approx(8.0, rel=1e-12) and s == pytest.approx(24.0, rel=1e-12)
    box = cube(1.0) * np.array([1.0, 2.0, 3.0]) + 5.0
    v, s = hull_volume_area(box)
    assert v == pytest.approx(6.0, rel=1e-12) and s == pytest.approx(22.0, rel=1e-12)


def test_regular_tetrahedron():
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)  # edge 2 sqrt 2
    a = 2 * math.sqrt(2)
    v, s = hull_volume_area(p)
    assert v == pytest.approx(a**3 / (6 * math.sqrt(2)), rel=1e-12)
    assert s == pytest.approx(math.sqrt(3) * a**2, rel=1e-12)


def test_flat_and_degenerate_sets():
    sq = np.array([[0, 0, 0], [3, 0, 0], [3, 2, 0], [0, 2, 0], [1, 1, 0]], float)
    # a flat net: volume 0, area both faces of the 3 x 2 rectangle; tilted the same
    assert hull_volume_area(sq) == pytest.approx((0.0, 12.0))
    rot = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    assert hull_volume_area(sq @ rot.T + 7.0) == pytest.approx((0.0, 12.0), abs=1e-9)
    assert hull_volume_area(np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2]], float)) == (0.0, 0.0)
    assert np.isnan(hull_volume_area(np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0], [0, 0, 1]]))[0])


def test_batched_hulls_match_single():
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(12, 60, 3))
    v, s = hulls(pts)
    for k in range(12):
        assert (v[k], s[k]) == hull_volume_area(pts[k])


def test_cqi_formula():
    tg = warpnet.reference().target
    assert tg.volume == pytest.approx(131.4, abs=0.05) and tg.area == pytest.approx(158.7, abs=0.05)
    assert tg.char_length == pytest.approx(1.95)
    assert warpnet.cqi(tg.volume, tg.area, 0.0, tg) == pytest.approx(0.0)
    # doubling volume and area and a q_n of L_c: 0.1 + 0.1 + 0.8
    assert warpnet.cqi(2 * tg.volume, 2 * tg.area, tg.char_length, tg) == pytest.approx(1.0)
    assert warpnet.cqi(0.0, 0.0, 0.0, tg) == pytest.approx(0.2)
