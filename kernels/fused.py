"""Fused stepping: one world per thread block, its state on chip, many steps per launch, one barrier
per step.

The reference path (``integrate``) reads and writes every node's position and velocity in global
memory twice per step (double buffer) and needs two launches per step; its world update (phase
machine, closing ring, target attitude) runs on one thread per world. Here:

- thread j owns node j: its (x, v, Kahan compensation), its links (neighbour indices, rest lengths,
  stiffness, damping) and its constants live in registers for the whole launch;
- the block shares one double-buffered shared-memory tile of packed (x, v) rows, written once per
  step by ``tile_scatter_masked``, whose barrier is the only one of the step;
- the world's phase machine (``triggers.phase_logic``) runs redundantly in every thread on the MU
  rows of the tile: every thread reaches the same decision, so no broadcast is needed;
- each anchor thread keeps the state of its two closing segments (``closing.segment_update``) in
  registers, computed redundantly by both ends of a segment from the same tile rows;
- the target attitude (float64 RK4, ``target.rotation_step``) runs one step ahead on the first two
  lanes of an extra warp, overlapping the node update, and reaches the nodes through two extra rows
  of the tile (rotation rows and spin);
- a diverged node (non-finite or too fast) keeps its flag in a register and publishes it to global
  memory (``wd.bad``) at steps n = BAD_EVERY/2 (mod BAD_EVERY); every thread reads the flag at steps
  n = 0 (mod BAD_EVERY) and at the start of a launch. Reads and writes are then always separated by
  a barrier (no thread can see a flag that another has not), the steps are global (the result does
  not depend on how a run is split into launches), and a diverged world is frozen within
  2 BAD_EVERY steps instead of at the next step, and reported diverged as on the reference path.

The physics is the same functions as ``integrate`` and ``triggers`` (``local_force``, ``link_force``,
``segment_law``, ``segment_update``, ``phase_logic``, ``euler_update``, ``rotation_step``) in the same
order, so every world that does not diverge agrees with the reference kernels bit for bit
(tests/test_fused.py).
"""

from __future__ import annotations

import functools
import os

import warp as wp

from .closing import segment_law, segment_update
from .integrate import euler_update, local_force, mu_thrust
from .target import pose_f32, rotation_step
from .threads import link_force
from .triggers import EVENT_CLOSE, EVENT_END, mu_planes, phase_logic
from .types import (
    N_ANCHORS,
    PHASE_CLOSING,
    PHASE_DONE,
    PHASE_FROZEN,
    STATUS_DIVERGED,
    ModelData,
    State,
    WorldData,
)

vec6 = wp.types.vector(length=6, dtype=float)

BAD_EVERY = 8  # steps between two reads of a world's divergence flag
# registers per thread on CUDA (0: launch bounds); WARPNET_FUSED_REGS overrides it (tuning runs)
MAX_REGISTERS = int(os.environ.get("WARPNET_FUSED_REGS", "0"))


@wp.func
def _x(p: vec6):
    return wp.vec3(p[0], p[1], p[2])


@wp.func
def _v(p: vec6):
    return wp.vec3(p[3], p[4], p[5])


