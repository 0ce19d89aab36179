"""Fused stepping: one world per thread block, its state on chip, many steps per launch, two
barriers per step.

The reference path (``integrate``) reads and writes every node's position and velocity in global
memory twice per step (double buffer) and needs two launches per step; its world update (phase
machine, closing ring, target attitude) runs on one thread per world. Here:

- thread t owns nodes t, t + tn, ... (``npt`` nodes per thread, tn threads in whole warps); the block
  shares a double-buffered shared-memory tile of packed (x, v) rows, written once per step by
  ``tile_scatter_masked`` (one call, hence one barrier, per node of a thread); a node's Kahan
  compensation stays in its thread's registers;
- each link is evaluated once, in one of its owner's two lanes (``model._lanes``); the other end adds
  the negated force, which is bit for bit the force evaluated from that end (``link_force`` is
  antisymmetric in IEEE arithmetic), from a place in the force tile known at compile time (the lane),
  summed in the reference kernels' slot order (``NetModel.nbr`` is in lane order); the lane tables and
  link constants are read into shared memory once per launch;
- two extra warps do the world's work beside the node warps, in the step's first half: the world
  warp runs the phase machine (``triggers.phase_logic``; every lane the same, on the MU rows of the
  tile), reads the divergence flag and evaluates the 12 closing segments (lane s: segment s and its
  state, ``closing.segment_update`` and ``segment_law``); the tether warp evaluates the main tether.
  They publish the step's phase, the segment forces and the tether force in the force tile (the
  step's first barrier); an anchor adds its two segments' forces (the previous one negated) as
  ``closing.closing_force`` sums them;
- recordings (MU positions, snapshots) are written only at a launch's first step: the host starts a
  launch at every recording step (``launch_spans``), so the step loop has no recording code;
- the target attitude does not depend on the net: ``attitude_ahead`` computes the launch's poses
  (the same float64 RK4 and float32 pose as the reference path) before the launch, and the block
  reads them into shared memory ``POSE_CHUNK`` steps at a time; the MU control vectors are read once;
- the shared world of ``warpnet.prefix`` runs a compile-time variant (``sample_every``) whose node
  threads also write their positions every ``sample_every`` steps to ``Samples``, so that its bounds
  need no launch per sample;
- a diverged node (non-finite or too fast) keeps its flag in a register and publishes it to global
  memory (``wd.bad``) at steps n = BAD_EVERY/2 (mod BAD_EVERY); the world warp reads it for steps
  n = 0 (mod BAD_EVERY) (and at the start of a launch). Reads and writes are then always separated by
  a barrier, the steps are global (the result does not depend on how a run is split into launches),
  and a diverged world is frozen within 2 BAD_EVERY steps instead of at the next step, and reported
  diverged as on the reference path.

The physics is the same functions as ``integrate`` and ``triggers`` (``tether_force``,
``thrust_force``, ``near_target``, ``contact_term``, ``link_force``, ``segment_law_d``,
``segment_update``, ``phase_logic``, ``euler_scaled``, ``rotation_step``) in the same order, so
every world that does not diverge agrees with the reference kernels bit for bit (tests/test_fused.py
on the CPU; ``python -m benchmarks -k kernel_parity`` on a GPU). With ``integrator.fast_math`` the
CUDA build uses approximate float32 sqrt and division instead.
"""

from __future__ import annotations

import functools

import warp as wp

from .closing import segment_law_d, segment_update
from .integrate import contact_term, euler_scaled, near_target, tether_force
from .target import pose_f32, rotation_step
from .threads import link_force
from .thrust import thrust_force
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
POSE_CHUNK = 64  # steps of target pose read into shared memory at once (at most threads / 2)
TETHER_LANE = 32  # the lane (of the second extra warp) that evaluates the main tether
PHASE_LANE = N_ANCHORS + 1  # the world lane that publishes the step's phase


@wp.func
def _x(p: vec6):
    return wp.vec3(p[0], p[1], p[2])


@wp.func
def _v(p: vec6):
    return wp.vec3(p[3], p[4], p[5])


