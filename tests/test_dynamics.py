"""Whole-step laws of the integrated net: momentum and energy, thrust impulse and fuel, trigger times
against the point-mass MU trajectory, pair locking."""

import math

import numpy as np
import pytest
from conftest import FAR, custom_sim, free_config, mean_scenario, parked_mus

import warpnet
from kernels import types as T


def open_net_batch(cfg, seed=0):
    """The small net spread flat and slightly stretched (1 % over l0), random velocities, MUs linked."""
    sim = warpnet.Simulator(cfg, device="cpu")
    nm = sim.model
    rng = np.random.default_rng(seed)
    n = nm.n_side
    rr, cc = np.divmod(np.arange(nm.n_knots), n)
    x = np.zeros((nm.n_nodes, 3))
    x[: nm.n_knots, 0] = cc * nm.mesh * 1.01
    x[: nm.n_knots, 1] = rr * nm.mesh * 1.01
    x[: nm.n_knots, 2] = rng.normal(0, 0.05, nm.n_knots)
    x[nm.n_knots:, :2] = x[nm.corner_knots, :2] + 1.01 * nm.mesh * warpnet.model.MU_SIGNS
    v = rng.normal(0, 1.0, (nm.n_nodes, 3))
    b = sim.batch(mean_scenario())
    b.set_state(x[None], v[None])
    return sim, b


def momenta(nm, x, v):
    m = nm.mass[:, None]
    x, v = x.astype(float), v.astype(float)
    return (m * v).sum(0), (m * np.cross(x, v)).sum(0)


def test_free_net_conserves_linear_and_angular_momentum():
    # Pairwise equal and opposite central forces (threads and their dampers): both momenta are
    # invariants, and semi-implicit Euler conserves them exactly for central forces. What remains is
    # float32 rounding: 2^-24 per update, a random walk over 57 nodes x 5000 steps ~ 1e-4 relative.
    sim, b = open_net_batch(free_config(dt=1e-4))
    nm = sim.model
    x0, v0 = (a[0] for a in b.state())
    p0, l0 = momenta(nm, x0, v0)
    b.advance(5000)
    x1, v1 = (a[0] for a in b.state())
    p1, l1 = momenta(nm, x1, v1)
    assert not np.allclose(v0, v1)  # the threads did act
    scale_p = (nm.mass[:, None] * np.abs(v0)).sum()
    scale_l = (nm.mass * np.linalg.norm(x0, axis=1) * np.linalg.norm(v0, axis=1)).sum()
    assert np.abs(p1 - p0).max() < 1e-4 * scale_p
    assert np.abs(l1 - l0).max() < 1e-4 * scale_l


def energy(nm, x, v):
    return 0.5 * np.sum(nm.mass[:, None] * v.astype(float) ** 2) + nm.potential_energy(x.astype(float))


