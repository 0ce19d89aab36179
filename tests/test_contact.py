"""Capped-cylinder SDF against the closed form and finite differences; penalty contact bounds."""

import math

import numpy as np
import pytest
import warp as wp
from conftest import FAR, custom_sim, free_config, mean_scenario, parked_mus

from kernels.contact import sdf_kernel

R, H = 1.95, 5.5  # reference target: radius and half-length, m
FAR_KNOT = (-FAR, 0.0, 0.0)


def sdf(points):
    wp.init()
    p = wp.array(np.asarray(points, np.float32), dtype=wp.vec3)
    d = wp.zeros(len(points), dtype=float)
    g = wp.zeros(len(points), dtype=wp.vec3)
    wp.launch(sdf_kernel, dim=len(points), inputs=[p, R, H, d, g])
    return d.numpy().astype(float), g.numpy().astype(float)


CASES = [
    # (point, closed-form distance, closed-form gradient)
    ((3.0, 0.0, 0.0), 3.0 - R, (1, 0, 0)),                       # side
    ((0.0, -2.5, 1.0), 2.5 - R, (0, -1, 0)),                     # side, other azimuth
    ((0.3, 0.2, 7.0), 7.0 - H, (0, 0, 1)),                       # top cap
    ((0.0, 0.0, -6.0), 6.0 - H, (0, 0, -1)),                     # bottom cap, on the axis
    ((R + 1.0, 0.0, H + 1.0), math.sqrt(2.0), (0.7071068, 0, 0.7071068)),   # edge region
    ((0.0, 0.0, 0.0), -R, (1, 0, 0)),                            # centre: nearest face is the side
    ((1.5, 0.0, 0.0), 1.5 - R, (1, 0, 0)),                       # inside, nearer the side
    ((0.0, 0.5, 5.2), 5.2 - H, (0, 0, 1)),                       # inside, nearer the cap
]


@pytest.mark.parametrize("p,d_exact,g_exact", CASES)
def test_sdf_closed_form(p, d_exact, g_exact):
    d, g = sdf([p])
    assert abs(d[0] - d_exact) < 1e-5  # float32 at |p| < 10 m: ulp ~ 1e-6
    np.testing.assert_allclose(g[0], g_exact, atol=1e-5)


def test_sdf_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    pts = np.concatenate([
        rng.uniform([-5, -5, -9], [5, 5, 9], (400, 3)),
        # points hugging the caps and the edges, where the formula switches branch
        np.column_stack([rng.uniform(1.8, 2.5, 100) * np.cos(t := rng.uniform(0, 6.3, 100)),
                         rng.uniform(1.8, 2.5, 100) * np.sin(t),
                         rng.choice([-1, 1], 100) * rng.uniform(5.3, 6, 100)]),
    ])
    d, g = sdf(pts)
    h = 1e-3
    fd = np.zeros_like(pts)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, k] = (sdf(pts + e)[0] - sdf(pts - e)[0]) / (2 * h)
    # skip points within 2h of a branch switch (medial surfaces inside, where the SDF has a kink)
    rho = np.hypot(pts[:, 0], pts[:, 1])
    a, b = rho - R, np.abs(pts[:, 2]) - H
    inside = (a < 0) & (b < 0)
    smooth = ~(inside & (np.abs(a - b) < 4 * h)) & (rho > 4 * h)
    # central differences on float32 values: error ~ ulp(1e1)/h = 1e-6/1e-3 ~ 1e-3
    np.testing.assert_allclose(g[smooth], fd[smooth], atol=5e-3)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-5)


def drop_knot(speed: float, where: str = "side", mu: float = 0.0):
    """One knot flying at `speed` into the side (or top cap) of a slowly spinning target."""
    cfg = free_config(dt=1e-5, contact={"enabled": True, "mu_knot": mu})
    # target at (0, 0, -50), axis along z (Euler angles 0); start 5 cm off the surface
    if where == "side":
        x = np.array([R + 0.05, 0.0, -50.0])
        v = np.array([-speed, 0.0, 0.0])
    else:
        x = np.array([0.0, 0.0, -50.0 + H + 0.05])  # on the axis: the slow tilt of the cap is 2nd order
        v = np.array([0.0, 0.0, -speed])
    x0 = np.vstack([x, parked_mus()])
    v0 = np.zeros_like(x0)
    v0[0] = v
    m = 2.18e-3
    sim = custom_sim(cfg, x0=x0, v0=v0, mass=[m, 1, 1, 1, 1])
    return sim, sim.batch(mean_scenario(w_Dx0=1.0, w_Dy0=1.0, w_Dz0=5.0)), m


