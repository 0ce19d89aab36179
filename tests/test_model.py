"""Net model builder: counts, lumped masses, anchors, initial state (MODEL.md sections 2, 3, 6)."""

import math

import numpy as np
import pytest

import warpnet
from warpnet.model import NetModel


@pytest.fixture(scope="module")
def ref():
    return NetModel(warpnet.reference())


def test_counts_and_masses(ref):
    assert ref.n_knots == 529 and ref.n_nodes == 533
    assert len(ref.links.i) == 1012 + 4
    n = 23
    assert ref.mass[n + 1] == pytest.approx(2.18e-3, rel=2e-3)  # interior: 4 half threads
    assert ref.mass[1] == pytest.approx(1.64e-3, rel=2e-3)  # edge: 3 half threads
    assert ref.net_mass == pytest.approx(1.1, rel=0.02)
    # mass is conserved by lumping: every link's mass is split between its two ends
    area = math.pi * 0.5e-3**2
    link_mass = 1390 * area * np.r_[np.ones(1012), np.full(4, 2 * math.sqrt(2))]
    assert ref.mass.sum() == pytest.approx(link_mass.sum() + 4 * 2.0, rel=1e-12)
    assert ref.knot_radius == pytest.approx(7.2e-3, rel=0.01)


def test_gather_table_is_symmetric(ref):
    for a in range(ref.n_nodes):
        for s in range(ref.nbr.shape[1]):
            b = ref.nbr[a, s]
            if b < 0:
                continue
            back = np.where(ref.nbr[b] == a)[0]
            assert len(back) == 1
            assert ref.nbr_k[b, back[0]] == ref.nbr_k[a, s] and ref.nbr_c[b, back[0]] == ref.nbr_c[a, s]
    assert (ref.nbr >= 0).sum() == 2 * len(ref.links.i)


def test_link_lanes_cover_every_link_once(ref):
    # the fused kernel evaluates each link at one end, its owner o, in one of o's two lanes s; the
    # other end p reads the force from lane s of o (its incoming lane s), and the nbr slots are in lane
    # order (own lanes, then incoming lanes) so that both kernel sets sum the same forces in one order
    assert ref.lanes_ok and ref.own_other.shape[1] == 2 and ref.nbr.shape[1] == 4
    seen = set()
    for o in range(ref.n_nodes):
        for s in range(2):
            p = ref.own_other[o, s]
            if p < 0:
                continue
            assert ref.in_src[p, s] == o
            assert ref.nbr[o, s] == p and ref.nbr[p, 2 + s] == o
            assert (ref.own_rest[o, s], ref.own_k[o, s], ref.own_c[o, s]) == (
                ref.nbr_rest[p, 2 + s], ref.nbr_k[p, 2 + s], ref.nbr_c[p, 2 + s])
            seen.add(frozenset((o, int(p))))
    assert len(seen) == len(ref.links.i) == (ref.own_other >= 0).sum() == (ref.in_src >= 0).sum()
    assert seen == {frozenset((int(a), int(b))) for a, b in zip(ref.links.i, ref.links.j, strict=True)}


def test_lanes_fail_cleanly_for_a_node_of_five_links():
    from warpnet.model import _lanes

    # a star of five links: its centre cannot own or receive more than two per lane
    assert _lanes(np.zeros(5, int), np.arange(1, 6), 6) is None
    assert _lanes(np.zeros(4, int), np.arange(1, 5), 5) is not None


def test_anchors_ring(ref):
    # corners and the knots nearest 1/3 and 2/3 of each side: 7 and 15 (0-based) for N = 23
    assert ref.anchor_index == (7, 15)
    rc = [divmod(int(a), 23) for a in ref.anchors]
    assert rc[0] == (0, 0) and rc[3] == (0, 22) and rc[6] == (22, 22) and rc[9] == (22, 0)
    perim = np.array(rc, float)
    steps = np.abs(np.diff(np.vstack([perim, perim[:1]]), axis=0)).sum(1)
    assert set(steps) == {7.0, 8.0}  # consecutive along the perimeter, none skipped


def test_initial_state(ref):
    s = 0.05
    assert np.allclose(ref.x0[:529, 2], 0) and np.allclose(ref.v0[:529], 0)
    assert ref.x0[:529, :2].max() == pytest.approx(22 * s)
    v = ref.v0[529:]
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 2.5, rtol=1e-4)
    np.testing.assert_allclose(v[:, 2], -2.0, rtol=1e-3)
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), 1.5, rtol=1e-3)
    # outward diagonals: MU1 (-,-), MU2 (+,-), MU3 (-,+), MU4 (+,+)
    np.testing.assert_array_equal(np.sign(v[:, :2]), [[-1, -1], [1, -1], [-1, 1], [1, 1]])
    # all threads slack in the packed state
    d = np.linalg.norm(ref.x0[ref.links.j] - ref.x0[ref.links.i], axis=1)
    assert np.all(d < ref.links.rest)
    assert ref.potential_energy(ref.x0) == 0.0


def test_stability_bound(ref):
    # MODEL.md: highest axial mode about 11,600 rad/s; the Gershgorin bound is above it
    assert 11_600 < ref.highest_frequency() < 2 * 11_600