def energy_error(dt):
    cfg = free_config(dt=dt, material={"damping_ratio": 0.0})
    sim, b = open_net_batch(cfg, seed=2)
    e0 = energy(sim.model, *(a[0] for a in b.state()))
    es = []
    steps = int(round(0.02 / dt))
    for _ in range(40):
        b.advance(steps // 40)
        es.append(energy(sim.model, *(a[0] for a in b.state())))
    es = np.array(es)
    return np.abs(es - e0).max() / e0, abs(es[-10:].mean() - es[:10].mean()) / e0


def test_undamped_energy_error_is_bounded_and_first_order():
    # Semi-implicit Euler is symplectic: energy error stays bounded (no drift) at O(omega dt).
    err1, drift1 = energy_error(2e-5)
    err2, drift2 = energy_error(1e-5)
    assert err1 < 0.1 and err2 < 0.05  # omega_max dt = 0.28 and 0.14
    assert 1.4 < err1 / err2 < 2.8  # halving dt about halves the error (first order)
    assert drift2 < 0.02


def isolated_mus(cfg, v_mu=None):
    x0 = np.vstack([[-FAR, 0, 0], np.array([[-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]], float)])
    v0 = np.zeros_like(x0)
    if v_mu is not None:
        v0[1:] = v_mu
    return custom_sim(cfg, x0=x0, v0=v0, mass=[1e-3, 2.0, 2.0, 2.0, 2.0])


def test_thrust_impulse_and_fuel():
    # t_on = 0.05 s; the MUs never reach the close plane, so t_close = t_on + 0.1 s (timeout).
    cfg = free_config(dt=1e-4, mission={"t_on": 0.05, "close_timeout": 0.1, "capture_duration": 0.05})
    sim = isolated_mus(cfg)
    scen = mean_scenario(psi_1=30.0, theta_2=40.0, F_T=11.0)
    b = sim.batch(scen)
    while not b.done():
        b.advance(100)
    res = b.results()
    x, v = b.state()
    burn = res.t_close[0] - cfg.mission.t_on
    assert abs(burn - 0.1) < 1e-9
    F = warpnet.thrust_vectors(warpnet.SPACE.to_si(scen)[:, 9:])[0]
    # impulse F t / m, exact up to float32 accumulation of 1000 identical increments
    np.testing.assert_allclose(v[0, 1:], F * burn / 2.0, rtol=2e-5, atol=1e-6)
    assert abs(res.fuel[0] - 4 * 0.0014 * burn * 11.0) < 1e-12
    assert res.status[0] & 2  # closed by timeout


def analytic_crossing(z_plane, z0, vz0, t_on, a):
    """First time the point-mass z(t) (coast until t_on, then constant acceleration -a) is below z_plane."""
    if z0 + vz0 * t_on < z_plane:
        return (z_plane - z0) / vz0
    z_on = z0 + vz0 * t_on
    s = (vz0 + math.sqrt(vz0**2 + 2 * a * (z_on - z_plane))) / a  # z_on + vz0 s - a s^2 / 2 = z_plane
    return t_on + s


def recurrence_z(dtype, a, n_steps, on_step, dt=1e-4):
    """z of each MU under the kernels' semi-implicit Euler recurrence, in the given precision."""
    a = np.asarray(a, dtype)
    dt_, one = dtype(dt), np.ones_like(a)
    z, v = 0.0 * one, -2.0 * one
    out = np.empty((n_steps + 1, len(a)), dtype)
    out[0] = z
    for n in range(n_steps):
        if n >= on_step:
            v = (v - a * dt_).astype(dtype)
        z = (z + v * dt_).astype(dtype)
        out[n + 1] = z
    return out


@pytest.mark.parametrize("trigger", ["all", "centroid"])
def test_trigger_times_match_point_mass_trajectory(trigger):
    cfg = free_config(dt=1e-4, mission={"t_on": 15.0, "close_trigger": trigger})
    sim = isolated_mus(cfg, np.array([0.0, 0.0, -2.0]))
    thetas = (35.0, 45.0, 50.0, 55.0)
    scen = mean_scenario(Z_D=-50.0, theta_1=thetas[0], theta_2=thetas[1], theta_3=thetas[2],
                         theta_4=thetas[3])
    res = sim.run(scen)
    a = 8.5 * np.cos(np.radians(thetas)) / 2.0

    def crossings(z):
        t = 1e-4 * np.arange(len(z))
        zc = z.mean(1) if trigger == "centroid" else z.max(1)
        return t[np.argmax(z.mean(1) < -44.5)], t[np.argmax((zc < -55.5) & (t >= 15.0))]

    z64 = recurrence_z(np.float64, a, 200_000, 150_000)
    z32 = recurrence_z(np.float32, a, 200_000, 150_000)
    # 1) the discrete recurrence (float64) against the closed form: first-order offset a t dt ~ 1e-3 m
    #    at ~5 m/s is under one step, plus the step-start evaluation: < 2 steps
    t_open64, t_close64 = crossings(z64)
    t_open_x = analytic_crossing(-44.5, 0.0, -2.0, 15.0, a.mean())
    t_close_x = analytic_crossing(-55.5, 0.0, -2.0, 15.0, a.min() if trigger == "all" else a.mean())
    assert abs(t_open64 - t_open_x) < 2e-4 and abs(t_close64 - t_close_x) < 2e-4
    # 2) the kernels against the same recurrence in float64: positions are Kahan-compensated; the
    #    float32 velocity still rounds its constant 3e-4 m/s increments (ulp 4.8e-7 at 5 m/s: up to
    #    0.08 % systematic over 2.5 s of thrust, < 1 cm, < 3 steps at 5 m/s)
    assert abs(res.t_open[0] - t_open64) <= 3.01e-4
    assert abs(res.t_close[0] - t_close64) <= 3.01e-4
    assert abs(res.t_end[0] - res.t_close[0] - 10.0) < 1e-9
    # 3) plain float32 accumulation (2e-4 m increments on 30-60 m coordinates, ulp 2-4e-6 m) would
    #    have been ms off: this is what the compensation buys (and why the test would catch its loss)
    t_open32, _ = crossings(z32)
    assert abs(t_open32 - t_open64) > 1e-3
    # the drift itself: 2.6 cm after 15 s (30 m) of coasting (kernels/types.py quotes this figure)
    assert 0.02 < abs(float(z32[150_000, 0]) - z64[150_000, 0]) < 0.03


def ring_batch(u_in: float, law: str = "constant_force"):
    """12 free anchors on a ring of radius 3 m moving inward at u_in; closing starts at t = 0.5 s."""
    cfg = free_config(dt=1e-4, mission={"t_on": 0.0, "close_timeout": 0.5, "capture_duration": 4.0},
                      closing={"law": law, "pull_force": 0.0})
    ang = np.radians(15.0 + 30.0 * np.arange(12))
    ring = np.column_stack([3 * np.cos(ang), 3 * np.sin(ang), np.zeros(12)])
    x0 = np.vstack([ring, parked_mus()])
    v0 = np.zeros_like(x0)
    v0[:12] = -u_in * ring / 3.0
    sim = custom_sim(cfg, x0=x0, v0=v0, mass=[1.0] * 16, anchors=np.arange(12))
    return sim, sim.batch(mean_scenario())


def test_pair_locks_below_one_metre_and_stays_locked():
    u = 0.5
    sim, b = ring_batch(u)
    # consecutive anchors 2 r sin(15 deg) apart: below 1 m once r < 0.5 / sin(15 deg)
    t_lock = (3.0 - 0.5 / math.sin(math.radians(15.0))) / u
    b.advance(int(t_lock / 1e-4) - 50)
    assert not b.world()["locked"].any()
    while not b.world()["locked"].any():
        b.advance(1)
    # the lock is set by the world update at the start of the first step with separation < 1 m
    t_first = (b.steps - 1) * 1e-4
    assert abs(t_first - t_lock) < 2e-4
    # the symmetric ring locks every pair within a few steps (float32 rounding of the 12 positions)
    first = b.steps
    while not b.world()["locked"].all():
        b.advance(1)
    assert b.steps - first <= 3
    assert np.all(b.world()["lock_rest"][0] < 1.0) and np.all(b.world()["lock_rest"][0] > 0.999)
    # now drive the pairs apart: the lock link holds them and the flag never clears
    x, v = b.state()
    b.set_state(x, -v)
    for _ in range(20):
        b.advance(100)
        assert b.world()["locked"].all()
    x, _ = b.state()
    sep = np.linalg.norm(x[0, :12] - np.roll(x[0, :12], -1, axis=0), axis=1)
    assert np.all(sep < 1.05)  # held near the lock length by the 1e4 N/m links (1 kg nodes)


def test_locks_only_during_closing():
    # closing starts at step 5000 (t = 0.5 s)
    sim, b = ring_batch(2.0)  # pairs below 1 m from t = 0.534 s: after closing started
    b.advance(5300)
    assert b.world()["phase"][0] == T.PHASE_CLOSING and not b.world()["locked"].any()
    b.advance(100)
    assert b.world()["locked"].all()
    sim, b = ring_batch(4.0)  # below 1 m from t = 0.267 s, before closing: no lock until t_close
    b.advance(5000)
    assert b.world()["phase"][0] == T.PHASE_THRUST and not b.world()["locked"].any()
    b.advance(1)  # the world update of step 5000 starts closing and locks at once
    assert b.world()["locked"].all()
