"""Closing mechanism: winch-driven closing line through the 12 perimeter anchors, and pair locks.

Segment s joins anchor slots s and s+1 (mod 12). Winch law: a tension-only link whose natural
length shrinks at the reel speed from its length at t_close to zero, its tension capped at the
winch's stall tension. Constant-force law: an unlocked pair is pulled together with a fixed force.
A locked pair also gets a tension-only link whose natural length is its separation at locking.
"""

import warp as wp

from .types import CLOSING_WINCH, N_ANCHORS, ModelData, WorldData


@wp.func
def segment_law(m: ModelData, s: int, rest: float, locked: int, lock_rest: float, xi: wp.vec3, vi: wp.vec3,
                xj: wp.vec3, vj: wp.vec3):
    """Force on the anchor at xi from segment s (natural length ``rest``, lock state ``locked`` with
    lock link length ``lock_rest``) whose other end is at xj: closing line + lock link."""
    dx = xj - xi
    return segment_law_d(m, s, rest, locked, lock_rest, dx, wp.length(dx), vj - vi)


@wp.func
def segment_law_d(m: ModelData, s: int, rest: float, locked: int, lock_rest: float, dx: wp.vec3, d: float,
                  dv: wp.vec3):
    """``segment_law`` from the separation dx = xj - xi, its length d and dv = vj - vi. The closing line
    and the lock link share the direction e = dx / d and the separation rate (one square root and one
    division for both, the ones ``link_force`` would take); the winch's tension T is capped on the
    scalar, e min(T, stall tension) (the same force as capping the vector's length, rounded once)."""
    f = wp.vec3(0.0)
    if d > 1.0e-9:
        e = dx * (1.0 / d)
        ddot = wp.dot(dv, e)
        if m.closing_law == CLOSING_WINCH:
            if d > rest:
                f = e * wp.min(wp.max(0.0, m.k_seg * (d - rest) + m.seg_c[s] * ddot), m.max_tension)
        elif locked == 0:
            f = dx * (m.pull_force / d)
        if locked != 0 and d > lock_rest:
            f = f + e * wp.max(0.0, m.k_lock * (d - lock_rest) + m.lock_c[s] * ddot)
    return f


@wp.func
def segment_force(m: ModelData, wd: WorldData, w: int, s: int, xi: wp.vec3, vi: wp.vec3, xj: wp.vec3,
                  vj: wp.vec3):
    """``segment_law`` with segment s's state of world w."""
    return segment_law(m, s, wd.seg_rest[w, s], wd.locked[w, s], wd.lock_rest[w, s], xi, vi, xj, vj)


@wp.func
def closing_force(m: ModelData, wd: WorldData, w: int, slot: int, xi: wp.vec3, vi: wp.vec3, xp: wp.vec3,
                  vp: wp.vec3, xn: wp.vec3, vn: wp.vec3):
    """Closing force on the anchor in ring slot `slot` from its segments to the previous anchor
    (state xp, vp) and the next one (xn, vn)."""
    prev = (slot + N_ANCHORS - 1) % N_ANCHORS
    f = segment_force(m, wd, w, prev, xi, vi, xp, vp)
    f = f + segment_force(m, wd, w, slot, xi, vi, xn, vn)
    return f


@wp.func
def start_closing(m: ModelData, wd: WorldData, w: int, x: wp.array2d(dtype=wp.vec3)):
    """At t_close: every segment takes its current length as natural length."""
    for s in range(N_ANCHORS):
        a = m.anchor[s]
        b = m.anchor[(s + 1) % N_ANCHORS]
        d = wp.length(x[w, b] - x[w, a])
        wd.seg_rest0[w, s] = d
        wd.seg_rest[w, s] = d


@wp.func
def segment_update(m: ModelData, rest0: float, locked: int, lock_rest: float, elapsed: float, d: float):
    """One segment during closing, its ends d apart: reel in by elapsed * reel_speed; lock when closer
    than lock_dist (sticky). Returns (rest, locked, lock_rest)."""
    rest = wp.max(0.0, rest0 - m.reel_speed * elapsed)
    lk = locked
    lr = lock_rest
    if locked == 0 and d < m.lock_dist:
        lk = 1
        lr = d
    return rest, lk, lr


@wp.func
def update_closing(m: ModelData, wd: WorldData, w: int, elapsed: float, x: wp.array2d(dtype=wp.vec3)):
    """During closing: ``segment_update`` of every segment of world w."""
    for s in range(N_ANCHORS):
        a = m.anchor[s]
        b = m.anchor[(s + 1) % N_ANCHORS]
        d = wp.length(x[w, b] - x[w, a])
        rest, lk, lr = segment_update(m, wd.seg_rest0[w, s], wd.locked[w, s], wd.lock_rest[w, s], elapsed, d)
        wd.seg_rest[w, s] = rest
        wd.locked[w, s] = lk
        wd.lock_rest[w, s] = lr
