"""One semi-implicit Euler step of every node, and the two launch shapes that drive it.

- GPU: ``world_kernel`` over (nworld,) then ``node_kernel`` over (nworld, n_nodes), double-buffered
  (state_in -> state_out); both are capturable in a CUDA graph.
- CPU: ``rollout_kernel`` over (nworld,), each thread stepping its whole world for n_steps inside one
  launch (Warp's CPU backend runs a launch on one thread, so few, fat launches win).
Both run the same ``world_update`` and ``node_update`` functions.
"""

import warp as wp

from .closing import closing_force
from .contact import contact_force
from .threads import link_force
from .thrust import thrust_force
from .triggers import mu_planes, world_update
from .types import N_ANCHORS, PHASE_CLOSING, PHASE_DONE, PHASE_FROZEN, ModelData, State, WorldData

wp.set_module_options({"enable_backward": False})  # forward simulation only: faster builds


@wp.func
def tether_force(m: ModelData, xi: wp.vec3, vi: wp.vec3):
    """Force of the main tether on its node (m.tether_node) at (xi, vi)."""
    return link_force(xi, vi, m.tether_anchor, wp.vec3(0.0), m.tether_rest, m.tether_k, m.tether_c)


@wp.func
def near_target(m: ModelData, xi: wp.vec3, center: wp.vec3):
    """Whether a node at xi can touch the target at ``center``: contact on and inside its bounding
    sphere (``contact_term`` and the node data it reads are needed only then)."""
    r = xi - center
    return m.contact_on != 0 and wp.dot(r, r) < m.bound_radius * m.bound_radius


@wp.func
def contact_term(m: ModelData, i: int, xi: wp.vec3, vi: wp.vec3, center: wp.vec3, rot: wp.mat33,
                 spin: wp.vec3):
    """Contact force on node i against the target at ``center`` with pose (rot, spin)."""
    return contact_force(xi, vi, m.radius[i], m.inv_mass[i], m.friction[i], m.contact_c[i], center, rot,
                         spin, m.cyl_radius, m.cyl_half, m.bound_radius, m.k_contact, m.friction_v, m.dt)


@wp.func
def local_force(m: ModelData, i: int, phase: int, xi: wp.vec3, vi: wp.vec3, thrust: wp.vec3,
                center: wp.vec3, rot: wp.mat33, spin: wp.vec3):
    """The forces on node i that need no other node's state, summed in this order (the fused kernel
    sums the same terms in the same order): tether, thrust (``thrust``: the MU's control vector),
    contact against the target at ``center`` with pose (rot, spin) (only near the target)."""
    f = wp.vec3(0.0)
    if i == m.tether_node:
        f = f + tether_force(m, xi, vi)
    if i >= m.n_knots:
        f = f + thrust_force(phase, thrust)
    if near_target(m, xi, center):
        f = f + contact_term(m, i, xi, vi, center, rot, spin)
    return f


@wp.func
def mu_thrust(m: ModelData, wd: WorldData, w: int, i: int):
    """The control vector of node i if it is an MU, else zero."""
    t = wp.vec3(0.0)
    if i >= m.n_knots:
        t = wd.thrust[w, i - m.n_knots]
    return t


@wp.func
def node_force(m: ModelData, wd: WorldData, w: int, i: int, phase: int, xi: wp.vec3, vi: wp.vec3,
               x: wp.array2d(dtype=wp.vec3), v: wp.array2d(dtype=wp.vec3)):
    """Total force on node i of world w at the current step (neighbours read from x, v)."""
    f = local_force(m, i, phase, xi, vi, mu_thrust(m, wd, w, i), wd.target_pos[w], wd.rot[w], wd.spin[w])
    for s in range(m.nbr.shape[1]):
        j = m.nbr[i, s]
        if j >= 0:
            f = f + link_force(xi, vi, x[w, j], v[w, j], m.nbr_rest[i, s], m.nbr_k[i, s], m.nbr_c[i, s])
    if phase == PHASE_CLOSING:
        slot = m.anchor_slot[i]
        if slot >= 0:
            jp = m.anchor[(slot + N_ANCHORS - 1) % N_ANCHORS]
            jn = m.anchor[(slot + 1) % N_ANCHORS]
            f = f + closing_force(m, wd, w, slot, xi, vi, x[w, jp], v[w, jp], x[w, jn], v[w, jn])
    return f


@wp.func
def euler_update(m: ModelData, i: int, xi: wp.vec3, vi: wp.vec3, ci: wp.vec3, f: wp.vec3):
    """Semi-implicit Euler with a Kahan-compensated position sum. Returns (x', v', c', bad), bad = 1
    for a non-finite or too-fast node."""
    return euler_scaled(m, xi, vi, ci, f, m.inv_mass[i] * m.dt)


