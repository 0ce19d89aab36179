"""Torque-free rotation of the target: closed-form axisymmetric solution, conservation laws."""

import numpy as np
import warp as wp
from scipy.spatial.transform import Rotation

import warpnet
from kernels.target import rotation_kernel


def rotate(q0, w0, inertia, dt, n):
    wp.init()
    q = wp.array(np.asarray(q0, float), dtype=wp.quatd)
    w = wp.array(np.asarray(w0, float), dtype=wp.vec3d)
    wp.launch(rotation_kernel, dim=len(q0), inputs=[q, w, wp.vec3d(*inertia), wp.float64(dt), n])
    return q.numpy(), w.numpy()


def closed_form(R0, w0, inertia, t):
    """Axisymmetric torque-free body: R(t) = exp(t |L|/I_t [l]x) R0 exp(t (I_t - I_a)/I_t w_z [e_z]x)."""
    it, _, ia = inertia
    L = R0 @ (np.array(inertia) * w0)
    prec = Rotation.from_rotvec(L / it * t)
    spin = Rotation.from_rotvec(np.array([0, 0, (it - ia) / it * w0[2] * t]))
    return (prec * Rotation.from_matrix(R0) * spin).as_matrix()


def test_axisymmetric_rotation_matches_closed_form():
    inertia = warpnet.reference().target.inertia
    rng = np.random.default_rng(0)
    rot0 = Rotation.random(8, random_state=3)
    w0 = np.column_stack([rng.uniform(1, 10, 8), rng.uniform(1, 10, 8), rng.uniform(5, 30, 8)]) * np.pi / 180
    dt, n = 1e-4, 350_000  # a whole 35 s capture at the default step
    q, _ = rotate(rot0.as_quat(), w0, inertia, dt, n)
    for k in range(8):
        R_kernel = Rotation.from_quat(q[k]).as_matrix()
        R_exact = closed_form(rot0[k].as_matrix(), w0[k], inertia, dt * n)
        # RK4 at omega dt ~ 5e-5: truncation ~ (omega dt)^4 per step, float64 rounding ~ 1e-16 * n
        np.testing.assert_allclose(R_kernel, R_exact, atol=1e-9)


def test_general_body_conserves_momentum_and_energy():
    inertia = (3000.0, 5000.0, 8000.0)  # non-axisymmetric: tumbling, no simple closed form
    rot0 = Rotation.random(4, random_state=5)
    w0 = np.array([[0.3, 0.02, 0.1], [0.02, 0.4, 0.05], [0.1, 0.1, 0.1], [0.5, 0.0, 0.01]])
    I = np.array(inertia)
    L0 = np.einsum("nij,nj->ni", rot0.as_matrix(), I * w0)
    E0 = 0.5 * np.sum(I * w0**2, axis=1)
    q, w = rotate(rot0.as_quat(), w0, inertia, 1e-3, 35_000)
    L = np.einsum("nij,nj->ni", Rotation.from_quat(q).as_matrix(), I * w)
    E = 0.5 * np.sum(I * w**2, axis=1)
    # body-frame |I w| and energy are invariants of Euler's equations; inertial L is fixed.
    # RK4 at omega dt <= 5e-4 over 35,000 steps: relative drift ~ 35e3 * (5e-4)^5 / 120 << 1e-10
    np.testing.assert_allclose(E, E0, rtol=1e-10)
    np.testing.assert_allclose(np.linalg.norm(I * w, axis=1), np.linalg.norm(I * w0, axis=1), rtol=1e-10)
    np.testing.assert_allclose(L, L0, rtol=1e-9, atol=1e-9 * np.abs(L0).max())
