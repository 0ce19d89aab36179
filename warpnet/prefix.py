"""The shared free-flight prefix (``integrator.shared_prefix``): the steps before thrust-on, stepped
once per simulator instead of once per world.

Until t_on every world starts from the same packed net with the same MU ejection, its thrusters are
off and the main tether is anchored at the same place. What tells two worlds apart is their target:
its contact (a node inside the target's bounding sphere) and the t_open plane (MU centroid below
Z_D + open_offset); the target's own attitude does not depend on the net. So:

1. one world, with contact off, is stepped from t = 0 to the thrust-on step S, tracking a box around
   all its nodes and the least MU centroid height: on the CPU reference path at every step (one
   launch, ``kernels.integrate.prefix_rollout``), else every ``SAMPLE_EVERY`` steps between launches
   (``kernels.prefix.swept_bounds``);
2. between two samples a node moves at most ``SAMPLE_EVERY * dt * PREFIX_MAX_SPEED`` (the prefix
   world runs with that divergence speed: a faster node marks it diverged, and it is stepped again
   with ``integrator.max_speed``; a diverged prefix is not used), so the sampled box inflated by that
   distance holds every node at every step, and the sampled centroid minimum less it bounds the
   centroid;
3. a world whose target's bounding sphere stays outside the inflated box (or contact is off) and whose
   t_open plane stays below the centroid bound feels exactly the forces of the prefix world and
   records no t_open before S: it starts at step S from the prefix state (positions, velocities and
   their Kahan compensations, the recordings made so far), its attitude advanced by S steps of the
   same RK4 (``kernels.prefix.attitude_advance``). The run is then bit for bit the one from t = 0
   (tests/test_prefix.py); the other worlds of the batch are stepped from t = 0 to S together first,
   so that the whole batch goes on from S in step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from kernels import integrate as _integrate
from kernels import prefix as _kprefix
from kernels import types as _types

from .params import SPACE

SAMPLE_EVERY = 50  # steps between two samples of the prefix world's bounds
# m/s: the prefix world's divergence speed (its nodes peak near 8 m/s on the reference net), so that a
# node moves at most SAMPLE_EVERY * dt * 25 m/s = 0.125 m between two samples; if it is exceeded, the
# prefix is stepped again with integrator.max_speed
PREFIX_MAX_SPEED = 25.0
MARGIN = 1.0e-3  # m: kept clear of the bounding sphere and the t_open plane beyond the float32 rounding


@dataclass
class SharedPrefix:
    """The state of every eligible world at the thrust-on step ``steps``."""

    steps: int
    x: np.ndarray  # (n_nodes, 3) float32 positions
    v: np.ndarray  # velocities
    xc: np.ndarray  # Kahan compensations of the positions
    mu_rec: np.ndarray | None  # (frames, 4, 3): the MU recordings made before ``steps``
    snap: np.ndarray | None  # (snapshots, n_nodes, 3): the snapshots taken before ``steps``
    lo: np.ndarray  # (3,) the swept box of every node, inflated by ``reach``
    hi: np.ndarray
    zc_min: float  # the least MU centroid height less ``reach``
    reach: float  # m: the most a node moves between two samples
    speed_cap: float  # m/s: the prefix world's divergence speed (no node was faster)
    bound_radius: float  # m: a node farther than this from a target's CoM feels no contact
    contact_on: bool
    open_offset: float

    def eligible(self, scen: np.ndarray) -> np.ndarray:
        """(n,) bool: the worlds of ``scen`` ((n, 18) scenarios) that may start from the prefix."""
        return self.clear_of(SPACE.to_si(scen)[:, 0:3])

    def clear_of(self, P: np.ndarray) -> np.ndarray:
        """(n,) bool: whether a target with CoM at P ((n, 3), m) can act on no node before thrust-on:
        its bounding sphere misses the swept box and its t_open plane stays below the MU centroid."""
        P = np.asarray(P, dtype=np.float64)
        ok = self.zc_min > P[:, 2] + self.open_offset + MARGIN
        if self.contact_on:
            gap = np.linalg.norm(np.maximum(np.maximum(self.lo - P, P - self.hi), 0.0), axis=1)
            ok &= gap > self.bound_radius + MARGIN
        return ok

    def start(self, batch, stepped: np.ndarray | None = None) -> None:
        """Put a fresh batch (every world at step 0) at the end of the prefix. The worlds ``stepped``
        ((n,) bool: those not ``eligible``) are stepped there from t = 0 instead, all together, so
        that the whole batch goes on from step ``steps`` in step."""
        if batch.steps != 0:
            raise ValueError(f"a batch starts from the prefix only at step 0; it is at step {batch.steps}")
        own = None
        if stepped is not None and stepped.any():
            own = type(batch)(batch.sim, batch.scen[stepped], batch.rec_every, batch._snap_steps)
            own.advance(self.steps)
        n, wd = batch.n, batch.wd
        for arr, val in ((batch.a.x, self.x), (batch.a.v, self.v), (batch.a.xc, self.xc)):
            arr.assign(np.ascontiguousarray(np.broadcast_to(val, (n, *val.shape))))
        if self.mu_rec is not None:
            wd.mu_rec.assign(np.ascontiguousarray(np.broadcast_to(self.mu_rec, (n, *self.mu_rec.shape))))
        if self.snap is not None:
            wd.snap.assign(np.ascontiguousarray(np.broadcast_to(self.snap, (n, *self.snap.shape))))
        wd.step.fill_(self.steps)
        wp.launch(_kprefix.attitude_advance, dim=n, inputs=[batch.m, wd, self.steps], device=batch.device,
                  block_dim=1)
        batch.steps = self.steps
        if own is not None:
            batch.load_rows(own, np.flatnonzero(stepped))


def compute(sim, rec_every: int, snap_steps: np.ndarray) -> SharedPrefix | None:
    """Step the prefix world of ``sim`` to thrust-on; None where there is no prefix to share (thrust
    from t = 0) or the prefix world diverged."""
    cfg = sim.cfg
    S = sim.model.steps(cfg.mission.t_on)
    if S < SAMPLE_EVERY:
        return None
    for cap in dict.fromkeys((min(PREFIX_MAX_SPEED, cfg.integrator.max_speed), cfg.integrator.max_speed)):
        p = _step_prefix(sim, rec_every, snap_steps, S, cap)
        if p is not None:
            return p
    return None


def _step_prefix(sim, rec_every: int, snap_steps: np.ndarray, S: int, cap: float) -> SharedPrefix | None:
    """The prefix world stepped to S, a node faster than ``cap`` (m/s) marking it diverged."""
    from .simulator import Batch

    cfg, nm, dev = sim.cfg, sim.model, sim.device
    b = Batch(sim, SPACE.mean[None, :], rec_every, snap_steps)
    b.m = sim._device_model(rec_every, snap_steps, contact=False, max_speed=cap)  # its target must not act
    lo = wp.full(3, np.inf, dtype=float, device=dev)
    hi = wp.full(3, -np.inf, dtype=float, device=dev)
    zc = wp.full(1, np.inf, dtype=float, device=dev)

    def sample():
        wp.launch(_kprefix.swept_bounds, dim=nm.n_nodes, inputs=[b.a.x, nm.n_knots, lo, hi, zc], device=dev,
                  block_dim=1)

    if b.fused or dev != "cpu":
        sample()
        while b.steps < S:
            b.advance(min(SAMPLE_EVERY, S - b.steps))
            sample()
        # x' = x + dt v' with |v'| <= cap on every step of a world not flagged diverged
        reach = SAMPLE_EVERY * cfg.integrator.dt * cap * (1 + 1e-6)
    else:  # one launch, bounds at every step
        wp.launch(_integrate.prefix_rollout, dim=1, inputs=[b.m, b.wd, b.a, b.b, S, lo, hi, zc], device=dev,
                  block_dim=1)
        if S % 2:
            b.a, b.b = b.b, b.a
        b.steps = S
        reach = 0.0
    w = b.world()
    if w["bad"][0] or w["status"][0] & _types.STATUS_DIVERGED or w["phase"][0] != _types.PHASE_FREE:
        return None
    x, v = b.state()
    return SharedPrefix(
        steps=S, x=x[0], v=v[0], xc=b.a.xc.numpy()[0].copy(),
        mu_rec=b.wd.mu_rec.numpy()[0].copy() if rec_every else None,
        snap=b.wd.snap.numpy()[0].copy() if len(snap_steps) else None,
        lo=lo.numpy().astype(np.float64) - reach, hi=hi.numpy().astype(np.float64) + reach,
        zc_min=float(zc.numpy()[0]) - reach, reach=reach, speed_cap=cap, bound_radius=float(b.m.bound_radius),
        contact_on=bool(cfg.contact.enabled), open_offset=cfg.mission.open_offset)