@pytest.mark.parametrize("where", ["side", "cap"])
def test_penetration_bounded_for_dropped_knot(where):
    speed = 3.0
    sim, b, m = drop_knot(speed, where)
    r_knot = sim.model.knot_radius
    k_c = sim.cfg.contact.stiffness
    centre = np.array([0.0, 0.0, -50.0])
    pen, vn_out = [], None
    for _ in range(3000):
        b.advance(1)
        x, v = b.state()
        p = x[0, 0] - centre
        dist = (np.hypot(p[0], p[1]) - R) if where == "side" else (p[2] - H)
        pen.append(r_knot - dist)
        vn_out = v[0, 0, 0] if where == "side" else v[0, 0, 2]
    pen = np.array(pen)
    # undamped penalty spring: max penetration v sqrt(m / k_c); the dashpot only reduces it
    bound = speed * math.sqrt(m / k_c)
    assert 0.5 * bound < pen.max() <= bound * 1.01
    # the knot comes back out with at most its incoming normal speed (the dashpot dissipates)
    assert 0.0 < vn_out <= speed


def test_sliding_friction_matches_coulomb_closed_form():
    # MU1 sits on the top cap (on the axis) and thrusts at theta = 45 deg from -k from t = 0:
    # normal load F cos(theta), kinetic friction mu F cos(theta) against the slip, so it slides
    # along -x with a = F (sin(theta) - mu cos(theta)) / m (theta > atan(mu): no sticking).
    cfg = free_config(dt=1e-4, contact={"enabled": True}, mission={"t_on": 0.0})
    m_mu, r_mu, mu = 2.0, cfg.mu.radius, cfg.contact.mu_mu
    x0 = np.vstack([[FAR_KNOT], [0.0, 0.0, -50.0 + H + r_mu], parked_mus(3)])
    sim = custom_sim(cfg, x0=x0, v0=np.zeros_like(x0), mass=[1e-3, m_mu, 1, 1, 1])
    b = sim.batch(mean_scenario(w_Dx0=1.0, w_Dy0=1.0, w_Dz0=5.0))
    F, theta = 8.5, math.radians(45.0)
    vx = []
    for _ in range(50):
        b.advance(100)
        vx.append(b.state()[1][0, 1, 0])
    t = 0.01 * np.arange(1, 51)
    sel = t > 0.1  # after the contact transient (1 / (zeta omega) = 0.04 s)
    a_fit = np.polyfit(t[sel], np.array(vx)[sel], 1)[0]
    a_exact = -F * (math.sin(theta) - mu * math.cos(theta)) / m_mu
    # the cap tilts by < 0.5 deg over the window at 1 deg/s (cos error < 1e-4) and the surface
    # drifts at < 0.1 m/s: both well inside 2 %
    assert abs(a_fit - a_exact) < 0.02 * abs(a_exact)



def test_body_frame_reject_keeps_every_contact():
    # contact_force returns early where rho or |z| rules contact out (with a 1 mm margin); every point
    # the full SDF test puts in contact must still get its force and every other point none, also for
    # points hugging the contact and reject bounds (side, caps, rims), in a rotated target frame. At
    # rest against a still target the force is k pen along the normal: nonzero exactly in contact.
    from kernels.contact import contact_force

    @wp.kernel
    def forces(x: wp.array(dtype=wp.vec3), rn: float, rot: wp.mat33, out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        out[i] = contact_force(x[i], wp.vec3(0.0), rn, 1.0 / 0.002, 0.15, 0.5, wp.vec3(0.0), rot,
                               wp.vec3(0.0), R, H, 6.0, 1.0e5, 0.01, 1.0e-4)

    wp.init()
    rn = 0.007
    rng = np.random.default_rng(4)
    n = 4000
    t = rng.uniform(0, 2 * np.pi, n)
    rho = np.concatenate([R + rn + rng.uniform(-3e-3, 3e-3, n // 2), rng.uniform(0, R + 0.02, n // 2)])
    z = np.concatenate([rng.uniform(-H - 0.02, H + 0.02, n // 2),
                        rng.choice([-1, 1], n // 2) * (H + rn + rng.uniform(-3e-3, 3e-3, n // 2))])
    a, b = rho - R, np.abs(z) - H  # the exact SDF (float64)
    d = np.where((a > 0) & (b > 0), np.hypot(a, b), np.maximum(a, b))
    keep = np.abs(d - rn) > 1e-5  # clear of the contact bound by far more than float32 rounding
    body = np.column_stack([rho * np.cos(t), rho * np.sin(t), z])[keep]
    c, s = math.cos(0.7), math.sin(0.7)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # body -> inertial
    out = wp.zeros(len(body), dtype=wp.vec3)
    wp.launch(forces, dim=len(body), inputs=[wp.array((body @ rot.T).astype(np.float32), dtype=wp.vec3), rn,
                                             wp.mat33(*rot.astype(np.float32).ravel()), out])
    touching = d[keep] < rn
    assert touching.sum() > 500 and (~touching).sum() > 500
    np.testing.assert_array_equal(np.linalg.norm(out.numpy(), axis=1) > 0, touching)
