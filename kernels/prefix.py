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
def sample_bounds(x: wp.array3d(dtype=wp.vec3), row0: int, rows: int, n_knots: int,
                  lo: wp.array2d(dtype=float), hi: wp.array2d(dtype=float), zp: wp.array2d(dtype=float)):
    """Widen [lo[w], hi[w]] to hold every node of world w in the rows row0 .. row0 + rows - 1 of ``x``
    (rows, worlds, nodes: sampled states of the shared worlds, ``kernels.fused.Samples``, or their
    current state as one row); lower zp[w, 0] and zp[w, 1] to the MU heights the trigger planes test
    (``mu_planes``: centroid, highest MU). One thread per (world, node)."""
    w, i = wp.tid()
    a = x[row0, w, i]
    c = a
    for r in range(row0 + 1, row0 + rows):
        p = x[r, w, i]
        a = wp.min(a, p)
        c = wp.max(c, p)
    for d in range(3):
        wp.atomic_min(lo, w, d, a[d])
        wp.atomic_max(hi, w, d, c[d])
    if i == 0:
        k = n_knots
        for r in range(row0, row0 + rows):
            zc, zmax = mu_planes(x[r, w, k][2], x[r, w, k + 1][2], x[r, w, k + 2][2], x[r, w, k + 3][2])
            wp.atomic_min(zp, w, 0, zc)
            wp.atomic_min(zp, w, 1, zmax)


@wp.kernel
def sample_depth(samples: wp.array3d(dtype=wp.vec3), j: int, P: wp.array(dtype=wp.vec3),
                 group: wp.array(dtype=int), depth: wp.array(dtype=int), r2: float):
    """Target t's contact depth in stretch j of its group's shared world: ``samples`` (samples, worlds,
    nodes) are the stretch's sampled states; depth[t] is lowered to j if node i of world group[t] comes
    closer than sqrt(r2) to P[t] in one of them, unless depth[t] <= j already (launched for j = 0, 1, ...
    in turn from each target's limit: the first stretch found). One thread per (target, node)."""
    t, i = wp.tid()
    if depth[t] <= j:
        return
    p = P[t]
    g = group[t]
    for k in range(samples.shape[0]):
        r = samples[k, g, i] - p
        if wp.dot(r, r) < r2:
            wp.atomic_min(depth, t, j)
            return


@wp.kernel
def gather_rows(src: wp.array2d(dtype=wp.vec3), row0: int, idx: wp.array(dtype=int),
                dst: wp.array2d(dtype=wp.vec3), lo: int):
    """dst[lo + r] = src[row0 + idx[r]]: rows of shared worlds' states into the batch rows that join
    them. One thread per (row, node)."""
    r, i = wp.tid()
    dst[lo + r, i] = src[row0 + idx[r], i]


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


__all__ = ["sample_bounds", "sample_depth", "gather_rows", "attitude_advance"]