@wp.func
def euler_scaled(m: ModelData, xi: wp.vec3, vi: wp.vec3, ci: wp.vec3, f: wp.vec3, dt_m: float):
    """``euler_update`` with the node's dt / m (``dt_m`` = inv_mass * dt, the same float32 product)
    given: the fused kernel computes it once per launch."""
    vn = vi + f * dt_m
    y = vn * m.dt - ci
    xn = xi + y
    bad = int(0)  # noqa: UP018 (Warp: a dynamic variable)
    # not (|v|^2 <= max^2) also catches a non-finite v
    if not (wp.dot(vn, vn) <= m.max_speed * m.max_speed) or not wp.isfinite(xn):
        bad = 1
    return xn, vn, (xn - xi) - y, bad


@wp.func
def node_update(m: ModelData, wd: WorldData, w: int, i: int, s_in: State, s_out: State):
    """Semi-implicit Euler for node i: v' = v + dt F / m, x' = x + dt v'. Frozen worlds are skipped;
    a DONE world copies its state into the other buffer once."""
    phase = wd.phase[w]
    if phase == PHASE_FROZEN:
        return
    xi = s_in.x[w, i]
    vi = s_in.v[w, i]
    ci = s_in.xc[w, i]
    if phase == PHASE_DONE:
        s_out.x[w, i] = xi
        s_out.v[w, i] = vi
        s_out.xc[w, i] = ci
        return
    f = node_force(m, wd, w, i, phase, xi, vi, s_in.x, s_in.v)
    xn, vn, cn, bad = euler_update(m, i, xi, vi, ci, f)
    if bad != 0:
        wd.bad[w] = 1
    s_out.x[w, i] = xn
    s_out.v[w, i] = vn
    s_out.xc[w, i] = cn


@wp.kernel
def world_kernel(m: ModelData, wd: WorldData, s_in: State):
    w = wp.tid()
    world_update(m, wd, w, s_in.x)


@wp.kernel
def node_kernel(m: ModelData, wd: WorldData, s_in: State, s_out: State):
    w, i = wp.tid()
    node_update(m, wd, w, i, s_in, s_out)


@wp.func
def world_step(m: ModelData, wd: WorldData, w: int, s_in: State, s_out: State):
    world_update(m, wd, w, s_in.x)
    for i in range(m.n_nodes):
        node_update(m, wd, w, i, s_in, s_out)


@wp.kernel
def rollout_kernel(m: ModelData, wd: WorldData, s_a: State, s_b: State, n_steps: int):
    """CPU: step world w n_steps times; even steps read A and write B, odd steps the reverse."""
    w = wp.tid()
    for k in range(n_steps):
        if wd.phase[w] == PHASE_FROZEN:
            break
        if k % 2 == 0:
            world_step(m, wd, w, s_a, s_b)
        else:
            world_step(m, wd, w, s_b, s_a)


@wp.func
def _widen(x: wp.array2d(dtype=wp.vec3), w: int, n_nodes: int, n_knots: int, lo: wp.array2d(dtype=float),
           hi: wp.array2d(dtype=float), zp: wp.array2d(dtype=float)):
    """Widen [lo[w], hi[w]] to hold every node of world w; lower zp[w, 0] and zp[w, 1] to the MU
    heights the trigger planes test (``mu_planes``: centroid, highest MU)."""
    for i in range(n_nodes):
        p = x[w, i]
        for d in range(3):
            lo[w, d] = wp.min(lo[w, d], p[d])
            hi[w, d] = wp.max(hi[w, d], p[d])
    k = n_knots
    zc, zmax = mu_planes(x[w, k][2], x[w, k + 1][2], x[w, k + 2][2], x[w, k + 3][2])
    zp[w, 0] = wp.min(zp[w, 0], zc)
    zp[w, 1] = wp.min(zp[w, 1], zmax)


@wp.kernel
def prefix_rollout(m: ModelData, wd: WorldData, s_a: State, s_b: State, n_steps: int,
                   lo: wp.array2d(dtype=float), hi: wp.array2d(dtype=float), zp: wp.array2d(dtype=float)):
    """CPU: ``rollout_kernel`` for shared world w (warpnet.prefix), widening its bounds with the state of
    every step it starts (exact bounds: no sampling)."""
    w = wp.tid()
    for k in range(n_steps):
        if k % 2 == 0:
            _widen(s_a.x, w, m.n_nodes, m.n_knots, lo, hi, zp)
            world_step(m, wd, w, s_a, s_b)
        else:
            _widen(s_b.x, w, m.n_nodes, m.n_knots, lo, hi, zp)
            world_step(m, wd, w, s_b, s_a)


def launch_step(m, wd, s_in, s_out, nworld: int, n_nodes: int, device):
    """One step of every world with the GPU launch shape (two launches, capturable)."""
    wp.launch(world_kernel, dim=nworld, inputs=[m, wd, s_in], device=device)
    wp.launch(node_kernel, dim=(nworld, n_nodes), inputs=[m, wd, s_in, s_out], device=device)


def launch_rollout(m, wd, s_a, s_b, nworld: int, n_steps: int, device):
    """n_steps of every world with the CPU launch shape (one launch)."""
    # block_dim=1: independent worlds, also when warp.config.enable_cpu_blocks is on (fused path tests)
    wp.launch(rollout_kernel, dim=nworld, inputs=[m, wd, s_a, s_b, n_steps], device=device,
              block_dim=1)
