"""Fused stepping: one world per thread block, its state on chip, many steps per launch, two
barriers per step.

The reference path (``integrate``) reads and writes every node's position and velocity in global
memory twice per step (double buffer) and needs two launches per step; its world update (phase
machine, closing ring, target attitude) runs on one thread per world. Here:

- thread t owns nodes t, t + tn, ... (``npt`` nodes per thread, tn threads); the block shares one
  double-buffered shared-memory tile of packed (x, v) rows, written once per step by
  ``tile_scatter_masked`` (one call, hence one barrier, per node of a thread); a node's Kahan
  compensation stays in its thread's registers;
- each link is evaluated once, by the end that owns it (``NetModel._owners``; at most two per node on
  the reference net), and each closing segment by the anchor it starts from, which keeps that
  segment's state (``closing.segment_update``) in registers. The forces go through a second shared
  tile (the step's second barrier); the other end of a link or segment adds the negated force, which
  is bit for bit the force evaluated from that end (``link_force`` and ``segment_law`` are
  antisymmetric in IEEE arithmetic), summed in the reference kernels' slot order;
- the world's phase machine (``triggers.phase_logic``) runs redundantly in every thread on the MU
  rows of the tile: every thread reaches the same decision, so no broadcast is needed (the MU rows
  are read only while a trigger plane can fire);
- recordings (MU positions, snapshots) are written only at a launch's first step: the host starts a
  launch at every recording step (``launch_spans``), so the step loop has no recording code;
- the target attitude does not depend on the net: ``attitude_ahead`` computes the launch's poses
  (the same float64 RK4 and float32 pose as the reference path) before the launch, and two lanes of
  an extra warp copy each step's pose into two extra tile rows one step ahead;
- a diverged node (non-finite or too fast) keeps its flag in a register and publishes it to global
  memory (``wd.bad``) at steps n = BAD_EVERY/2 (mod BAD_EVERY); every thread reads the flag at steps
  n = 0 (mod BAD_EVERY) and at the start of a launch. Reads and writes are then always separated by
  a barrier (no thread can see a flag that another has not), the steps are global (the result does
  not depend on how a run is split into launches), and a diverged world is frozen within
  2 BAD_EVERY steps instead of at the next step, and reported diverged as on the reference path.

The physics is the same functions as ``integrate`` and ``triggers`` (``local_force``, ``link_force``,
``segment_law``, ``segment_update``, ``phase_logic``, ``euler_update``, ``rotation_step``) in the same
order, so every world that does not diverge agrees with the reference kernels bit for bit
(tests/test_fused.py on the CPU; ``python -m benchmarks -k kernel_parity`` on a GPU). With
``integrator.fast_math`` the CUDA build uses approximate float32 sqrt and division instead.
"""

from __future__ import annotations

import functools

import warp as wp

from .closing import segment_law, segment_update
from .integrate import euler_update, local_force, mu_thrust
from .target import pose_f32, rotation_step
from .threads import link_force
from .triggers import EVENT_CLOSE, EVENT_END, mu_planes, phase_logic, planes_needed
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
# nodes per thread when integrator.nodes_per_thread is 0 (1: the fastest on an H100, benchmarks/NOTES.md)
NODES_PER_THREAD = 1


@wp.func
def _x(p: vec6):
    return wp.vec3(p[0], p[1], p[2])


@wp.func
def _v(p: vec6):
    return wp.vec3(p[3], p[4], p[5])


@wp.struct
class Attitude:
    """The target attitude of the next launch, computed ahead by ``attitude_ahead`` (leading axis
    nworld, then the launch's steps 0..K): the pose rows the node update reads (rotation rows 0-1;
    rotation row 2 + spin) and the float64 state (q, w) at each step."""

    pose: wp.array3d(dtype=vec6)
    quat: wp.array2d(dtype=wp.quatd)
    omega: wp.array2d(dtype=wp.vec3d)


