"""The shared free-flight prefix (``integrator.shared_prefix``).

Before thrust-on every world of a batch starts from the same state and feels the same forces; only
its target can tell it apart (contact, the t_open plane), and the target's attitude does not depend
on the net. So one world is stepped through the prefix, its nodes' bounds are tracked (on the CPU
reference path at every step, ``integrate.prefix_rollout``; else ``sample_bounds`` reduces samples of
the states, written by the fused kernel's launches or taken between launches, and the host inflates
the box by the most a node can move between two samples), and every world whose target provably
stayed out of reach starts at thrust-on (or, past it, from the shared trajectory of worlds with the
same controls) from that state, its target attitude advanced by ``attitude_advance`` with the same
RK4 steps as the stepping kernels.
"""

import warp as wp

from .target import rotation_step
from .triggers import mu_planes
from .types import ModelData, WorldData

wp.set_module_options({"enable_backward": False})


@wp.kernel
def sample_bounds(x: wp.array2d(dtype=wp.vec3), row0: int, rows: int, n_knots: int, lo: wp.array(dtype=float),
                  hi: wp.array(dtype=float), zp: wp.array(dtype=float)):
    """Widen [lo, hi] to hold every node of the rows row0 .. row0 + rows - 1 of ``x`` (sampled states of
    the shared world: ``kernels.fused.Samples``, or its current state, row 0 of its positions); lower
    zp[0] and zp[1] to the MU heights the trigger planes test (``mu_planes``: centroid, highest MU).
    One thread per node."""
    i = wp.tid()
    a = x[row0, i]
    c = a
    for r in range(row0 + 1, row0 + rows):
        p = x[r, i]
        a = wp.min(a, p)
        c = wp.max(c, p)
    for d in range(3):
        wp.atomic_min(lo, d, a[d])
        wp.atomic_max(hi, d, c[d])
    if i == 0:
        k = n_knots
        for r in range(row0, row0 + rows):
            zc, zmax = mu_planes(x[r, k][2], x[r, k + 1][2], x[r, k + 2][2], x[r, k + 3][2])
            wp.atomic_min(zp, 0, zc)
            wp.atomic_min(zp, 1, zmax)


@wp.kernel
def sample_depth(samples: wp.array2d(dtype=wp.vec3), per_stretch: int, P: wp.array(dtype=wp.vec3),
                 limit: wp.array(dtype=int), r2: float, depth: wp.array(dtype=int)):
    """Target w's contact depth in the shared world's samples (per_stretch consecutive samples per
    stretch, a sample a row of node positions): lowered to the first stretch in which node i comes
    closer than sqrt(r2) to P[w] (depth[w] starts at limit[w], where its trigger planes end the
    search). One thread per (world, node)."""
    w, i = wp.tid()
    p = P[w]
    for j in range(limit[w]):
        for k in range(per_stretch):
            r = samples[j * per_stretch + k, i] - p
            if wp.dot(r, r) < r2:
                wp.atomic_min(depth, w, j)
                return


@wp.kernel
def attitude_advance(m: ModelData, wd: WorldData, row0: int, n_steps: int):
    """Advance world row0 + tid's target attitude (wd.quat, wd.omega) by n_steps steps of
    ``rotation_step``: the sequence the stepping kernels apply, one step each."""
    w = row0 + wp.tid()
    q = wd.quat[w]
    om = wd.omega[w]
    for _k in range(n_steps):
        q, om = rotation_step(q, om, m.euler_coef, m.dt64)
    wd.quat[w] = q
    wd.omega[w] = om


__all__ = ["sample_bounds", "sample_depth", "attitude_advance"]
