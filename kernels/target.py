"""Torque-free rotation of the target: Euler's equations and quaternion kinematics, float64 RK4."""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward simulation only: faster builds


@wp.func
def euler_coefficients(inertia: wp.vec3d):
    """The constants of Euler's equations for I = diag(inertia): w1' = a1 w2 w3, w2' = a2 w3 w1,
    w3' = a3 w1 w2 with a1 = (I2 - I3) / I1, a2 = (I3 - I1) / I2, a3 = (I1 - I2) / I3."""
    return wp.vec3d((inertia[1] - inertia[2]) / inertia[0], (inertia[2] - inertia[0]) / inertia[1],
                    (inertia[0] - inertia[1]) / inertia[2])


@wp.func
def euler_rate(w: wp.vec3d, coef: wp.vec3d):
    """Body angular acceleration of a torque-free body, I w' = -(w x I w), written with the
    coefficients of ``euler_coefficients`` (no division in the step: float64 division is slow on GPUs)."""
    return wp.vec3d(coef[0] * w[1] * w[2], coef[1] * w[2] * w[0], coef[2] * w[0] * w[1])


@wp.func
def quat_rate(q: wp.quatd, w: wp.vec3d):
    """q' = 0.5 q (0, w) for q body-to-inertial (x, y, z, w layout) and w in the body frame."""
    return q * wp.quatd(w[0], w[1], w[2], wp.float64(0.0)) * wp.float64(0.5)


@wp.func
def rotation_step(q: wp.quatd, w: wp.vec3d, coef: wp.vec3d, dt: wp.float64):
    """One classic RK4 step of (q, w); q renormalised; ``coef`` from ``euler_coefficients``.
    Returns (q, w)."""
    h = dt * wp.float64(0.5)
    k1q = quat_rate(q, w)
    k1w = euler_rate(w, coef)
    q2 = q + k1q * h
    w2 = w + k1w * h
    k2q = quat_rate(q2, w2)
    k2w = euler_rate(w2, coef)
    q3 = q + k2q * h
    w3 = w + k2w * h
    k3q = quat_rate(q3, w3)
    k3w = euler_rate(w3, coef)
    q4 = q + k3q * dt
    w4 = w + k3w * dt
    k4q = quat_rate(q4, w4)
    k4w = euler_rate(w4, coef)
    s = dt / wp.float64(6.0)
    qn = q + (k1q + k2q * wp.float64(2.0) + k3q * wp.float64(2.0) + k4q) * s
    wn = w + (k1w + k2w * wp.float64(2.0) + k3w * wp.float64(2.0) + k4w) * s
    return wp.normalize(qn), wn


@wp.func
def pose_f32(q: wp.quatd, w: wp.vec3d):
    """Float32 rotation matrix and inertial angular velocity R w for the node kernels."""
    m = wp.quat_to_matrix(q)
    wi = m @ w
    rot = wp.mat33(
        float(m[0, 0]), float(m[0, 1]), float(m[0, 2]),
        float(m[1, 0]), float(m[1, 1]), float(m[1, 2]),
        float(m[2, 0]), float(m[2, 1]), float(m[2, 2]),
    )
    return rot, wp.vec3(float(wi[0]), float(wi[1]), float(wi[2]))


@wp.kernel
def rotation_kernel(
    quat: wp.array(dtype=wp.quatd),
    omega: wp.array(dtype=wp.vec3d),
    inertia: wp.vec3d,
    dt: wp.float64,
    n_steps: int,
):
    """Advance (q, w) of each entry by n_steps RK4 steps (tests and the reference comparison)."""
    t = wp.tid()
    q = quat[t]
    w = omega[t]
    coef = euler_coefficients(inertia)
    for _s in range(n_steps):
        q, w = rotation_step(q, w, coef, dt)
    quat[t] = q
    omega[t] = w