@functools.cache
def fused_kernel(n_nodes: int, degree: int, max_registers: int = 0):
    """The fused rollout kernel for nets of ``n_nodes`` nodes with at most ``degree`` links per node
    (both compile-time: the tile size and the unrolled link loop). ``max_registers`` > 0 caps the
    registers per thread (CUDA ``__maxnreg__``); 0 uses ``__launch_bounds__(block, 1)``."""
    threads = block_dim(n_nodes)
    opts = {"cuda_max_registers": max_registers} if max_registers else {"launch_bounds": (threads, 1)}
    att0 = threads - 32  # the attitude lanes: the first two of the last warp, which owns no node
    rot_row = n_nodes  # tile rows n_nodes and n_nodes + 1: rotation rows 0-1, rotation row 2 + spin
    rows = n_nodes + 2
    ivec = wp.types.vector(length=degree, dtype=wp.int32)
    fvec = wp.types.vector(length=degree, dtype=float)

    @wp.kernel(module="unique", enable_backward=False, **opts)
    def rollout_fused(m: ModelData, wd: WorldData, s: State, n_steps: int):
        w, j = wp.tid()
        own = j < n_nodes
        att = j >= att0 and j < att0 + 2
        i = wp.min(j, n_nodes - 1)  # a valid node index for the loads of non-owning lanes
        # the world's phase machine (every thread holds a copy)
        phase = wd.phase[w]
        if phase == PHASE_DONE:
            # a DONE world (reference-path handoff): its state is final in this buffer
            if j == 0:
                wd.phase[w] = PHASE_FROZEN
            return
        if phase == PHASE_FROZEN:
            return
        step = wd.step[w]
        status = wd.status[w]
        open_step = wd.open_step[w]
        close_step = wd.close_step[w]
        end_step = wd.end_step[w]
        center = wd.target_pos[w]
        # this node: state, links and constants
        xj = s.x[w, i]
        vj = s.v[w, i]
        cj = s.xc[w, i]
        nb = ivec()
        rest = fvec()
        kl = fvec()
        cl = fvec()
        for k in range(degree):
            nb[k] = m.nbr[i, k]
            rest[k] = m.nbr_rest[i, k]
            kl[k] = m.nbr_k[i, k]
            cl[k] = m.nbr_c[i, k]
        thrust = mu_thrust(m, wd, w, i)
        is_mu = own and j >= m.n_knots
        # closing ring: an anchor holds its previous segment (sp) and its own (sn = slot)
        slot = int(-1)  # noqa: UP018 (Warp: a dynamic variable)
        if own:
            slot = m.anchor_slot[i]
        sp = int(0)  # noqa: UP018
        sn = int(0)  # noqa: UP018
        ap = int(0)  # noqa: UP018
        an = int(0)  # noqa: UP018
        r0p = float(0.0)  # noqa: UP018
        r0n = float(0.0)  # noqa: UP018
        rp = float(0.0)  # noqa: UP018
        rn = float(0.0)  # noqa: UP018
        lkp = int(0)  # noqa: UP018
        lkn = int(0)  # noqa: UP018
        lrp = float(0.0)  # noqa: UP018
        lrn = float(0.0)  # noqa: UP018
        if slot >= 0:
            sn = slot
            sp = (slot + N_ANCHORS - 1) % N_ANCHORS
            ap = m.anchor[sp]
            an = m.anchor[(slot + 1) % N_ANCHORS]
            r0p = wd.seg_rest0[w, sp]
            r0n = wd.seg_rest0[w, sn]
            rp = wd.seg_rest[w, sp]
            rn = wd.seg_rest[w, sn]
            lkp = wd.locked[w, sp]
            lkn = wd.locked[w, sn]
            lrp = wd.lock_rest[w, sp]
            lrn = wd.lock_rest[w, sn]
        # target attitude at t_n (the attitude lanes advance it one step ahead of the nodes)
        q = wd.quat[w]
        om = wd.omega[w]
        rot, spin = pose_f32(q, om)
        row = vec6()
        if own:
            row = vec6(xj[0], xj[1], xj[2], vj[0], vj[1], vj[2])
        elif j == att0:
            row = vec6(rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0], rot[1, 1], rot[1, 2])
        elif j == att0 + 1:
            row = vec6(rot[2, 0], rot[2, 1], rot[2, 2], spin[0], spin[1], spin[2])
        tile = wp.tile_zeros(shape=(2, rows), dtype=vec6, storage="shared")
        dst = j
        if att:
            dst = rot_row + j - att0
        my_bad = int(0)  # noqa: UP018
        flagged = wd.bad[w]  # from earlier launches: read before the barrier below, so before any write
        wp.tile_scatter_masked(tile, 0, dst, row, own or att)
        for k in range(n_steps):
            b = k % 2
            if k > 0 and step % BAD_EVERY == 0:
                flagged = wd.bad[w]
            if flagged != 0:
                status = status | STATUS_DIVERGED
                phase = PHASE_DONE
                break
            # recordings at t_n
            if m.rec_every > 0 and is_mu:
                if step % m.rec_every == 0:
                    frame = step / m.rec_every
                    if frame < wd.mu_rec.shape[1]:
                        wd.mu_rec[w, frame, j - m.n_knots] = xj
            if own:
                for ks in range(m.snap_step.shape[0]):
                    if m.snap_step[ks] == step:
                        wd.snap[w, ks, j] = xj
            # the phase machine on the MU rows
            nk = m.n_knots
            zc, zmax = mu_planes(tile[b, nk][2], tile[b, nk + 1][2], tile[b, nk + 2][2], tile[b, nk + 3][2])
            phase, status, open_step, close_step, end_step, event = phase_logic(
                m, step, phase, status, open_step, close_step, end_step, center[2], zc, zmax)
            if event == EVENT_END:
                break
            # the anchors' two segments
            pp = vec6()
            pn = vec6()
            if slot >= 0 and phase == PHASE_CLOSING:
                pp = tile[b, ap]
                pn = tile[b, an]
                dp = wp.length(xj - _x(pp))
                dn = wp.length(_x(pn) - xj)
                if event == EVENT_CLOSE:
                    r0p = dp
                    r0n = dn
                elapsed = float(step - close_step) * m.dt
                rp, lkp, lrp = segment_update(m, r0p, lkp, lrp, elapsed, dp)
                rn, lkn, lrn = segment_update(m, r0n, lkn, lrn, elapsed, dn)
            # this node's step
            xn = xj
            vn = vj
            cn = cj
            if own:
                rot_n = wp.mat33(0.0)
                spin_n = wp.vec3(0.0)
                r = xj - center
                if wp.dot(r, r) < m.bound_radius * m.bound_radius:
                    ra = tile[b, rot_row]
                    rb = tile[b, rot_row + 1]
                    rot_n = wp.mat33(ra[0], ra[1], ra[2], ra[3], ra[4], ra[5], rb[0], rb[1], rb[2])
                    spin_n = wp.vec3(rb[3], rb[4], rb[5])
                f = local_force(m, j, phase, xj, vj, thrust, center, rot_n, spin_n)
                for k2 in range(degree):
                    if nb[k2] >= 0:
                        p = tile[b, nb[k2]]
                        f = f + link_force(xj, vj, _x(p), _v(p), rest[k2], kl[k2], cl[k2])
                if slot >= 0 and phase == PHASE_CLOSING:
                    # summed as in closing.closing_force, so that the rounding is the same
                    fp = segment_law(m, sp, rp, lkp, lrp, xj, vj, _x(pp), _v(pp))
                    f = f + (fp + segment_law(m, sn, rn, lkn, lrn, xj, vj, _x(pn), _v(pn)))
                xn, vn, cn, bad = euler_update(m, j, xj, vj, cj, f)
                my_bad = my_bad | bad
                if my_bad != 0 and step % BAD_EVERY == BAD_EVERY // 2:
                    wd.bad[w] = 1
                row = vec6(xn[0], xn[1], xn[2], vn[0], vn[1], vn[2])
            elif att:
                q, om = rotation_step(q, om, m.euler_coef, m.dt64)
                pr, ps = pose_f32(q, om)
                if j == att0:
                    row = vec6(pr[0, 0], pr[0, 1], pr[0, 2], pr[1, 0], pr[1, 1], pr[1, 2])
                else:
                    row = vec6(pr[2, 0], pr[2, 1], pr[2, 2], ps[0], ps[1], ps[2])
            wp.tile_scatter_masked(tile, 1 - b, dst, row, own or att)
            xj = xn
            vj = vn
            cj = cn
            step = step + 1
        # write back: a DONE world's registers hold its final state, so it ends FROZEN
        if phase == PHASE_DONE:
            phase = PHASE_FROZEN
        if own:
            s.x[w, j] = xj
            s.v[w, j] = vj
            s.xc[w, j] = cj
            if my_bad != 0:
                wd.bad[w] = 1
        if slot >= 0:
            wd.seg_rest0[w, sn] = r0n
            wd.seg_rest[w, sn] = rn
            wd.locked[w, sn] = lkn
            wd.lock_rest[w, sn] = lrn
        if j == att0:
            # wd.rot / wd.spin (the reference path's per-step pose) are not maintained here
            wd.quat[w] = q
            wd.omega[w] = om
        if j == 0:
            wd.step[w] = step
            wd.phase[w] = phase
            wd.status[w] = status
            wd.open_step[w] = open_step
            wd.close_step[w] = close_step
            wd.end_step[w] = end_step

    return rollout_fused


def block_dim(n_nodes: int) -> int:
    """Threads per block: the node count rounded up to whole warps, plus one warp for the attitude."""
    return 32 * ((n_nodes + 31) // 32) + 32


def launch_fused(m, wd, s, nworld: int, n_nodes: int, n_steps: int, device):
    """n_steps of every world in one launch (one block per world)."""
    kernel = fused_kernel(n_nodes, int(m.nbr.shape[1]), MAX_REGISTERS)
    wp.launch_tiled(kernel, dim=[nworld], inputs=[m, wd, s, n_steps], block_dim=block_dim(n_nodes),
                    device=device)


__all__ = ["fused_kernel", "launch_fused", "block_dim", "BAD_EVERY"]
