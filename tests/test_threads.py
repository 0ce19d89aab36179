"""Tension-only Kelvin-Voigt threads: closed-form two-knot oscillation, slack threads carry nothing."""

import math

import numpy as np
import warp as wp
from conftest import custom_sim, free_config, mean_scenario, parked_mus

from kernels.threads import link_force_kernel
from warpnet.model import Links

# A soft two-knot oscillator so that the closed form is resolved finely: omega dt = 4.5e-3.
K, M, L0, U = 10.0, 1.0, 1.0, 1.0  # N/m, kg per knot, m, m/s separation speed
MU_RED = M / 2
OMEGA = math.sqrt(K / MU_RED)
DT = 1e-3


def two_knots(c: float = 0.0):
    cfg = free_config(dt=DT)
    x0 = np.vstack([[0.0, 0.0, 0.0], [L0, 0.0, 0.0], parked_mus()])
    v0 = np.zeros_like(x0)
    v0[0, 0], v0[1, 0] = -U / 2, U / 2
    links = Links(np.array([0]), np.array([1]), np.array([L0]), np.array([K]), np.array([c]))
    sim = custom_sim(cfg, x0=x0, v0=v0, mass=[M, M, 1, 1, 1, 1], links=links)
    return sim.batch(mean_scenario())


def trace(batch, n):
    d, vrel = [], []
    for _ in range(n):
        batch.advance(1)
        x, v = batch.state()
        d.append(x[0, 1, 0] - x[0, 0, 0])
        vrel.append(v[0, 1, 0] - v[0, 0, 0])
    return np.array(d), np.array(vrel)


def test_two_knot_half_period_and_amplitude():
    # Closed form while taut: s = d - l0 = (U/omega) sin(omega t), taut for a half period pi/omega.
    b = two_knots()
    d, vrel = trace(b, 1200)
    s = d - L0
    t = DT * np.arange(1, len(d) + 1)
    amp = U / OMEGA
    # symplectic Euler keeps a modified energy within O(omega dt) of the true one: amplitude to 1 %
    assert abs(s.max() - amp) / amp < 2 * OMEGA * DT
    # the thread goes slack again (s < 0) after pi/omega: discrete to within a step or two
    t_slack = t[np.argmax((s < 0) & (t > 0.1))]
    assert abs(t_slack - math.pi / OMEGA) < 2 * DT
    # elastic and undamped: the knots now approach at the initial speed...
    after = (t > t_slack + 5 * DT) & (s < 0)
    np.testing.assert_allclose(vrel[after], -U, rtol=2 * OMEGA * DT)
    # ...and, slack, the compressed thread exerts no force: the relative speed is constant
    assert np.ptp(vrel[after]) < 1e-6


def test_two_knot_damped_peak_stretch():
    # Damped closed form s = (U/wd) e^{-zeta w t} sin(wd t); force k s + c s' > 0 until the peak,
    # reached at tan(wd t*) = wd / (zeta w): s_max = (U/wd) e^{-zeta w t*} sin(wd t*).
    zeta = 0.106
    c = 2 * zeta * math.sqrt(K * MU_RED)
    b = two_knots(c)
    d, _ = trace(b, 600)
    wd = OMEGA * math.sqrt(1 - zeta**2)
    t_star = math.atan2(wd, zeta * OMEGA) / wd
    s_max = U / wd * math.exp(-zeta * OMEGA * t_star) * math.sin(wd * t_star)
    assert abs((d - L0).max() - s_max) / s_max < 2 * OMEGA * DT


def test_compressed_or_slack_thread_exerts_no_force():
    wp.init()
    n = 5
    xi = np.zeros((n, 3), np.float32)
    xj = np.zeros((n, 3), np.float32)
    xj[:, 0] = [0.2, 0.5, 0.99, 1.0, 1e-12]  # all at or below the natural length 1 m
    vi = np.zeros((n, 3), np.float32)
    vj = np.zeros((n, 3), np.float32)
    vj[:, 0] = 5.0  # separating fast: the damper alone must not make a slack thread pull
    out = wp.zeros(n, dtype=wp.vec3)
    arrs = [wp.array(a, dtype=wp.vec3) for a in (xi, vi, xj, vj)]
    wp.launch(link_force_kernel, dim=n, inputs=[*arrs, 1.0, 1e4, 10.0, out])
    assert np.all(out.numpy() == 0.0)


def test_stretched_thread_force_and_damper_never_push():
    wp.init()
    # stretched by 0.1 m: f = k * 0.1 toward j; approaching fast: k s + c s' < 0 is clamped to 0
    xi = np.zeros((2, 3), np.float32)
    xj = np.array([[1.1, 0, 0], [1.1, 0, 0]], np.float32)
    vi = np.zeros((2, 3), np.float32)
    vj = np.array([[0, 0, 0], [-1e3, 0, 0]], np.float32)
    out = wp.zeros(2, dtype=wp.vec3)
    arrs = [wp.array(a, dtype=wp.vec3) for a in (xi, vi, xj, vj)]
    wp.launch(link_force_kernel, dim=2, inputs=[*arrs, 1.0, 100.0, 1.0, out])
    f = out.numpy()
    np.testing.assert_allclose(f[0], [10.0, 0, 0], rtol=1e-5)
    assert np.all(f[1] == 0.0)