@wp.kernel(enable_backward=False)
def attitude_ahead(m: ModelData, wd: WorldData, att: Attitude, n_steps: int):
    """The target attitude of world w for its next n_steps steps: exactly the sequence of poses and
    RK4 states that ``triggers.world_update`` produces step by step on the reference path."""
    w = wp.tid()
    if wd.phase[w] >= PHASE_DONE:
        return
    q = wd.quat[w]
    om = wd.omega[w]
    for k in range(n_steps + 1):
        rot, spin = pose_f32(q, om)
        att.pose[w, k, 0] = vec6(rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0], rot[1, 1], rot[1, 2])
        att.pose[w, k, 1] = vec6(rot[2, 0], rot[2, 1], rot[2, 2], spin[0], spin[1], spin[2])
        att.quat[w, k] = q
        att.omega[w, k] = om
        if k < n_steps:
            q, om = rotation_step(q, om, m.euler_coef, m.dt64)


@wp.func
def _tile_row(x: wp.vec3, v: wp.vec3, j: int, is_att: bool, arow: vec6, att_dst: int):
    """What a thread writes into the tile: its node's (x, v) at row j, or an attitude lane's pose row."""
    if is_att:
        return arow, att_dst
    return vec6(x[0], x[1], x[2], v[0], v[1], v[2]), j