@wp.struct
class Attitude:
    """The target attitude of the next launch, computed ahead by ``attitude_ahead`` (leading axis the
    launch's steps 0..K, world last, so that a warp of worlds stores each step's rows at consecutive
    addresses): the pose rows the node update reads (rotation rows 0-1; rotation row 2 + spin) and the
    float64 state (q, w) at each step."""

    pose: wp.array3d(dtype=vec6)
    quat: wp.array2d(dtype=wp.quatd)
    omega: wp.array2d(dtype=wp.vec3d)


@wp.struct
class Samples:
    """Where a launch of the shared worlds (``warpnet.prefix``) leaves their sampled states: row
    row0 + ceil((n - start) / every) of ``x`` (rows, worlds, nodes) holds world w's positions at step n
    for n = start (mod every) and n = end, start <= n <= end (a stretch's samples, ``sample_every`` of
    ``fused_kernel``)."""

    x: wp.array3d(dtype=wp.vec3)
    row0: int
    start: int
    end: int


@wp.kernel(enable_backward=False)
def attitude_ahead(m: ModelData, wd: WorldData, src: Attitude, n_src: int, from_wd: int, att: Attitude,
                   n_steps: int, active: int):
    """The target attitude of world w for its next n_steps steps: exactly the sequence of poses and
    RK4 states that ``triggers.world_update`` produces step by step on the reference path. It starts
    from wd (from_wd = 1) or from the end (step n_src) of the previous launch's buffer ``src``, so that
    on a GPU it can run on a second stream while that launch runs (``Batch._attitude``). A row that is
    not launched (w >= active: waiting to join) has wd.quat, wd.omega advanced to the end, as
    ``prefix.attitude_advance`` does."""
    w = wp.tid()
    if wd.phase[w] >= PHASE_DONE:
        return
    q = wp.quatd()
    om = wp.vec3d()
    if from_wd != 0:
        q = wd.quat[w]
        om = wd.omega[w]
    else:
        q = src.quat[n_src, w]
        om = src.omega[n_src, w]
    for k in range(n_steps + 1):
        rot, spin = pose_f32(q, om)
        att.pose[k, 0, w] = vec6(rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0], rot[1, 1], rot[1, 2])
        att.pose[k, 1, w] = vec6(rot[2, 0], rot[2, 1], rot[2, 2], spin[0], spin[1], spin[2])
        att.quat[k, w] = q
        att.omega[k, w] = om
        if k < n_steps:
            q, om = rotation_step(q, om, m.euler_coef, m.dt64)
    if w >= active:
        wd.quat[w] = q
        wd.omega[w] = om


