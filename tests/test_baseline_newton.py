"""The optional Newton baseline (benchmarks/baselines/newton_net.py): model parity and momentum.

Skipped when ``newton`` is not installed (``pip install --no-deps newton==1.8.0``).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("newton")

import warpnet  # noqa: E402
from benchmarks.baselines import newton_net  # noqa: E402
from warpnet.controllers import thrust_vectors  # noqa: E402
from warpnet.model import NetModel  # noqa: E402

N_WORLDS, N_STEPS = 2, 300
TOL_X, TOL_V = 2e-5, 5e-5  # m, m/s: float32 sums over 53 nodes, 300 steps


@pytest.fixture(scope="module")
def cfg():
    return warpnet.reference().replace(net={"n_side": 7, "side_length": 6.0})


@pytest.fixture(scope="module")
def scen():
    s = newton_net.scenarios(N_WORLDS)
    s[:, 2] = -60.0  # target far below: no contact in the window
    return s


def test_springs_and_masses_match_warpnet(cfg, scen):
    nm = NetModel(cfg)
    net = newton_net.build(N_WORLDS, "cpu", cfg=cfg, scen=scen)
    L = nm.links
    assert net.model.world_count == N_WORLDS
    assert net.model.particle_count == N_WORLDS * nm.n_nodes == N_WORLDS * (49 + 4)
    assert net.model.spring_count == N_WORLDS * len(L.i) == N_WORLDS * (2 * 7 * 6 + 4)
    sp = net.springs()
    for w in range(N_WORLDS):
        np.testing.assert_array_equal(sp["i"][w], L.i)
        np.testing.assert_array_equal(sp["j"][w], L.j)
        np.testing.assert_allclose(sp["rest"][w], L.rest, rtol=1e-6)
        np.testing.assert_allclose(sp["k"][w], L.k, rtol=1e-6)
        np.testing.assert_allclose(sp["c"][w], L.c, rtol=1e-6)
    np.testing.assert_allclose(net.masses(), np.tile(nm.mass, (N_WORLDS, 1)), rtol=1e-6)
    np.testing.assert_allclose(net.model.particle_radius.numpy()[: nm.n_nodes], nm.radius, rtol=1e-6)
    # one kinematic cylinder per world, at the scenario's target position
    assert net.model.body_count == N_WORLDS and net.model.shape_count == N_WORLDS
    np.testing.assert_allclose(net.state_0.body_q.numpy()[:, :3], scen[:, :3], rtol=1e-6)


def test_free_flight_com_closed_form_packed(cfg, scen):
    """Packed state, ejected MUs, no thrust: COM velocity constant (internal forces cancel)."""
    net = newton_net.build(N_WORLDS, "cpu", cfg=cfg, scen=scen, initial="packed", thrust=False)
    x0, v0 = net.state()
    np.testing.assert_allclose(x0[0], net.net.x0, atol=1e-6)
    np.testing.assert_allclose(v0[0], net.net.v0, atol=1e-6)
    net.advance(N_STEPS)
    x, v = net.state()
    assert np.isfinite(x).all() and np.isfinite(v).all()
    # Newton's springs push: the packed net blows open (warpnet's tension-only threads do not)
    assert np.linalg.norm(v, axis=-1).max() > 50.0
    X, V = newton_net.closed_form_com(net.net, N_STEPS)
    xc, vc = net.com()
    assert np.abs(xc - X).max() < TOL_X
    assert np.abs(vc - V).max() < TOL_V
    assert abs(V[2]) > 0.1  # the check is not vacuous: the MUs carry momentum along -k


def test_thrust_com_closed_form_flat(cfg, scen):
    """Flat net, thrust on every MU: COM follows the constant-acceleration discrete closed form."""
    net = newton_net.build(N_WORLDS, "cpu", cfg=cfg, scen=scen, initial="flat", thrust=True)
    x0, v0 = net.state()
    net.advance(N_STEPS)
    ftot = thrust_vectors(warpnet.SPACE.to_si(scen)[:, 9:18]).sum(1)
    assert np.abs(ftot).max() > 1.0
    X, V = newton_net.closed_form_com(net.net, N_STEPS, ftot, x0[0].astype(float), v0[0].astype(float))
    xc, vc = net.com()
    assert np.abs(xc - X).max() < TOL_X
    assert np.abs(vc - V).max() < TOL_V
    # and not the force-free motion
    X0, _ = newton_net.closed_form_com(net.net, N_STEPS, None, x0[0].astype(float), v0[0].astype(float))
    assert np.abs(xc - X0).max() > 10 * TOL_X


def test_target_spins_and_stays_put(cfg, scen):
    net = newton_net.build(1, "cpu", cfg=cfg, scen=scen[:1])
    q0 = net.state_0.body_q.numpy()[0].copy()
    W = net.state_0.body_qd.numpy()[0, 3:]
    net.advance(100)
    q1 = net.state_0.body_q.numpy()[0]
    np.testing.assert_allclose(q1[:3], q0[:3], atol=1e-6)
    # rotation angle between the two orientations = |W| t
    dot = abs(float(np.dot(q0[3:], q1[3:])))
    angle = 2.0 * np.arccos(min(1.0, dot))
    assert angle == pytest.approx(np.linalg.norm(W) * 100 * cfg.integrator.dt, rel=1e-2)


def test_cylinder_contact_stops_knots(cfg):
    """A net falling at 3 m/s onto the cap of an upright cylinder under its centre: the knots above
    the cap do not pass through it (they bounce: damping ratio 0.106), the corners fly on."""
    net = newton_net.build(1, "cpu", cfg=cfg, thrust=False, spin=False)
    cap_top = -0.5
    pose = np.array([[3.0, 3.0, cap_top - 0.5 * cfg.target.length, 0.0, 0.0, 0.0, 1.0]], np.float32)
    net.state_0.body_q.assign(pose)
    net.state_1.body_q.assign(pose)
    x, v = net.state()
    v[:] = (0.0, 0.0, -3.0)
    net.state_0.particle_qd.assign(v.reshape(-1, 3))
    net.advance(3000)  # 0.3 s: free fall alone would reach z = -0.9 m
    x, v = net.state()
    centre, corner = 3 * 7 + 3, 0
    assert x[0, centre, 2] > cap_top - 0.01
    assert x[0, corner, 2] < -0.85
    assert np.isfinite(x).all() and np.linalg.norm(v, axis=-1).max() < 10.0


def test_com_matches_warpnet_simulator(cfg, scen):
    """warpnet's simulator from the same packed state: the same COM trajectory."""
    n = newton_net.build(N_WORLDS, "cpu", cfg=cfg, scen=scen, initial="packed", thrust=False)
    n.advance(N_STEPS)
    xn, _ = n.com()
    b = warpnet.Simulator(cfg, device="cpu").batch(scen)
    b.advance(N_STEPS)
    xw, vw = b.state()
    m = n.net.mass[None, :, None]
    xw_c = (m * xw).sum(1) / m.sum()
    assert np.abs(xn - xw_c).max() < 2 * TOL_X


def test_run_newton_reports_rate(cfg):
    r = newton_net.run_newton(1, 20, "cpu", repeats=2, cfg=cfg)
    assert r.finite and r.knot_steps_per_s > 0 and len(r.rates) == 2
    assert float(r) == r.knot_steps_per_s
