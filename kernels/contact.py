"""Sphere (knot, MU) against the capped-cylinder target: analytic SDF, penalty normal force and
regularised Coulomb friction relative to the rotating target surface."""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward simulation only: faster builds


@wp.func
def cylinder_sdf(p: wp.vec3, radius: float, half: float):
    """Signed distance of body-frame point p to a capped cylinder (axis z, |z| <= half, rho <= radius),
    and its gradient (the outward unit normal of the nearest surface point).

    Returns (sdf, grad). Inside, the gradient points to the nearest face (side where the radial gap
    is the larger of the two, else the cap); on the axis the radial direction defaults to +x.
    """
    rho = wp.sqrt(p[0] * p[0] + p[1] * p[1])
    u = wp.vec3(1.0, 0.0, 0.0)
    if rho > 1.0e-9:
        inv = 1.0 / rho
        u = wp.vec3(p[0] * inv, p[1] * inv, 0.0)
    sz = 1.0
    if p[2] < 0.0:
        sz = -1.0
    a = rho - radius
    b = wp.abs(p[2]) - half
    cap = wp.vec3(0.0, 0.0, sz)
    sdf = 0.0
    g = wp.vec3(0.0)
    if a > 0.0 and b > 0.0:
        e = wp.sqrt(a * a + b * b)
        sdf = e
        g = (u * a + cap * b) * (1.0 / e)  # one division, not three
    elif a >= b:
        sdf = a
        g = u
    else:
        sdf = b
        g = cap
    return sdf, g


@wp.func
def contact_force(
    x: wp.vec3,
    v: wp.vec3,
    node_radius: float,
    inv_mass: float,
    mu: float,
    c_n: float,
    center: wp.vec3,
    rot: wp.mat33,
    spin: wp.vec3,
    cyl_radius: float,
    cyl_half: float,
    bound_radius: float,
    k_contact: float,
    friction_v: float,
    dt: float,
):
    """Penalty contact of a sphere at x against the target.

    F_n = max(0, k_c pen - c_n v_n) along the outward normal (never pulls); friction
    F_t = -mu F_n v_t / max(|v_t|, v_reg), v_reg = max(friction_v, mu F_n dt / m) so that the
    regularised (viscous) part stays explicit-stable. Velocities are relative to the surface
    point's velocity spin x r.
    """
    r = x - center
    f = wp.vec3(0.0)
    # cheap reject: outside the bounding sphere of the cylinder, no contact
    if wp.dot(r, r) < bound_radius * bound_radius:
        pb = wp.transpose(rot) @ r
        # second reject, in the body frame: contact needs rho - R < node_radius and |z| - half <
        # node_radius (the SDF is at least the larger of the two); the 1 mm margin keeps every case the
        # full test accepts despite rounding, so results are the same as without this test
        reach_r = cyl_radius + node_radius + 1.0e-3
        reach_z = cyl_half + node_radius + 1.0e-3
        if pb[0] * pb[0] + pb[1] * pb[1] >= reach_r * reach_r or wp.abs(pb[2]) >= reach_z:
            return f
        sdf, gb = cylinder_sdf(pb, cyl_radius, cyl_half)
        pen = node_radius - sdf
        if pen > 0.0:
            n = rot @ gb
            vrel = v - wp.cross(spin, r)
            vn = wp.dot(vrel, n)
            fn = wp.max(0.0, k_contact * pen - c_n * vn)
            vt = vrel - n * vn
            vt_len = wp.length(vt)
            v_reg = wp.max(friction_v, mu * fn * dt * inv_mass)
            f = n * fn - vt * (mu * fn / wp.max(vt_len, v_reg))
    return f


@wp.kernel
def sdf_kernel(
    points: wp.array(dtype=wp.vec3),
    radius: float,
    half: float,
    sdf_out: wp.array(dtype=float),
    grad_out: wp.array(dtype=wp.vec3),
):
    """Evaluate cylinder_sdf on body-frame points (tests)."""
    t = wp.tid()
    d, g = cylinder_sdf(points[t], radius, half)
    sdf_out[t] = d
    grad_out[t] = g