@functools.cache
def fused_kernel(n_nodes: int, degree: int, npt: int = 1, fast_math: bool = False, n_own: int = 2):
    """The fused rollout kernel for nets of ``n_nodes`` nodes with at most ``degree`` links per node,
    ``npt`` nodes per thread (all compile-time: the tile size and the unrolled loops). The launch
    bounds (block, 1) let ptxas use every register one block per SM leaves. ``fast_math``: CUDA's
    approximate float32 sqrt and division (IntegratorConfig.fast_math); ``n_own``: the most links a
    node owns (NetModel.n_own)."""
    tn = node_threads(n_nodes, npt)  # thread t owns nodes t, t + tn, ..., t + (npt - 1) tn
    threads = tn + 32
    att0 = tn  # the attitude lanes: the first two of the last warp, which owns no node
    rot_row = npt * tn  # tile rows rot_row, rot_row + 1: rotation rows 0-1, rotation row 2 + spin
    rows = rot_row + 2
    mat = wp.types.matrix(shape=(npt, 3), dtype=float)
    # the forces of a node's owned links, then of the closing segment it starts (anchors)
    vown = wp.types.vector(length=3 * (n_own + 1), dtype=float)
    frows = npt * tn

    @wp.kernel(module="unique", enable_backward=False, launch_bounds=(threads, 1),
               module_options={"fast_math": fast_math})
    def rollout_fused(m: ModelData, wd: WorldData, s: State, att: Attitude, n_steps: int):
        w, t = wp.tid()
        is_att = t >= att0 and t < att0 + 2
        # the world's phase machine (every thread holds a copy)
        phase = wd.phase[w]
        if phase == PHASE_DONE:
            # a DONE world (reference-path handoff): its state is final in this buffer
            if t == 0:
                wd.phase[w] = PHASE_FROZEN
            return
        if phase == PHASE_FROZEN:
            return
        step0 = wd.step[w]
        step = step0
        status = wd.status[w]
        open_step = wd.open_step[w]
        close_step = wd.close_step[w]
        end_step = wd.end_step[w]
        center = wd.target_pos[w]
        # this thread's nodes: (x, v) live in the tile, the Kahan compensations in registers
        C = mat()
        slot = int(-1)  # noqa: UP018 (Warp: a dynamic variable)
        ra = int(-1)  # noqa: UP018
        for r in range(npt):
            j = t + r * tn
            if j < n_nodes:
                C[r] = s.xc[w, j]
                if m.anchor_slot[j] >= 0:
                    slot = m.anchor_slot[j]
                    ra = r
        # closing ring: an anchor owns the segment to the next anchor (an) and keeps its state; the
        # previous anchor (ap) owns the other one
        ap = int(0)  # noqa: UP018
        an = int(0)  # noqa: UP018
        r0n = float(0.0)  # noqa: UP018
        rn = float(0.0)  # noqa: UP018
        lkn = int(0)  # noqa: UP018
        lrn = float(0.0)  # noqa: UP018
        if slot >= 0:
            ap = m.anchor[(slot + N_ANCHORS - 1) % N_ANCHORS]
            an = m.anchor[(slot + 1) % N_ANCHORS]
            r0n = wd.seg_rest0[w, slot]
            rn = wd.seg_rest[w, slot]
            lkn = wd.locked[w, slot]
            lrn = wd.lock_rest[w, slot]
        tile = wp.tile_zeros(shape=(2, rows), dtype=vec6, storage="shared")
        ftile = wp.tile_zeros(shape=(frows,), dtype=vown, storage="shared")
        my_bad = int(0)  # noqa: UP018
        flagged = wd.bad[w]  # from earlier launches: read before the barriers below, so before any write
        arow = vec6()
        if is_att:
            arow = att.pose[w, 0, t - att0]
        for r in range(npt):
            j = t + r * tn
            xr = wp.vec3(0.0)
            vr = wp.vec3(0.0)
            if j < n_nodes:
                xr = s.x[w, j]
                vr = s.v[w, j]
                if flagged == 0:
                    # recordings at t_n: the host starts a launch at every recording step (launch_spans)
                    if m.rec_every > 0 and j >= m.n_knots:
                        if step % m.rec_every == 0:
                            frame = step / m.rec_every
                            if frame < wd.mu_rec.shape[1]:
                                wd.mu_rec[w, frame, j - m.n_knots] = xr
                    for ks in range(m.snap_step.shape[0]):
                        if m.snap_step[ks] == step:
                            wd.snap[w, ks, j] = xr
            row, dst = _tile_row(xr, vr, j, is_att, arow, rot_row + t - att0)
            wp.tile_scatter_masked(tile, 0, dst, row, j < n_nodes or (is_att and r == 0))
        cur = int(0)  # noqa: UP018 (the tile buffer holding the current state)
        for k in range(n_steps):
            b = k % 2
            cur = b
            if k > 0 and step % BAD_EVERY == 0:
                flagged = wd.bad[w]
            if flagged != 0:
                status = status | STATUS_DIVERGED
                phase = PHASE_DONE
                break
            # the phase machine on the MU rows
            # (the MU heights only while a trigger plane can fire: not after t_open during closing)
            zc = float(0.0)  # noqa: UP018
            zmax = float(0.0)  # noqa: UP018
            if planes_needed(m, step, phase, open_step):
                nk = m.n_knots
                zc, zmax = mu_planes(tile[b, nk][2], tile[b, nk + 1][2], tile[b, nk + 2][2],
                                     tile[b, nk + 3][2])
            phase, status, open_step, close_step, end_step, event = phase_logic(
                m, step, phase, status, open_step, close_step, end_step, center[2], zc, zmax)
            if event == EVENT_END:
                break
            closing = slot >= 0 and phase == PHASE_CLOSING
            # each link once, by its owner (NetModel._owners), and each closing segment by the anchor
            # it starts from: forces into ftile
            for r in range(npt):
                j = t + r * tn
                fo = vown()
                if j < n_nodes:
                    pj = tile[b, j]
                    for q in range(n_own):
                        o = m.own_other[j, q]
                        p = tile[b, wp.max(o, 0)]
                        lf = link_force(_x(pj), _v(pj), _x(p), _v(p), m.own_rest[j, q], m.own_k[j, q],
                                        m.own_c[j, q])
                        if o >= 0:
                            fo[3 * q + 0] = lf[0]
                            fo[3 * q + 1] = lf[1]
                            fo[3 * q + 2] = lf[2]
                    if closing and r == ra:
                        pn = tile[b, an]
                        dn = wp.length(_x(pn) - _x(pj))
                        if event == EVENT_CLOSE:
                            r0n = dn
                        elapsed = float(step - close_step) * m.dt
                        rn, lkn, lrn = segment_update(m, r0n, lkn, lrn, elapsed, dn)
                        fs = segment_law(m, slot, rn, lkn, lrn, _x(pj), _v(pj), _x(pn), _v(pn))
                        fo[3 * n_own + 0] = fs[0]
                        fo[3 * n_own + 1] = fs[1]
                        fo[3 * n_own + 2] = fs[2]
                wp.tile_scatter_masked(ftile, wp.min(j, frows - 1), fo, j < n_nodes)
            # this thread's nodes
            XN = mat()
            VN = mat()
            for r in range(npt):
                j = t + r * tn
                if j < n_nodes:
                    pj = tile[b, j]
                    xj = _x(pj)
                    vj = _v(pj)
                    rot_n = wp.mat33(0.0)
                    spin_n = wp.vec3(0.0)
                    d = xj - center
                    if wp.dot(d, d) < m.bound_radius * m.bound_radius:
                        pa = tile[b, rot_row]
                        pb = tile[b, rot_row + 1]
                        rot_n = wp.mat33(pa[0], pa[1], pa[2], pa[3], pa[4], pa[5], pb[0], pb[1], pb[2])
                        spin_n = wp.vec3(pb[3], pb[4], pb[5])
                    f = local_force(m, j, phase, xj, vj, mu_thrust(m, wd, w, j), center, rot_n, spin_n)
                    for k2 in range(degree):
                        # the slot's link force, from its owner's row (negated if j is the other end:
                        # bit for bit the force evaluated from j's side), summed in the slot order of the
                        # reference kernels; a padding slot (-1) is not added
                        code = m.slot_src[j, k2]
                        src = wp.max(code, 0) >> 1
                        pf = ftile[src / n_own]
                        which = src % n_own
                        lf = wp.vec3(pf[0], pf[1], pf[2])
                        for q in range(1, n_own):
                            if which == q:
                                lf = wp.vec3(pf[3 * q], pf[3 * q + 1], pf[3 * q + 2])
                        if (code & 1) != 0:
                            lf = -lf
                        if code >= 0:
                            f = f + lf
                    if closing and r == ra:
                        # summed as in closing.closing_force (previous segment, then own), so that the
                        # rounding is the same; the previous segment's force on this end is the negated
                        # force its owner evaluated
                        pp = ftile[ap]
                        po = ftile[j]
                        fp = -wp.vec3(pp[3 * n_own], pp[3 * n_own + 1], pp[3 * n_own + 2])
                        f = f + (fp + wp.vec3(po[3 * n_own], po[3 * n_own + 1], po[3 * n_own + 2]))
                    xn, vn, cn, bad = euler_update(m, j, xj, vj, C[r], f)
                    XN[r] = xn
                    VN[r] = vn
                    C[r] = cn
                    my_bad = my_bad | bad
            if my_bad != 0 and step % BAD_EVERY == BAD_EVERY // 2:
                wd.bad[w] = 1
            if is_att:
                arow = att.pose[w, k + 1, t - att0]  # loaded late: no register holds it across the step
            for r in range(npt):
                j = t + r * tn
                row, dst = _tile_row(XN[r], VN[r], j, is_att, arow, rot_row + t - att0)
                wp.tile_scatter_masked(tile, 1 - b, dst, row, j < n_nodes or (is_att and r == 0))
            cur = 1 - b
            step = step + 1
        # write back: a DONE world's tile holds its final state, so it ends FROZEN
        if phase == PHASE_DONE:
            phase = PHASE_FROZEN
        for r in range(npt):
            j = t + r * tn
            if j < n_nodes:
                pj = tile[cur, j]
                s.x[w, j] = _x(pj)
                s.v[w, j] = _v(pj)
                s.xc[w, j] = C[r]
        if my_bad != 0:
            wd.bad[w] = 1
        if slot >= 0:
            wd.seg_rest0[w, slot] = r0n
            wd.seg_rest[w, slot] = rn
            wd.locked[w, slot] = lkn
            wd.lock_rest[w, slot] = lrn
        if t == att0:
            # the attitude at the step reached (wd.rot / wd.spin, the reference path's per-step
            # pose, are not maintained here)
            wd.quat[w] = att.quat[w, step - step0]
            wd.omega[w] = att.omega[w, step - step0]
        if t == 0:
            wd.step[w] = step
            wd.phase[w] = phase
            wd.status[w] = status
            wd.open_step[w] = open_step
            wd.close_step[w] = close_step
            wd.end_step[w] = end_step

    return rollout_fused


