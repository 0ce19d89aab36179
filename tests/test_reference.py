"""Tests of the independent float64 reference model (benchmarks/baselines/reference.py).

Fast (small 7 x 7 net, short horizons, one CPU core).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.baselines import reference as ref  # noqa: E402

config = ref._config
params = ref._params


def _mean_scenario(**over: float) -> np.ndarray:
    row = params.SPACE.mean.copy()
    for k, v in over.items():
        row[params.SPACE.index(k)] = v
    return row


def _start(model: ref.NetModel, x: np.ndarray, v: np.ndarray) -> dict:
    return {"t": 0.0, "n": 0, "x": x, "v": v, "q": model.q0, "w": model.w0,
            "phase_state": ref.PhaseState(), "t_open": math.nan, "close_timeout": False}


def _free_flight_cfg(damping: float | None = None, t_on: float = 100.0):
    cfg = config.small()
    groups = {"contact": {"enabled": False}, "tether": {"enabled": False},
              "mission": {"t_on": t_on, "close_timeout": 100.0, "capture_duration": 100.0}}
    if damping is not None:
        groups["material"] = {"damping_ratio": damping}
    return cfg.replace(**groups)


# ----------------------------------------------------------------------------------------------------
def test_topology_and_masses():
    cfg = config.reference()
    m = ref.NetModel(cfg, params.SPACE.mean)
    assert m.n_nodes == 533 and m.n_links == 1012 + 4 + 1 + 24
    l0, area, rho = 1.0, math.pi * 0.25e-6, 1390.0
    interior = m.mass[5 * 23 + 5]
    assert interior == pytest.approx(2 * rho * area * l0, rel=1e-12)  # 2.18 g
    assert m.mass[5] == pytest.approx(1.5 * rho * area * l0, rel=1e-12)  # edge 1.64 g
    assert m.knot_radius == pytest.approx(7.2e-3, abs=1e-4)
    # anchors: a1 = 7, a2 = 15 for N = 23, ordered around the perimeter
    assert list(m.anchors[:4]) == [0, 7, 15, 22]
    assert list(m.anchors[4:6]) == [7 * 23 + 22, 15 * 23 + 22]
    # MU ejection: 1.5 m/s outward, 2.0 m/s along -k
    v_mu = m.v0[m.mu_idx]
    assert np.allclose(np.hypot(v_mu[:, 0], v_mu[:, 1]), 1.5, atol=1e-4)
    assert np.allclose(v_mu[:, 2], -2.0, atol=1e-4)
    assert np.allclose(m.x0[m.mu_idx[3]] - m.x0[22 * 23 + 22], [0.05, 0.05, 0.0])


def test_cqi_of_known_point_sets():
    cube = np.array([[x, y, z] for x in (0, 2) for y in (0, 2) for z in (0, 2)], dtype=float)
    cube = np.concatenate([cube, np.random.default_rng(0).uniform(0.1, 1.9, (50, 3))])
    vol, area, flat = ref.hull_volume_area(cube)
    assert vol == pytest.approx(8.0, rel=1e-12) and area == pytest.approx(24.0, rel=1e-12) and not flat
    # a flat, tilted 2 x 3 rectangle: V = 0, S = twice its area
    u, w = np.array([1.0, 1.0, 0.0]) / math.sqrt(2), np.array([0.0, 0.0, 1.0])
    g = np.random.default_rng(1).uniform(0, 1, (40, 2)) * [2, 3]
    rect = np.concatenate([np.array([[0, 0], [2, 0], [0, 3], [2, 3]]), g]) @ np.stack([u, w])
    vol, area, flat = ref.hull_volume_area(rect + 5.0)
    assert flat and vol == 0.0 and area == pytest.approx(12.0, rel=1e-12)
    # CQI formula on the cube with unit masses, target at the cube centre
    cfg = config.reference()
    c = ref.compute_cqi(cfg, cube[:8], np.ones(8), np.array([1.0, 1.0, 1.0]), locked=11)
    r, length = 1.95, 11.0
    v_d, s_d = math.pi * r * r * length, 2 * math.pi * r * length + 2 * math.pi * r * r
    assert c["q_n"] == pytest.approx(0.0, abs=1e-14)
    assert c["cqi"] == pytest.approx(0.1 * abs(8 - v_d) / v_d + 0.1 * abs(24 - s_d) / s_d, rel=1e-12)
    assert c["success"]
    c = ref.compute_cqi(cfg, cube[:8], np.ones(8), np.array([1.0, 1.0, 1.0 + 7.0]), locked=12)
    assert c["q_n"] == pytest.approx(7.0) and not c["success"]  # 0.8 * 7 / 1.95 > 2.5


def test_target_rk4_matches_closed_form():
    i_t, i_a = 9000 * (3 * 1.95**2 + 11.0**2) / 12, 0.5 * 9000 * 1.95**2
    q0 = ref.euler321_to_quat(math.radians(40.0), math.radians(-70.0), math.radians(130.0))
    w0 = np.radians([10.0, -7.0, 30.0])
    dt, n = 1e-3, 35_000
    qs, ws = ref.target_rotation_rk4(q0, w0, (i_t, i_t, i_a), dt, n)
    r0 = ref.quat_to_rotmat(q0)
    for k in (1000, 17_321, n):
        r_exact, w_exact = ref.torque_free_axisymmetric(r0, w0, i_t, i_a, k * dt)
        assert np.abs(ref.quat_to_rotmat(qs[k]) - r_exact).max() < 1e-10
        assert np.abs(ws[k] - w_exact).max() < 1e-12
    assert np.allclose(np.linalg.norm(qs, axis=1), 1.0, atol=1e-15)
    # 3-2-1 convention: R0 = Rz(yaw) Ry(pitch) Rx(roll)
    a, b, c = 0.3, -0.4, 1.1
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    assert np.allclose(ref.quat_to_rotmat(ref.euler321_to_quat(a, b, c)), rz @ ry @ rx, atol=1e-14)


def test_thrust_impulse_on_isolated_mu():
    # t_on = 0, corner threads still slack for the first 0.3 s: each MU is a free body under F
    cfg = _free_flight_cfg(t_on=0.0)
    scen = _mean_scenario(psi_1=30.0, psi_2=-120.0, theta_3=35.0, F_T=11.0)
    model = ref.NetModel(cfg, scen)
    dt = 1e-4
    r = ref.simulate_fixed_step(cfg, scen, dt=dt, t_end=0.3, model=model)
    t = r["n_steps"] * dt
    assert r["truncated"] and t == pytest.approx(0.3)
    m_mu = model.mass[model.mu_idx][:, None]
    v_exp = model.v0[model.mu_idx] + model.thrust * t / m_mu
    assert np.abs(r["v_final"][model.mu_idx] - v_exp).max() < 1e-11
    assert np.allclose(np.linalg.norm(model.thrust, axis=1), 11.0)
    # the knots have not moved: the corner threads are slack
    assert np.abs(r["v_final"][: model.n_knots]).max() == 0.0
    dist = np.linalg.norm(r["x_final"][model.mu_idx] - r["x_final"][model.corner_knots], axis=1)
    assert np.all(dist < math.sqrt(2) * model.l0)
    assert r["fuel"] == pytest.approx(4 * 0.0014 * 0.3 * 11.0, rel=1e-3)


def _energy_series(cfg, dt: float, horizon: float = 1.6) -> tuple[np.ndarray, np.ndarray]:
    """Mechanical energy E(x_n, v_n) and the symplectic-Euler modified energy E + dt/2 sum v.F, sampled
    every 2 ms of free flight (the threads go taut at about 0.9 s)."""
    scen = params.SPACE.mean
    model = ref.NetModel(cfg, scen)
    times = np.arange(0.0, horizon, 0.002)
    r = ref.simulate_fixed_step(cfg, scen, dt=dt, t_end=horizon, snapshot_times=times, model=model)
    ps = ref.PhaseState()
    e, e_mod = [], []
    for snap in r["snapshots"]:
        y = np.concatenate([snap["x"], snap["v"]], axis=1)
        en = model.mechanical_energy(y, ps)
        f = model.forces(y, snap["t"], ps, None, None, dt)
        e.append(en)
        e_mod.append(en + 0.5 * dt * float(np.sum(snap["v"] * f)))
    return np.array(e), np.array(e_mod)


def _fluct(e: np.ndarray) -> float:
    return float(np.abs(e - e[0]).max() / e[0])


def test_energy_error_is_first_order_without_damping():
    """Symplectic Euler (v first, then x) conserves the modified energy E + dt/2 sum v.F to O(dt^2), so
    E(x_n, v_n) itself fluctuates by O(dt) (v_n is in effect the half-step velocity), without drift.

    The order is checked on the net with E/100 (highest mode about 1,160 rad/s, omega dt = 0.23 at 2e-4 s)
    where the asymptotic regime is reached; at the real stiffness omega dt = 1.2 at 1e-4 s is outside it
    (there only a bound is checked)."""
    soft = _free_flight_cfg(damping=0.0).replace(material={"damping_ratio": 0.0, "youngs_modulus": 7e8})
    e1, m1 = _energy_series(soft, 2e-4)
    e2, m2 = _energy_series(soft, 1e-4)
    f1, f2 = _fluct(e1), _fluct(e2)
    g1, g2 = _fluct(m1), _fluct(m2)
    assert f1 < 1e-3, f1
    assert 1.7 < f1 / f2 < 2.6, (f1, f2)  # E: first order
    assert 3.0 < g1 / g2 < 7.0, (g1, g2)  # modified energy: second order
    assert g2 < 0.2 * f2
    assert abs(e2[-1] - e2[0]) / e2[0] <= f2  # no drift beyond the fluctuation
    # the real net at the default step: bounded, no growth
    e, _ = _energy_series(_free_flight_cfg(damping=0.0), 1e-4)
    assert _fluct(e) < 5e-3
    assert abs(e[-1] - e[0]) / e[0] <= _fluct(e)


def test_momentum_conserved_without_external_forces():
    cfg = _free_flight_cfg()  # damping on: internal, central forces only
    scen = params.SPACE.mean
    model = ref.NetModel(cfg, scen)
    rng = np.random.default_rng(3)
    v = model.v0.copy()
    v[: model.n_knots] += rng.normal(0.0, 0.5, (model.n_knots, 3))
    x = model.x0.copy()
    start = _start(model, x, v)
    r = ref.simulate_fixed_step(cfg, scen, dt=1e-4, t_end=1.5, start=start, model=model)
    m = model.mass[:, None]

    def mom(xx, vv):
        return (m * vv).sum(axis=0), (m * np.cross(xx, vv)).sum(axis=0)

    p0, l0 = mom(x, v)
    p1, l1 = mom(r["x_final"], r["v_final"])
    # semi-implicit Euler conserves both exactly for central pair forces evaluated at x_n
    assert np.linalg.norm(p1 - p0) / np.linalg.norm(p0) < 1e-10
    assert np.linalg.norm(l1 - l0) / np.linalg.norm(l0) < 1e-10
    # and the threads did work: the knots' velocities changed
    assert np.abs(r["v_final"][: model.n_knots] - v[: model.n_knots]).max() > 1.0


def test_fixed_step_converges_to_rk23_at_first_order():
    """Semi-implicit Euler has global error O(dt) (the damping sees the lagged half-step velocity, and a
    thread going taut switches its damping force on within a step); RK23 at rtol 1e-9 (its own error
    about 1e-6 m here) stands for the exact solution. The horizon is 1.2 s: the threads go taut at about
    0.9 s, and the free net is chaotic after that (a 1e-9 m/s change of one MU velocity grows to cm at
    the knots within about 0.6 s), so pointwise agreement is only meaningful within that predictability
    horizon. Tolerance: rms over all nodes <= K dt with K = 100 m/s (measured 57, 92, 78 m/s at 1e-4,
    5e-5, 2.5e-5 s); the difference must shrink on each halving and by about 2 in the asymptotic regime
    (5e-5 -> 2.5e-5 s; at 1e-4 s the highest mode has omega dt = 1.2 and is not yet asymptotic)."""
    cfg = _free_flight_cfg()
    scen = params.SPACE.mean
    horizon = 1.2
    rk = ref.simulate_rk23(cfg, scen, rtol=1e-9, atol=1e-11, t_end=horizon)
    assert rk["t_end"] == pytest.approx(horizon) and rk["truncated"]
    errs, mu_errs = [], []
    for dt in (1e-4, 5e-5, 2.5e-5):
        r = ref.simulate_fixed_step(cfg, scen, dt=dt, t_end=horizon)
        assert r["n_steps"] * dt == pytest.approx(horizon)
        err = float(np.sqrt(np.mean((r["x_final"] - rk["x_final"]) ** 2)))
        assert err < 100.0 * dt, (dt, err)
        errs.append(err)
        mu_errs.append(float(np.abs(r["x_final"][-4:] - rk["x_final"][-4:]).max()))
    assert errs[0] > errs[1] > errs[2], errs
    assert 1.6 < errs[1] / errs[2] < 3.2, errs
    # the MUs (2 kg, carrying the QoIs) agree to a few micrometres at the default step
    assert mu_errs[0] < 1e-4, mu_errs


def _contact_force(model: ref.NetModel, node: int, x: np.ndarray, v: np.ndarray, q: np.ndarray,
                   w: np.ndarray, dt: float | None) -> np.ndarray:
    y = model.initial_state()
    y[node, :3] = x
    y[node, 3:] = v
    ps = ref.PhaseState()
    return model.forces(y, 0.0, ps, q, w, dt)[node] - model.forces(y, 0.0, ps, None, None, dt)[node]


def test_contact_normal_and_friction():
    cfg = config.small().replace(tether={"enabled": False})
    scen = _mean_scenario(X_D=0.0, Y_D=0.0, Z_D=-50.0)
    model = ref.NetModel(cfg, scen)
    P = model.P
    q_id = np.array([1.0, 0.0, 0.0, 0.0])
    zero = np.zeros(3)
    node = model.mu_idx[0]
    r_mu, kc = cfg.mu.radius, cfg.contact.stiffness
    # side, 1 mm deep, at rest
    f = _contact_force(model, node, P + [1.95 + r_mu - 1e-3, 0, 0], zero, q_id, zero, 1e-4)
    assert np.allclose(f, [kc * 1e-3, 0, 0], rtol=1e-12)
    # cap, sliding at 1 m/s along x: Coulomb friction mu F_n against the slip
    f = _contact_force(model, node, P + [0.3, 0.2, 5.5 + r_mu - 2e-3], [1.0, 0, 0], q_id, zero, 1e-4)
    assert np.allclose(f, [-0.336 * kc * 2e-3, 0, kc * 2e-3], rtol=1e-12)
    # rotated target: body x along inertial y; the MU at rest on a surface spinning about the body z
    # axis feels friction along the surface velocity
    q90 = ref.euler321_to_quat(0.0, 0.0, math.pi / 2)
    wz = 0.5
    f = _contact_force(model, node, P + [0, 1.95 + r_mu - 1e-3, 0], zero, q90, np.array([0, 0, wz]), None)
    surface_v = np.cross([0, 0, wz], [0, 1.95 + r_mu - 1e-3, 0])
    assert f[1] == pytest.approx(kc * 1e-3, rel=1e-12)
    assert f[0] == pytest.approx(0.336 * kc * 1e-3 * np.sign(surface_v[0]), rel=1e-12)
    # edge region: normal along the bisector (a u + b k)/sqrt(a^2 + b^2)
    d = 0.05
    xe = P + [1.95 + d, 0, 5.5 + d]
    f = _contact_force(model, node, xe, zero, q_id, zero, 1e-4)
    pen = r_mu - math.hypot(d, d)
    assert np.allclose(f, kc * pen * np.array([1, 0, 1]) / math.sqrt(2), rtol=1e-12)
    # no force outside
    assert np.all(_contact_force(model, node, P + [0, 0, -5.5 - r_mu - 1e-3], zero, q_id, zero, 1e-4) == 0)


def test_phase_logic_plane_trigger_and_timeout():
    """FREE -> THRUST at t_on, THRUST -> CLOSING on the plane trigger (a close plane at z = -1.2 m) or
    the timeout, DONE at t_close + capture_duration; fuel from t_close - t_on; both integrators agree."""
    scen = _mean_scenario(Z_D=-40.0)
    base = config.small().replace(contact={"enabled": False})
    cfg = base.replace(mission={"t_on": 0.3, "close_offset": -38.8, "close_timeout": 1.0,
                                "capture_duration": 0.4})
    dt = 1e-4
    r = ref.simulate_fixed_step(cfg, scen, dt=dt)
    rk = ref.simulate_rk23(cfg, scen, rtol=1e-3, atol=1e-6)
    for res in (r, rk):
        assert not res["close_timeout"] and res["never_opened"] and not res["diverged"]
        assert res["phase"] == "DONE" and not res["truncated"]
        assert 0.3 < res["t_close"] < 1.3
        assert res["t_end"] == pytest.approx(res["t_close"] + 0.4, abs=1.01 * dt)
        assert res["fuel"] == pytest.approx(4 * 0.0014 * (res["t_close"] - 0.3) * 8.5, rel=1e-12)
    assert abs(r["t_close"] - rk["t_close"]) < 2 * dt
    assert r["locked_pairs"] == rk["locked_pairs"]
    # the trigger fired on the first step with every MU below the plane
    k = int(round(r["t_close"] / dt))
    assert k * dt == r["t_close"]
    # timeout: the default close plane (Z_D - 5.5) is out of reach
    cfg = base.replace(mission={"t_on": 0.3, "close_timeout": 0.5, "capture_duration": 0.2})
    r = ref.simulate_fixed_step(cfg, scen, dt=dt, lock_rest="at_lock")
    assert r["close_timeout"] and r["t_close"] == pytest.approx(0.8, abs=1.01 * dt)
    assert r["t_end"] == pytest.approx(1.0, abs=2.01 * dt) and not r["diverged"]
    assert r["fuel"] == pytest.approx(4 * 0.0014 * 0.5 * 8.5, rel=1e-3)
    assert r["locked_pairs"] == 12
    # docs/physics.md's zero-length lock links engage pre-stretched by the pair distance (here about
    # 0.2 m: k_lock d = 2 kN on 2-3 g knots): the anchors exceed max_speed and the world is flagged
    # diverged within a few steps of t_close. Kept as a record of that behaviour of the spec.
    r = ref.simulate_fixed_step(cfg, scen, dt=dt, lock_rest="zero")
    assert r["diverged"] and r["t_end"] < 0.8 + 0.05
