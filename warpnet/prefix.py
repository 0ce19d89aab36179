"""The shared trajectory (``integrator.shared_prefix``): the steps that every world of a run would
take alike, stepped once per simulator instead of once per world.

Until t_on every world starts from the same packed net with the same MU ejection, its thrusters are
off and the main tether is anchored at the same place. What tells two worlds apart is their target:
its contact (a node inside the target's bounding sphere) and its trigger planes (t_open: MU
centroid below Z_D + open_offset; t_close: the MUs below Z_D - close_offset); the target's own
attitude does not depend on the net. So:

1. one world, with contact off and no trigger plane of its own, is stepped from t = 0 to the
   thrust-on step S (the **prefix**, :class:`SharedPrefix`) in stretches of one batch launch
   (``steps_per_launch``), tracking per stretch a box around all its nodes and the least MU heights
   the planes test: on the CPU reference path at every step (one launch,
   ``kernels.integrate.prefix_rollout``), else every ``SAMPLE_EVERY`` steps between launches
   (``kernels.prefix.sample_bounds``), and keeping the state at each stretch's end;
2. between two samples a node moves at most ``SAMPLE_EVERY * dt * cap`` (where bounds are sampled the
   shared world runs with the divergence speed ``cap``: a faster node marks it diverged, and a
   diverged prefix is stepped again with ``integrator.max_speed``, a diverged stretch of the trunk is
   not used), so the sampled box inflated by that distance holds every node at every step, and the
   sampled minima less it bound the MU heights;
3. a world whose target's bounding sphere stays outside the inflated box and whose planes stay below
   the MU bounds feels exactly the forces of the shared world and records no event: it starts at
   step S from the shared state (positions, velocities and their Kahan compensations, the recordings
   made so far), its attitude advanced by S steps of the same RK4 (``kernels.prefix.attitude_advance``).
   The run is then bit for bit the one from t = 0 (tests/test_prefix.py). Any other world leaves
   the shared world in the same way at the end of the last stretch its target leaves alone
   (``SharedPrefix.join_steps``; step 0 if none), and is stepped from there.

Past t_on the worlds of a run that have the same controls also thrust alike, so for each set of
controls that two or more worlds at thrust-on share a shared world goes on (the **trunk**,
:class:`Trunk`: one shared world per set, all stepped together in one batch; a Fixed-Control run
has one, the A and AB_i rows of a Saltelli design over target and control inputs share one per row
of A), cut into the launches of ``steps_per_launch`` steps that the batch makes: each world joins
the batch at the first launch boundary after which its target could act on its set's shared world
(``Trunk.depth``: its trigger planes against the MU bounds, contact against the box or, where bounds
are sampled, against every sampled node, as far as ``SAMPLE_BYTES`` keeps samples), and waits until
then. One batch holds every world of a run: its rows are ordered by the step at which they join
(``Batch.active``: only the rows that have joined are launched, and the waiting ones have only their
target attitude advanced).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from kernels import fused as _fused
from kernels import integrate as _integrate
from kernels import prefix as _kprefix
from kernels import types as _types

from .params import SPACE

SAMPLE_EVERY = 50  # steps between two samples of the shared world's bounds
# m/s: the prefix world's divergence speed (its nodes peak near 8 m/s on the reference net), so that a
# node moves at most SAMPLE_EVERY * dt * 25 m/s = 0.125 m between two samples; if it is exceeded, the
# prefix is stepped again with integrator.max_speed
PREFIX_MAX_SPEED = 25.0
# m/s: the trunk world's divergence speed past thrust-on (the thrusting reference net reaches about
# 30 m/s by the time its MUs pass the lowest target's planes): a reach of 0.3 m between two samples
TRUNK_MAX_SPEED = 60.0
SAMPLE_KEEP = True  # where bounds are sampled, the trunk keeps its samples (node-level contact test)
# bytes of kept samples at most: the stretches beyond are tested against the box (a trunk of G shared
# worlds keeps 21 x G x n_nodes x 12 bytes per stretch: 134 kB per world on the reference net)
SAMPLE_BYTES = 2 << 30
# bytes of the trunk's states at its stretch ends at most (3 x G x n_nodes x 12 bytes per stretch: 19 kB
# per world on the reference net); a trunk stops where the next stretch's would not fit
STATE_BYTES = 4 << 30
KERNEL_SAMPLES = True  # with the fused kernel its launches write the samples (else a launch per sample)
MARGIN = 1.0e-3  # m: kept clear of the bounding sphere and the planes beyond the float32 rounding
FAR = -1.0e6  # m: the shared world's target height (its planes are never crossed)


@dataclass
class SharedPrefix:
    """The prefix, cut into stretches of one batch launch [cp_steps[j - 1], cp_steps[j]]
    (cp_steps[-1] = 0, the last one ending at the thrust-on step ``steps``): per stretch a box around
    its nodes and the least MU centroid height (inflated by ``reach``), and the state at its end."""

    steps: int
    cp_steps: np.ndarray  # (J,) int
    cp_x: np.ndarray  # (J, n_nodes, 3) float32 positions at cp_steps[j]
    cp_v: np.ndarray  # velocities
    cp_xc: np.ndarray  # Kahan compensations of the positions
    cp_lo: np.ndarray  # (J, 3) the stretch's swept box of every node
    cp_hi: np.ndarray
    cp_zc: np.ndarray  # (J,) the stretch's least MU centroid height
    mu_rec: np.ndarray | None  # (frames, 4, 3): the MU recordings made before ``steps``
    snap: np.ndarray | None  # (snapshots, n_nodes, 3): the snapshots taken before ``steps``
    snap_steps: np.ndarray  # (snapshots,) int
    rec_every: int
    reach: float  # m: the most a node moves between two samples
    speed_cap: float  # m/s: the prefix world's divergence speed (no node was faster)
    bound_radius: float  # m: a node farther than this from a target's CoM feels no contact
    contact_on: bool
    open_offset: float

    @property
    def x(self) -> np.ndarray:
        """(n_nodes, 3) positions at thrust-on (``v``, ``xc`` likewise)."""
        return self.cp_x[-1]

    @property
    def v(self) -> np.ndarray:
        return self.cp_v[-1]

    @property
    def xc(self) -> np.ndarray:
        return self.cp_xc[-1]

    @property
    def lo(self) -> np.ndarray:
        """(3,) the box of every node over the whole prefix (``hi`` likewise)."""
        return self.cp_lo.min(axis=0)

    @property
    def hi(self) -> np.ndarray:
        return self.cp_hi.max(axis=0)

    @property
    def zc_min(self) -> float:
        """The least MU centroid height over the whole prefix."""
        return float(self.cp_zc.min())

    def eligible(self, scen: np.ndarray) -> np.ndarray:
        """(n,) bool: the worlds of ``scen`` ((n, 18) scenarios) that may start from the prefix."""
        return self.clear_of(SPACE.to_si(scen)[:, 0:3])

    def clear_of(self, P: np.ndarray) -> np.ndarray:
        """(n,) bool: whether a target with CoM at P ((n, 3), m) can act on no node before thrust-on:
        in every stretch its bounding sphere misses the box and its t_open plane stays below the MU
        centroid."""
        return self._depth(P) == len(self.cp_steps)

    def join_steps(self, scen: np.ndarray) -> np.ndarray:
        """(n,) int: the step at which each world of ``scen`` ((n, 18)) may leave the shared world: the
        end of the last stretch before the first one its target could act in (``steps`` for the
        ``eligible``, 0: from t = 0)."""
        d = self._depth(SPACE.to_si(scen)[:, 0:3])
        return np.where(d > 0, self.cp_steps[np.maximum(d - 1, 0)], 0)

    def _depth(self, P: np.ndarray) -> np.ndarray:
        """(n,) how many leading stretches targets with CoM at P leave alone."""
        return _depth(_clear(P, self.cp_lo, self.cp_hi, self.cp_zc, None, self.bound_radius, self.contact_on,
                             self.open_offset, 0.0))

    def start(self, batch) -> None:
        """Put a fresh batch (every world at step 0) at the end of the prefix: every world from it."""
        self.seat(batch, self.steps)
        self.admit(batch, 0, batch.n, self.steps)

    def seat(self, batch, step: int) -> None:
        """Put a fresh batch at ``step`` (0 < step <= ``steps``), no world active yet: every target's
        attitude advanced to it; ``admit`` then loads the worlds that join there."""
        if batch.steps != 0:
            raise ValueError(f"a batch starts from the prefix only at step 0; it is at step {batch.steps}")
        wd = batch.wd
        wd.step.fill_(step)
        if batch.pose:
            wp.launch(_kprefix.attitude_advance, dim=batch.n, inputs=[batch.m, wd, 0, step],
                      device=batch.device, block_dim=_types.world_block(batch.device))
        batch.steps = step
        batch.active = 0

    def admit(self, batch, lo: int, hi: int, step: int) -> None:
        """Rows [lo, hi) of ``batch`` (waiting at their initial state, their attitude kept in step)
        join the shared world at ``step`` (a ``join_steps`` value > 0, where the batch now is): its
        state there and the recordings made before it."""
        if batch.steps != step or lo != batch.active:
            raise ValueError(f"rows {lo}:{hi} join at step {step}; the batch is at step {batch.steps} with "
                             f"{batch.active} active rows")
        j = int(np.searchsorted(self.cp_steps, step))
        if j >= len(self.cp_steps) or self.cp_steps[j] != step:
            raise ValueError(f"step {step} is not the end of a stretch of the prefix")
        rec, snap = _before(self.mu_rec, self.rec_every, self.snap, self.snap_steps, step)
        _put(batch, lo, hi, self.cp_x[j], self.cp_v[j], self.cp_xc[j], rec, snap)
        batch.wd.step[lo:hi].fill_(step)
        batch.active = hi


@dataclass
class Trunk:
    """The shared trajectories past thrust-on of G groups of worlds, each with its own ``controls``
    (one shared world per group, stepped together): their states at the launch boundaries ``steps``
    (G_1 < G_2 < ..., G_j = prefix step + j * steps_per_launch; G_0: the thrust-on step) and, for each
    stretch [G_(j-1), G_j] and group, a box around all its nodes and the least MU heights, inflated by
    ``reach``. Group g's first ``usable[g]`` stretches may be used."""

    controls: np.ndarray  # (G, 9) the controls in the table's units
    steps: np.ndarray  # (J,) int
    usable: np.ndarray  # (G,) int
    states: list  # J device arrays (3 G, n_nodes) vec3: positions, velocities, compensations at steps[j]
    mu_rec: np.ndarray | None  # (G, frames, 4, 3) the MU recordings (those before steps[j] apply)
    snap: np.ndarray | None  # (G, snapshots, n_nodes, 3) likewise
    snap_steps: np.ndarray  # (snapshots,) int
    rec_every: int
    lo: np.ndarray  # (J, G, 3)
    hi: np.ndarray
    zc_min: np.ndarray  # (J, G) least MU centroid height less reach
    zt_min: np.ndarray  # (J, G) least height the t_close plane tests (highest MU, or the centroid) less reach
    reach: float
    bound_radius: float
    contact_on: bool
    open_offset: float
    close_offset: float
    world_steps: int  # world-steps the shared worlds stepped past thrust-on (all groups)
    # where bounds are sampled: the samples of the first len(samples) stretches (SAMPLE_EVERY steps
    # apart, on the device, one (per_stretch, G, n_nodes) array per stretch), so that contact is tested
    # against the nodes there, not the box (within SAMPLE_BYTES; the box beyond)
    samples: list = field(default_factory=list)
    per_stretch: int = 0

    @property
    def groups(self) -> int:
        return len(self.controls)

    def _node_depth(self, P: np.ndarray, group: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """(n,) the first stretch in which a sampled node of its group's world comes within the bounding
        radius (plus reach) of P, at most ``limit``."""
        dev = self.samples[0].device
        depth = wp.array(limit.astype(np.int32), dtype=int, device=dev)
        r = self.bound_radius + self.reach + MARGIN
        args = [wp.array(np.asarray(P, np.float32), dtype=wp.vec3, device=dev),
                wp.array(group.astype(np.int32), dtype=int, device=dev), depth, float(r * r)]
        for j, smp in enumerate(self.samples):
            wp.launch(_kprefix.sample_depth, dim=(len(P), smp.shape[2]), inputs=[smp, j, *args], device=dev,
                      block_dim=_types.world_block(dev))  # the block size warmup() loaded the module at
        return depth.numpy().astype(np.int64)

    def depth(self, P: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
        """(n,) int: how many stretches targets with CoM at P ((n, 3), m) of worlds in ``group`` ((n,)
        int; default group 0) leave alone: such a world with depth d > 0 joins its batch at
        steps[d - 1]; d = 0: at thrust-on."""
        P = np.asarray(P, dtype=np.float64)
        g = np.zeros(len(P), np.int64) if group is None else np.asarray(group, np.int64)
        J = len(self.steps)
        usable = np.arange(J)[None] < self.usable[g][:, None]  # (n, J)
        per = (self.lo.transpose(1, 0, 2)[g], self.hi.transpose(1, 0, 2)[g], self.zc_min.T[g],
               self.zt_min.T[g])
        nodes = len(self.samples) if self.contact_on else 0  # stretches tested against the sampled nodes
        # the planes everywhere, contact against the box where the nodes are not sampled
        box = _clear(P, *per, self.bound_radius, self.contact_on, self.open_offset, self.close_offset,
                     skip=nodes)
        d = _depth(box & usable)
        if nodes == 0:
            return d
        return self._node_depth(P, g, d)

    def admit(self, batch, lo: int, hi: int, d: int, group: np.ndarray | None = None) -> None:
        """Rows [lo, hi) of ``batch`` (waiting at the thrust-on state; ``Batch.advance`` kept their
        target attitude in step), of worlds in ``group`` ((hi - lo,) int; default group 0), join at
        steps[d - 1], where the batch now is: their group's state there and the recordings made
        before it."""
        G = int(self.steps[d - 1])
        if batch.steps != G or lo != batch.active:
            raise ValueError(f"rows {lo}:{hi} join at step {G}; the batch is at step {batch.steps} with "
                             f"{batch.active} active rows")
        g = np.zeros(hi - lo, np.int64) if group is None else np.asarray(group, np.int64)
        if (self.usable[g] < d).any():
            raise ValueError(f"rows {lo}:{hi} join at stretch {d}, past their group's usable stretches")
        src, ng, dev = self.states[d - 1], self.groups, batch.device
        idx = wp.array(g.astype(np.int32), dtype=int, device=dev)
        for k, arr in enumerate((batch.a.x, batch.a.v, batch.a.xc)):
            wp.launch(_kprefix.gather_rows, dim=(hi - lo, src.shape[1]), inputs=[src, k * ng, idx, arr, lo],
                      device=dev, block_dim=_types.world_block(dev))
        # the rows' groups only (a copy of hi - lo rows, not of all G groups' recordings)
        rec, snap = _before(None if self.mu_rec is None else self.mu_rec[g], self.rec_every,
                            None if self.snap is None else self.snap[g], self.snap_steps, G, axis=1)
        wd = batch.wd
        if rec is not None:
            wd.mu_rec[lo:hi].assign(rec)
        if snap is not None:
            wd.snap[lo:hi].assign(snap)
        wd.step[lo:hi].fill_(G)
        wd.phase[lo:hi].fill_(_types.PHASE_THRUST)
        batch.active = hi


def _clear(P, lo, hi, zc_min, zt_min, bound_radius, contact_on, open_offset, close_offset,
           skip: int = 0) -> np.ndarray:
    """(n, J) bool: whether targets with CoM at P ((n, 3), m) leave each of J stretches of the shared
    world alone: their bounding sphere misses its box [lo, hi] ((J, 3), or (n, J, 3): each target's
    own shared world), their t_open plane stays below its least MU centroid height zc_min and their
    t_close plane below zt_min ((J,) or (n, J); None: no t_close plane, as before thrust-on). The box
    is not tested in the first ``skip`` stretches (their sampled nodes are, ``Trunk.depth``)."""
    P = np.asarray(P, dtype=np.float64)
    z = P[:, 2:3]
    clear = zc_min > z + open_offset + MARGIN
    if zt_min is not None:
        clear &= zt_min > z - close_offset + MARGIN
    if contact_on:
        out = np.maximum(np.maximum(lo - P[:, None], P[:, None] - hi), 0.0)  # (n, J, 3)
        box = np.linalg.norm(out, axis=-1) > bound_radius + MARGIN
        box[:, :skip] = True
        clear &= box
    return clear


def _samples(steps: int) -> int:
    """Samples of a stretch of ``steps`` steps: its first state, every SAMPLE_EVERY steps on, its last."""
    return -(-steps // SAMPLE_EVERY) + 1


def _depth(clear: np.ndarray) -> np.ndarray:
    """(n,) the number of leading stretches each row of ``clear`` ((n, J) bool, ``_clear``) leaves alone."""
    return np.where(clear.all(axis=1), clear.shape[1], clear.argmin(axis=1))


def _before(mu_rec, rec_every: int, snap, snap_steps, step: int, axis: int = 0):
    """The recordings (MU frames, snapshots; along ``axis``) of the shared worlds made before ``step``;
    NaN after."""
    rec = out_snap = None
    lead = (slice(None),) * axis
    if mu_rec is not None:
        rec = mu_rec.copy()
        rec[lead + (np.arange(rec.shape[axis]) * rec_every >= step,)] = np.nan
    if snap is not None:
        out_snap = snap.copy()
        out_snap[lead + (np.asarray(snap_steps) >= step,)] = np.nan
    return rec, out_snap


def _put(batch, lo: int, hi: int, x, v, xc, mu_rec, snap) -> None:
    """Rows [lo, hi) of ``batch``: one world's state and recordings, broadcast."""
    wd = batch.wd
    pairs = [(batch.a.x, x), (batch.a.v, v), (batch.a.xc, xc)]
    pairs += [(wd.mu_rec, mu_rec)] if mu_rec is not None else []
    pairs += [(wd.snap, snap)] if snap is not None else []
    for arr, val in pairs:
        arr[lo:hi].assign(np.ascontiguousarray(np.broadcast_to(val, (hi - lo, *val.shape))))


class _Shared:
    """The shared worlds: G worlds of ``sim`` (``scen``: (G, 18) or one (18,) scenario) with contact off
    and no trigger plane of their own, stepped together in stretches whose bounds each tracks (exactly,
    or sampled and inflated by ``reach``)."""

    def __init__(self, sim, scen: np.ndarray, rec_every: int, snap_steps: np.ndarray, cap: float):
        from .simulator import Batch

        cfg, dev = sim.cfg, sim.device
        scen = np.atleast_2d(scen)
        self.sim, self.dev, self.G = sim, dev, len(scen)
        self.b = Batch(sim, scen, rec_every, snap_steps)
        self.b.wd.target_pos.assign(np.tile(np.array([[0.0, 0.0, FAR]], np.float32), (self.G, 1)))
        self.b.pose = False  # contact off: its target's attitude is never read
        self.sampled = self.b.fused or dev != "cpu"
        # exact bounds need no speed bound beyond the usual divergence test
        cap = min(cap, cfg.integrator.max_speed) if self.sampled else cfg.integrator.max_speed
        self.cap = cap
        self.b.m = sim._device_model(rec_every, snap_steps, contact=False, max_speed=cap)
        # x' = x + dt v' with |v'| <= cap on every step of a world not flagged diverged
        self.reach = SAMPLE_EVERY * cfg.integrator.dt * cap * (1 + 1e-6) if self.sampled else 0.0
        self.lo = wp.zeros((self.G, 3), dtype=float, device=dev)
        self.hi = wp.zeros((self.G, 3), dtype=float, device=dev)
        self.zp = wp.zeros((self.G, 2), dtype=float, device=dev)
        # (rows, G, n_nodes) device array: where the next stretch's sampled states are kept (compute_trunk)
        self.keep = None
        self.kept = 0
        self._scratch = None  # a stretch's samples where they are not kept (fused kernel)

    def stretch(self, end: int):
        """Step to ``end``; the bounds of every state of each world from here to there: (lo, hi) (G, 3),
        (zc_min, zmax_min) (G,), inflated by ``reach``."""
        self.bounds_into(end, self.lo, self.hi, self.zp)
        r = self.reach
        zp = self.zp.numpy().astype(np.float64) - r
        return (self.lo.numpy().astype(np.float64) - r, self.hi.numpy().astype(np.float64) + r, zp[:, 0],
                zp[:, 1])

    def bounds_into(self, end: int, lo, hi, zp) -> None:
        """Step to ``end``, the bounds of every state on the way (not inflated) left in the device
        arrays lo, hi (G, 3) and zp (G, 2): no read back to the host."""
        b, nm, dev = self.b, self.sim.model, self.dev
        lo.fill_(np.inf)
        hi.fill_(-np.inf)
        zp.fill_(np.inf)
        dims = (self.G, nm.n_nodes)
        if b.fused and KERNEL_SAMPLES and end > b.steps:
            # the fused launches write the samples themselves (at the steps the loop below samples),
            # into the kept samples or a scratch buffer: one launch per stretch instead of one per sample
            rows = _samples(end - b.steps)
            smp = _fused.Samples()
            if self.keep is not None:
                smp.x, smp.row0 = self.keep, self.kept
                self.kept += rows
            else:
                if self._scratch is None or self._scratch.shape[0] < rows:
                    self._scratch = wp.zeros((rows, *dims), dtype=wp.vec3, device=dev)
                smp.x, smp.row0 = self._scratch, 0
            smp.start, smp.end = b.steps, end
            b.samples = (smp, SAMPLE_EVERY)
            try:
                b.advance(end - b.steps)
            finally:
                b.samples = None
            wp.launch(_kprefix.sample_bounds, dim=dims,
                      inputs=[smp.x, smp.row0, rows, nm.n_knots, lo, hi, zp], device=dev,
                      block_dim=_types.world_block(dev))
        elif self.sampled:
            def sample():
                wp.launch(_kprefix.sample_bounds, dim=dims,
                          inputs=[b.a.x.reshape((1, *dims)), 0, 1, nm.n_knots, lo, hi, zp], device=dev,
                          block_dim=_types.world_block(dev))
                if self.keep is not None:
                    wp.copy(self.keep[self.kept], b.a.x)
                    self.kept += 1
            sample()
            while b.steps < end:
                b.advance(min(SAMPLE_EVERY, end - b.steps))
                sample()
        else:  # one launch, bounds at every step
            n = end - b.steps
            wp.launch(_integrate.prefix_rollout, dim=self.G, inputs=[b.m, b.wd, b.a, b.b, n, lo, hi, zp],
                      device=dev, block_dim=1)
            if n % 2:
                b.a, b.b = b.b, b.a
            b.steps = end

    def healthy(self, phase: int) -> np.ndarray:
        """(G,) bool: the shared world is in ``phase``, recorded no event and was never flagged
        diverged."""
        wd = self.b.wd
        bad, status, ph, op, cl = (getattr(wd, k).numpy() for k in
                                   ("bad", "status", "phase", "open_step", "close_step"))
        return (bad == 0) & (status & _types.STATUS_DIVERGED == 0) & (ph == phase) & (op < 0) & (cl < 0)

def compute(sim, rec_every: int, snap_steps: np.ndarray) -> SharedPrefix | None:
    """Step the prefix world of ``sim`` to thrust-on; None where there is no prefix to share (thrust
    from t = 0) or the prefix world diverged."""
    cfg = sim.cfg
    S = sim.model.steps(cfg.mission.t_on)
    if S < SAMPLE_EVERY:
        return None
    K = cfg.integrator.steps_per_launch
    tried = None
    for cap in (PREFIX_MAX_SPEED, cfg.integrator.max_speed):
        sh = _Shared(sim, SPACE.mean, rec_every, snap_steps, cap)
        if sh.cap == tried:
            break
        tried = sh.cap
        # the stretches' bounds and end states stay on the device until the prefix is done
        ends = np.minimum(np.arange(1, -(-S // K) + 1) * K, S)
        J, nn, dev = len(ends), sim.model.n_nodes, sim.device
        bl, bh = (wp.zeros((J, 1, 3), dtype=float, device=dev) for _ in range(2))
        bz = wp.zeros((J, 1, 2), dtype=float, device=dev)
        cx, cv, cxc = (wp.zeros((J, nn), dtype=wp.vec3, device=dev) for _ in range(3))
        for j, end in enumerate(ends):
            sh.bounds_into(int(end), bl[j], bh[j], bz[j])
            for dst, src in ((cx, sh.b.a.x), (cv, sh.b.a.v), (cxc, sh.b.a.xc)):
                wp.copy(dst[j], src[0])
        if not sh.healthy(_types.PHASE_FREE)[0]:
            continue
        r = sh.reach
        lo, hi = bl.numpy()[:, 0].astype(np.float64) - r, bh.numpy()[:, 0].astype(np.float64) + r
        zc = bz.numpy()[:, 0, 0].astype(np.float64) - r
        wd = sh.b.wd
        return SharedPrefix(
            steps=S, cp_steps=ends.astype(np.int64), cp_x=cx.numpy(), cp_v=cv.numpy(), cp_xc=cxc.numpy(),
            cp_lo=lo, cp_hi=hi, cp_zc=zc,
            mu_rec=wd.mu_rec.numpy()[0].copy() if rec_every else None,
            snap=wd.snap.numpy()[0].copy() if len(snap_steps) else None,
            snap_steps=np.asarray(snap_steps, np.int64), rec_every=rec_every, reach=sh.reach,
            speed_cap=sh.cap, bound_radius=float(sh.b.m.bound_radius), contact_on=bool(cfg.contact.enabled),
            open_offset=cfg.mission.open_offset)
    return None


def compute_trunk(sim, prefix: SharedPrefix, rec_every: int, snap_steps: np.ndarray,
                  controls: np.ndarray) -> Trunk | None:
    """Step the trunks of ``controls`` ((G, 9), or one (9,) row, in the table's units) on from the
    prefix, one shared world per row, together, one launch of the batch (``steps_per_launch``) at a
    time, until the close timeout, until no target of the parameter space could still leave a world
    alone (it is then frozen) or until the states kept would exceed ``STATE_BYTES``; None where no
    stretch of any world is usable."""
    cfg, nm, dev = sim.cfg, sim.model, sim.device
    K = cfg.integrator.steps_per_launch
    last = nm.steps(cfg.mission.t_on) + nm.steps(cfg.mission.close_timeout)  # the timeout step
    ms = cfg.mission
    z_low = float(SPACE.lower[SPACE.index("Z_D")])  # m: the lowest target
    close_all = ms.close_trigger == "all"
    controls = np.atleast_2d(np.asarray(controls, float))
    G = len(controls)
    scen = np.tile(SPACE.mean, (G, 1))
    scen[:, 9:18] = controls
    sh = _Shared(sim, scen, rec_every, snap_steps, TRUNK_MAX_SPEED)
    prefix.start(sh.b)
    per = _samples(K)  # samples per stretch
    stretch_bytes = per * G * nm.n_nodes * 12
    keep = sh.sampled and SAMPLE_KEEP and bool(cfg.contact.enabled)
    live = np.ones(G, bool)
    usable = np.zeros(G, np.int64)
    stepped = np.zeros(G, np.int64)  # stretches each world was stepped
    steps, states, samples, bounds = [], [], [], []
    state_bytes = 3 * G * nm.n_nodes * 12
    while sh.b.steps + K <= last and live.any() and (len(steps) + 1) * state_bytes <= STATE_BYTES:
        j = len(steps)
        sh.keep = None
        if keep and (j + 1) * stretch_bytes <= SAMPLE_BYTES:
            sh.keep, sh.kept = wp.zeros((per, G, nm.n_nodes), dtype=wp.vec3, device=dev), 0
        lo, hi, zc, zmax = sh.stretch(sh.b.steps + K)
        stepped[live] += 1
        ok = sh.healthy(_types.PHASE_THRUST)
        zt = zmax if close_all else zc
        # a divergence is flagged within 2 BAD_EVERY steps: the stretch before may hold it too
        sick = live & ~ok
        usable[sick] = max(j - 1, 0)
        # every target's planes may be crossed here
        low = live & ok & ((zc <= z_low + ms.open_offset + MARGIN) | (zt <= z_low - ms.close_offset + MARGIN))
        usable[low] = j
        stop = sick | low
        live &= ~stop
        usable[live] = j + 1
        if stop.any():  # not stepped on
            ph = sh.b.wd.phase.numpy().copy()
            ph[stop] = _types.PHASE_FROZEN
            sh.b.wd.phase.assign(ph)
        steps.append(sh.b.steps)
        st = wp.empty((3 * G, nm.n_nodes), dtype=wp.vec3, device=dev)
        for k, src in enumerate((sh.b.a.x, sh.b.a.v, sh.b.a.xc)):
            wp.copy(st[k * G:(k + 1) * G], src)
        states.append(st)
        if sh.keep is not None:
            samples.append(sh.keep)
        bounds.append((lo, hi, zc, zt))
    J = int(usable.max())
    if J == 0:
        return None
    wd = sh.b.wd
    lo, hi, zc, zt = (np.stack(c)[:J] for c in zip(*bounds, strict=True))
    return Trunk(
        controls=controls.copy(), steps=np.array(steps[:J], np.int64), usable=usable, states=states[:J],
        mu_rec=wd.mu_rec.numpy().copy() if rec_every else None,
        snap=wd.snap.numpy().copy() if len(snap_steps) else None,
        snap_steps=np.asarray(snap_steps, np.int64), rec_every=rec_every,
        lo=lo, hi=hi, zc_min=zc, zt_min=zt,
        reach=sh.reach, bound_radius=float(sh.b.m.bound_radius), contact_on=bool(cfg.contact.enabled),
        open_offset=ms.open_offset, close_offset=ms.close_offset,
        world_steps=int(stepped.sum()) * K,
        samples=samples[:J], per_stretch=per if samples else 0)