def node_threads(n_nodes: int, npt: int) -> int:
    """Threads that own nodes (whole warps) for ``npt`` nodes per thread."""
    return 32 * ((n_nodes + 32 * npt - 1) // (32 * npt))


def anchors_fit(anchor_nodes, n_nodes: int, npt: int) -> bool:
    """Whether no thread would own two closing anchors (each thread keeps one anchor's segments)."""
    tn = node_threads(n_nodes, npt)
    owners = [int(a) % tn for a in anchor_nodes]
    return len(set(owners)) == len(owners)


def block_dim(n_nodes: int, npt: int = 1) -> int:
    """Threads per block: the node-owning warps plus one warp for the attitude."""
    return node_threads(n_nodes, npt) + 32


def attitude_buffers(nworld: int, n_steps: int, device) -> Attitude:
    """Room for ``n_steps`` steps of target attitude ahead (``attitude_ahead``)."""
    a = Attitude()
    a.pose = wp.zeros((nworld, n_steps + 1, 2), dtype=vec6, device=device)
    a.quat = wp.zeros((nworld, n_steps + 1), dtype=wp.quatd, device=device)
    a.omega = wp.zeros((nworld, n_steps + 1), dtype=wp.vec3d, device=device)
    return a


def launch_spans(step: int, n_steps: int, per_launch: int, rec_every: int,
                 snap_steps) -> list[tuple[int, int]]:
    """The fused launches for steps [step, step + n_steps): at most ``per_launch`` steps each, and one
    starting at every recording step (MU positions every ``rec_every`` steps, the snapshot steps),
    since the kernel records only at a launch's first step. Returns (first, end) step pairs."""
    end = step + n_steps
    cuts = set(range(step, end, per_launch))
    if rec_every > 0:
        cuts.update(range(-(-step // rec_every) * rec_every, end, rec_every))
    cuts.update(int(k) for k in snap_steps if step <= k < end)
    bounds = sorted(cuts) + [end]
    return [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]


def launch_fused(m, wd, s, att: Attitude, nworld: int, n_nodes: int, n_steps: int, npt: int, device,
                 fast_math: bool = False):
    """n_steps (at most the attitude buffers' length) of every world: the attitude ahead, then one
    fused launch (one block per world)."""
    wp.launch(attitude_ahead, dim=nworld, inputs=[m, wd, att, n_steps], device=device, block_dim=1)
    kernel = fused_kernel(n_nodes, int(m.nbr.shape[1]), npt, fast_math, int(m.own_other.shape[1]))
    wp.launch_tiled(kernel, dim=[nworld], inputs=[m, wd, s, att, n_steps], block_dim=block_dim(n_nodes, npt),
                    device=device)


__all__ = ["fused_kernel", "launch_fused", "launch_spans", "block_dim", "node_threads", "anchors_fit",
           "attitude_buffers", "Attitude", "BAD_EVERY", "NODES_PER_THREAD"]
