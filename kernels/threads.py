"""Tension-only Kelvin-Voigt links: net threads, corner threads, tether, closing segments, locks."""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward simulation only: faster builds


@wp.func
def link_force(xi: wp.vec3, vi: wp.vec3, xj: wp.vec3, vj: wp.vec3, rest: float, k: float, c: float):
    """Force on node i from a tension-only link to node j (natural length `rest`).

    f = max(0, k (d - rest) + c d_dot) along e = (xj - xi) / d when d > rest, else 0: a slack
    thread carries nothing, and the damper never makes it push.
    """
    dx = xj - xi
    d = wp.length(dx)
    f = wp.vec3(0.0)
    if d > rest and d > 1.0e-9:
        e = dx * (1.0 / d)  # one division, not three
        ddot = wp.dot(vj - vi, e)
        f = e * wp.max(0.0, k * (d - rest) + c * ddot)
    return f


@wp.kernel
def link_force_kernel(
    xi: wp.array(dtype=wp.vec3),
    vi: wp.array(dtype=wp.vec3),
    xj: wp.array(dtype=wp.vec3),
    vj: wp.array(dtype=wp.vec3),
    rest: float,
    k: float,
    c: float,
    f_out: wp.array(dtype=wp.vec3),
):
    """Evaluate link_force on arrays of node pairs (tests)."""
    t = wp.tid()
    f_out[t] = link_force(xi[t], vi[t], xj[t], vj[t], rest, k, c)
