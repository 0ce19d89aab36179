"""Fused stepping: one world per thread block, its node state in shared memory, many steps per launch.

The reference path (``integrate``) reads and writes every node's position and velocity in global
memory twice per step (double buffer) and needs two launches per step. Here each thread owns one
node and keeps its (x, v, Kahan compensation) in registers; neighbours are read from a
double-buffered shared-memory tile of packed (x, v); per step there are two block barriers
(the phase broadcast and the tile write). Global memory sees only the MU and anchor positions (the
triggers and the closing ring read them) and, at the end of the launch, the whole state.

The physics is the same functions as ``integrate`` (``local_force``, ``link_force``,
``closing_force``, ``euler_update``, ``world_update``), so both paths agree to float32 rounding.
"""

from __future__ import annotations

import functools
from typing import Any

import warp as wp

from .closing import closing_force
from .integrate import euler_update, local_force
from .threads import link_force
from .triggers import world_update
from .types import N_ANCHORS, PHASE_CLOSING, PHASE_DONE, PHASE_FROZEN, ModelData, State, WorldData

vec6 = wp.types.vector(length=6, dtype=float)


@wp.func
def _pack(x: wp.vec3, v: wp.vec3):
    return vec6(x[0], x[1], x[2], v[0], v[1], v[2])


@wp.func
def _x(p: vec6):
    return wp.vec3(p[0], p[1], p[2])


@wp.func
def _v(p: vec6):
    return wp.vec3(p[3], p[4], p[5])


@wp.func
def _is_snapshot(m: ModelData, step: int):
    hit = int(0)  # noqa: UP018 (Warp: a dynamic variable, mutable inside the loop)
    for k in range(m.snap_step.shape[0]):
        if m.snap_step[k] == step:
            hit = 1
    return hit != 0


@wp.func
def _fused_node(m: ModelData, wd: WorldData, s: State, w: int, j: int, own: bool, phase: int, step: int,
                src: Any, dst: Any, xj: wp.vec3, vj: wp.vec3, cj: wp.vec3):
    """One step of thread j's node: neighbours from ``src``, the new (x, v) into ``dst`` (barrier)."""
    xn = xj
    vn = vj
    cn = cj
    if own:
        f = local_force(m, wd, w, j, phase, xj, vj)
        for k in range(m.nbr.shape[1]):
            i = m.nbr[j, k]
            if i >= 0:
                p = src[i]
                f = f + link_force(xj, vj, _x(p), _v(p), m.nbr_rest[j, k], m.nbr_k[j, k], m.nbr_c[j, k])
        if phase == PHASE_CLOSING:
            slot = m.anchor_slot[j]
            if slot >= 0:
                pp = src[m.anchor[(slot + N_ANCHORS - 1) % N_ANCHORS]]
                pn = src[m.anchor[(slot + 1) % N_ANCHORS]]
                f = f + closing_force(m, wd, w, slot, xj, vj, _x(pp), _v(pp), _x(pn), _v(pn))
        xn, vn, cn = euler_update(m, wd, w, j, xj, vj, cj, f)
        # the triggers and the closing ring read MU and anchor positions from global memory
        if j >= m.n_knots or m.anchor_slot[j] >= 0 or _is_snapshot(m, step + 1):
            s.x[w, j] = xn
    wp.tile_scatter_masked(dst, j, _pack(xn, vn), own)
    return xn, vn, cn


@functools.cache
def fused_kernel(n_nodes: int, min_blocks: int = 1):
    """The fused rollout kernel for nets of ``n_nodes`` nodes (the tile size is compile-time).

    ``launch_bounds = (block_dim, min_blocks)`` caps the registers per thread so that a whole block
    (544 threads for the reference net) fits an SM: 65536 / 544 = 120 registers at one block per SM.
    """

    @wp.kernel(module="unique", launch_bounds=(block_dim(n_nodes), min_blocks), enable_backward=False)
    def rollout_fused(m: ModelData, wd: WorldData, s: State, n_steps: int):
        w, j = wp.tid()
        own = j < n_nodes
        xj = wp.vec3(0.0)
        vj = wp.vec3(0.0)
        cj = wp.vec3(0.0)
        if own:
            xj = s.x[w, j]
            vj = s.v[w, j]
            cj = s.xc[w, j]
        ta = wp.tile_zeros(shape=n_nodes, dtype=vec6, storage="shared")
        tb = wp.tile_zeros(shape=n_nodes, dtype=vec6, storage="shared")
        wp.tile_scatter_masked(ta, j, _pack(xj, vj), own)
        for k in range(n_steps):
            code = int(0)  # noqa: UP018 (Warp: a dynamic variable)
            if j == 0:
                world_update(m, wd, w, s.x)
                if wd.phase[w] == PHASE_DONE:
                    # the registers hold the final state and are written back below: no copy step
                    wd.phase[w] = PHASE_FROZEN
                code = wd.step[w] * 8 + wd.phase[w]
            code = wp.tile_from_thread(shape=1, value=code, thread_idx=0, storage="shared")[0]
            phase = code % 8
            if phase >= PHASE_DONE:
                break  # DONE: the registers hold the final state; FROZEN: nothing to do
            step = code // 8 - 1  # world_update already advanced the step counter
            if k % 2 == 0:
                xj, vj, cj = _fused_node(m, wd, s, w, j, own, phase, step, ta, tb, xj, vj, cj)
            else:
                xj, vj, cj = _fused_node(m, wd, s, w, j, own, phase, step, tb, ta, xj, vj, cj)
        if own:
            s.x[w, j] = xj
            s.v[w, j] = vj
            s.xc[w, j] = cj

    return rollout_fused


def block_dim(n_nodes: int) -> int:
    """Threads per block: the node count rounded up to whole warps."""
    return 32 * ((n_nodes + 31) // 32)


def launch_fused(m, wd, s, nworld: int, n_nodes: int, n_steps: int, device, min_blocks: int = 1):
    """n_steps of every world in one launch (one block per world)."""
    wp.launch_tiled(fused_kernel(n_nodes, min_blocks), dim=[nworld], inputs=[m, wd, s, n_steps],
                    block_dim=block_dim(n_nodes), device=device)


__all__ = ["fused_kernel", "launch_fused", "block_dim"]