@functools.cache
def fused_kernel(n_nodes: int, npt: int = 1, fast_math: bool = False, sample_every: int = 0):
    """The fused rollout kernel for nets of ``n_nodes`` nodes whose links have a lane assignment
    (model._lanes), ``npt`` nodes per thread (all compile-time: the tile sizes and the unrolled
    loops). The launch bounds (block, 1) let ptxas use every register one block per SM leaves.
    ``fast_math``: CUDA's approximate float32 sqrt and division (IntegratorConfig.fast_math).
    ``sample_every`` > 0: the variant for the shared world of ``warpnet.prefix``, which also writes
    its states every ``sample_every`` steps to ``Samples`` (0: ``smp`` is not touched)."""
    tn = node_threads(n_nodes, npt)  # thread t owns nodes t, t + tn, ..., t + (npt - 1) tn
    threads = tn + 64  # the node warps, the world warp and the tether warp
    wl0 = tn  # the world warp, then the tether warp: the two warps that own no node
    rows = npt * tn  # state tile rows (nodes, padded)
    frows = rows + 65  # force tile rows: one per node, one per lane of the two extra warps, a zero row
    zero_row = frows - 1  # never written: the incoming force of a padding lane
    seg_row = rows  # + s: the force of closing segment s on its first anchor (world lane s)
    teth_row = rows + TETHER_LANE  # the tether's force on its node
    phase_row = rows + PHASE_LANE  # the step's phase and whether the world stops here
    mat = wp.types.matrix(shape=(npt, 3), dtype=float)
    ivec = wp.types.vector(length=npt, dtype=int)
    fvec = wp.types.vector(length=npt, dtype=float)
    vown = wp.types.vector(length=6, dtype=float)  # a force-tile row: a node's two lane forces
    chunk = min(POSE_CHUNK, threads // 2)  # steps of pose per load: one row per thread
    prows = 2 * chunk  # pose tile rows
    teth_lane = TETHER_LANE
    phase_lane = PHASE_LANE
    se = sample_every

    @wp.kernel(module="unique", enable_backward=False, launch_bounds=(threads, 1),
               module_options={"fast_math": fast_math})
    def rollout_fused(m: ModelData, wd: WorldData, s: State, att: Attitude, n_steps: int, smp: Samples):
        w, t = wp.tid()
        node = t < wl0  # a node thread (else one of the two extra warps)
        world = t >= wl0 and t < wl0 + 32  # the world warp
        lane = t - wl0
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
        center = wd.target_pos[w]
        # the world warp: every lane runs the phase machine; lane s < 12 keeps closing segment s
        status = int(0)  # noqa: UP018 (Warp: a dynamic variable)
        open_step = int(0)  # noqa: UP018
        close_step = int(0)  # noqa: UP018
        end_step = int(0)  # noqa: UP018
        sa = int(0)  # noqa: UP018
        sb = int(0)  # noqa: UP018
        r0n = float(0.0)  # noqa: UP018
        rn = float(0.0)  # noqa: UP018
        lkn = int(0)  # noqa: UP018
        lrn = float(0.0)  # noqa: UP018
        if world:
            status = wd.status[w]
            open_step = wd.open_step[w]
            close_step = wd.close_step[w]
            end_step = wd.end_step[w]
            if lane < N_ANCHORS:
                sa = m.anchor[lane]
                sb = m.anchor[(lane + 1) % N_ANCHORS]
                r0n = wd.seg_rest0[w, lane]
                rn = wd.seg_rest[w, lane]
                lkn = wd.locked[w, lane]
                lrn = wd.lock_rest[w, lane]
        # this thread's nodes: (x, v) live in the tile, the Kahan compensations in registers
        C = mat()
        slot = ivec()  # ring slot of each of this thread's nodes (-1: not an anchor)
        dtm = fvec()  # dt / m of each of this thread's nodes
        for r in range(npt):
            j = t + r * tn
            slot[r] = -1
            if j < n_nodes and node:
                C[r] = s.xc[w, j]
                slot[r] = m.anchor_slot[j]
                dtm[r] = m.inv_mass[j] * m.dt
        tile = wp.tile_zeros(shape=(2, rows), dtype=vec6, storage="shared")
        ftile = wp.tile_zeros(shape=(frows,), dtype=vown, storage="shared")
        # the lanes of each node (model._lanes), read once per launch: the other ends of its own links
        # and the owners of its incoming links (itile), its own links' rest length, k, c (ltile). A
        # padding lane needs no test in the step: its own link joins the node to itself (zero length,
        # zero force) and its incoming force is read from the zero row
        itile = wp.tile_zeros(shape=(rows,), dtype=wp.vec4i, storage="shared")
        ltile = wp.tile_zeros(shape=(rows,), dtype=vec6, storage="shared")
        # the MUs' control vectors, and the target pose of the next POSE_CHUNK steps (rotation rows
        # 0-1; rotation row 2 + spin), loaded every POSE_CHUNK steps by the whole block
        utile = wp.tile_zeros(shape=(4,), dtype=wp.vec3, storage="shared")
        ptile = wp.tile_zeros(shape=(prows,), dtype=vec6, storage="shared")
        for r in range(npt):
            j = t + r * tn
            jj = wp.min(j, n_nodes - 1)
            lanes = wp.vec4i(m.own_other[jj, 0], m.own_other[jj, 1], m.in_src[jj, 0], m.in_src[jj, 1])
            for s_ in range(2):
                if lanes[s_] < 0:
                    lanes[s_] = jj
                if lanes[2 + s_] < 0:
                    lanes[2 + s_] = zero_row
            wp.tile_scatter_masked(itile, wp.min(j, rows - 1), lanes, j < n_nodes)
            wp.tile_scatter_masked(ltile, wp.min(j, rows - 1), vec6(
                m.own_rest[jj, 0], m.own_k[jj, 0], m.own_c[jj, 0], m.own_rest[jj, 1], m.own_k[jj, 1],
                m.own_c[jj, 1]), j < n_nodes)
        wp.tile_scatter_masked(utile, wp.min(t, 3), wd.thrust[w, wp.min(t, 3)], t < 4)
        my_bad = int(0)  # noqa: UP018
        flagged = wd.bad[w]  # from earlier launches: read before the barriers below, so before any write
        flag_next = flagged  # the world warp: the flag as read at the last check step
        for r in range(npt):
            j = t + r * tn
            xr = wp.vec3(0.0)
            vr = wp.vec3(0.0)
            if j < n_nodes and node:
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
                if wp.static(se > 0):
                    if (step - smp.start) % se == 0:
                        smp.x[smp.row0 + (step - smp.start) / se, w, j] = xr
            wp.tile_scatter_masked(tile, 0, wp.min(j, rows - 1),
                                   vec6(xr[0], xr[1], xr[2], vr[0], vr[1], vr[2]), j < n_nodes and node)
        cur = int(0)  # noqa: UP018 (the tile buffer holding the current state)
        for k in range(n_steps):
            b = k % 2
            cur = b
            kp = k % chunk
            if kp == 0:
                # the target pose of steps k .. k + POSE_CHUNK - 1 (one read of global memory per row)
                pv = vec6()
                if t < prows:
                    pv = att.pose[wp.min(k + t / 2, n_steps), t % 2, w]
                wp.tile_scatter_masked(ptile, wp.min(t, prows - 1), pv, t < prows)
            fo = vown()
            if world:
                # the phase machine on the MU rows (the MU heights only while a trigger plane can fire),
                # the divergence flag (read at steps n = 0 mod BAD_EVERY) and the closing segments: the
                # node warps read the results after the barrier
                stop = int(0)  # noqa: UP018
                if k > 0 and step % BAD_EVERY == 0:
                    flagged = flag_next
                event = int(0)  # noqa: UP018
                if flagged != 0:
                    status = status | STATUS_DIVERGED
                    phase = PHASE_DONE
                    stop = 1
                else:
                    zc = float(0.0)  # noqa: UP018
                    zmax = float(0.0)  # noqa: UP018
                    if planes_needed(m, step, phase, open_step):
                        nk = m.n_knots
                        zc, zmax = mu_planes(wp.tile_extract(tile, b, nk, 2),
                                             wp.tile_extract(tile, b, nk + 1, 2),
                                             wp.tile_extract(tile, b, nk + 2, 2),
                                             wp.tile_extract(tile, b, nk + 3, 2))
                    phase, status, open_step, close_step, end_step, event = phase_logic(
                        m, step, phase, status, open_step, close_step, end_step, center[2], zc, zmax)
                    if event == EVENT_END:
                        stop = 1
                if lane < N_ANCHORS and phase == PHASE_CLOSING:
                    pa = wp.tile_extract(tile, b, sa)
                    pb = wp.tile_extract(tile, b, sb)
                    dx = _x(pb) - _x(pa)
                    dn = wp.length(dx)
                    if event == EVENT_CLOSE:
                        r0n = dn
                    elapsed = float(step - close_step) * m.dt
                    rn, lkn, lrn = segment_update(m, r0n, lkn, lrn, elapsed, dn)
                    fs = segment_law_d(m, lane, rn, lkn, lrn, dx, dn, _v(pb) - _v(pa))
                    fo[0] = fs[0]
                    fo[1] = fs[1]
                    fo[2] = fs[2]
                if lane == phase_lane:
                    fo[0] = float(phase)
                    fo[1] = float(stop)
            if lane == teth_lane and m.tether_node >= 0:
                # the main tether on its own warp, beside the world warp
                pt = wp.tile_extract(tile, b, m.tether_node)
                ft = tether_force(m, _x(pt), _v(pt))
                fo[0] = ft[0]
                fo[1] = ft[1]
                fo[2] = ft[2]
            # each link once, by its owner (model._lanes): the forces of a node's two lanes
            for r in range(npt):
                j = t + r * tn
                if j < n_nodes and node:
                    pj = wp.tile_extract(tile, b, j)
                    ids = wp.tile_extract(itile, j)
                    lc = wp.tile_extract(ltile, j)
                    p0 = wp.tile_extract(tile, b, ids[0])
                    l0 = link_force(_x(pj), _v(pj), _x(p0), _v(p0), lc[0], lc[1], lc[2])
                    p1 = wp.tile_extract(tile, b, ids[1])
                    l1 = link_force(_x(pj), _v(pj), _x(p1), _v(p1), lc[3], lc[4], lc[5])
                    fo = vown(l0[0], l0[1], l0[2], l1[0], l1[1], l1[2])
                row = j
                if not node:
                    row = rows + lane
                wp.tile_scatter_masked(ftile, wp.min(row, zero_row - 1), fo,
                                       (j < n_nodes and node) or (not node and r == 0))
            # what the world warp decided for this step
            pr = wp.tile_extract(ftile, phase_row)
            phase = int(pr[0])
            if pr[1] != 0.0:
                break
            closing = phase == PHASE_CLOSING
            # this thread's nodes
            XN = mat()
            VN = mat()
            for r in range(npt):
                j = t + r * tn
                if j < n_nodes and node:
                    pj = wp.tile_extract(tile, b, j)
                    xj = _x(pj)
                    vj = _v(pj)
                    # local_force's terms in its order, each read from shared memory only where it
                    # applies: the tether (its node), the thrust (MUs), contact (near the target; the
                    # pose rows are the same for every thread: broadcast reads)
                    f = wp.vec3(0.0)
                    if j == m.tether_node:
                        th = wp.tile_extract(ftile, teth_row)
                        f = f + wp.vec3(th[0], th[1], th[2])
                    if j >= m.n_knots:
                        f = f + thrust_force(phase, wp.tile_extract(utile, j - m.n_knots))
                    if near_target(m, xj, center):
                        pa = wp.tile_extract(ptile, 2 * kp)
                        pb = wp.tile_extract(ptile, 2 * kp + 1)
                        rot_n = wp.mat33(pa[0], pa[1], pa[2], pa[3], pa[4], pa[5], pb[0], pb[1], pb[2])
                        f = f + contact_term(m, j, xj, vj, center, rot_n, wp.vec3(pb[3], pb[4], pb[5]))
                    # the lanes in the reference kernels' slot order (own lanes, then incoming lanes):
                    # an incoming link's force is the negated force its owner evaluated, bit for bit
                    # the force evaluated from j's side; a padding lane adds a zero force (the sum is
                    # then the same as the reference kernels', which skip it)
                    ids = wp.tile_extract(itile, j)
                    lf = wp.tile_extract(ftile, j)
                    f = f + wp.vec3(lf[0], lf[1], lf[2])
                    f = f + wp.vec3(lf[3], lf[4], lf[5])
                    q0 = wp.tile_extract(ftile, ids[2])
                    f = f - wp.vec3(q0[0], q0[1], q0[2])
                    q1 = wp.tile_extract(ftile, ids[3])
                    f = f - wp.vec3(q1[3], q1[4], q1[5])
                    if closing and slot[r] >= 0:
                        # summed as in closing.closing_force (previous segment, then own), so that the
                        # rounding is the same; the previous segment's force on this end is the negated
                        # force evaluated from its first anchor
                        pp = wp.tile_extract(ftile, seg_row + (slot[r] + N_ANCHORS - 1) % N_ANCHORS)
                        po = wp.tile_extract(ftile, seg_row + slot[r])
                        fp = -wp.vec3(pp[0], pp[1], pp[2])
                        f = f + (fp + wp.vec3(po[0], po[1], po[2]))
                    xn, vn, cn, bad = euler_scaled(m, xj, vj, C[r], f, dtm[r])
                    XN[r] = xn
                    VN[r] = vn
                    C[r] = cn
                    my_bad = my_bad | bad
            if my_bad != 0 and step % BAD_EVERY == BAD_EVERY // 2:
                wd.bad[w] = 1
            if world and (step + 1) % BAD_EVERY == 0:
                flag_next = wd.bad[w]  # acted on at the next step: published at n = BAD_EVERY/2
            if wp.static(se > 0):
                s1 = step + 1 - smp.start
                if s1 % se == 0 or step + 1 == smp.end:
                    for r in range(npt):
                        j = t + r * tn
                        if j < n_nodes and node:
                            smp.x[smp.row0 + (s1 + se - 1) / se, w, j] = XN[r]
            for r in range(npt):
                j = t + r * tn
                wp.tile_scatter_masked(tile, 1 - b, wp.min(j, rows - 1), vec6(
                    XN[r][0], XN[r][1], XN[r][2], VN[r][0], VN[r][1], VN[r][2]), j < n_nodes and node)
            cur = 1 - b
            step = step + 1
        # write back: a DONE world's tile holds its final state, so it ends FROZEN
        if phase == PHASE_DONE:
            phase = PHASE_FROZEN
        for r in range(npt):
            j = t + r * tn
            if j < n_nodes and node:
                pj = wp.tile_extract(tile, cur, j)
                s.x[w, j] = _x(pj)
                s.v[w, j] = _v(pj)
                s.xc[w, j] = C[r]
        if my_bad != 0:
            wd.bad[w] = 1
        if world and lane < N_ANCHORS:
            wd.seg_rest0[w, lane] = r0n
            wd.seg_rest[w, lane] = rn
            wd.locked[w, lane] = lkn
            wd.lock_rest[w, lane] = lrn
        if world and lane == 0:
            # the attitude at the step reached (wd.rot / wd.spin, the reference path's per-step
            # pose, are not maintained here)
            wd.quat[w] = att.quat[step - step0, w]
            wd.omega[w] = att.omega[step - step0, w]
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


def block_dim(n_nodes: int, npt: int = 1) -> int:
    """Threads per block: the node-owning warps, the world warp and the tether warp."""
    return node_threads(n_nodes, npt) + 64


def attitude_buffers(nworld: int, n_steps: int, device) -> Attitude:
    """Room for ``n_steps`` steps of target attitude ahead (``attitude_ahead``)."""
    a = Attitude()
    a.pose = wp.zeros((n_steps + 1, 2, nworld), dtype=vec6, device=device)
    a.quat = wp.zeros((n_steps + 1, nworld), dtype=wp.quatd, device=device)
    a.omega = wp.zeros((n_steps + 1, nworld), dtype=wp.vec3d, device=device)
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
                 fast_math: bool = False, samples: tuple[Samples, int] | None = None):
    """n_steps (at most the attitude buffers' length, which ``attitude_ahead`` has filled) of every
    world in one fused launch (one block per world). ``samples``: (where, every) for the shared world's
    sampled states (``fused_kernel``'s ``sample_every``)."""
    smp, every = samples if samples is not None else (_no_samples(device), 0)
    kernel = fused_kernel(n_nodes, npt, fast_math, every)
    wp.launch_tiled(kernel, dim=[nworld], inputs=[m, wd, s, att, n_steps, smp],
                    block_dim=block_dim(n_nodes, npt), device=device)


@functools.cache
def _no_samples(device) -> Samples:
    smp = Samples()
    smp.x = wp.zeros((1, 1, 1), dtype=wp.vec3, device=device)
    return smp


__all__ = ["fused_kernel", "launch_fused", "launch_spans", "block_dim", "node_threads",
           "attitude_buffers", "Attitude", "Samples", "BAD_EVERY", "NODES_PER_THREAD"]
