"""Per-world phase machine: thrust on, t_open / t_close planes, closing start, t_end, divergence,
target attitude for the step, and the recordings. Runs once per world at the start of each step."""

import warp as wp

from .closing import start_closing, update_closing
from .target import pose_f32, rotation_step
from .types import (
    N_MU,
    PHASE_CLOSING,
    PHASE_DONE,
    PHASE_FREE,
    PHASE_FROZEN,
    PHASE_THRUST,
    STATUS_CLOSE_TIMEOUT,
    STATUS_DIVERGED,
    STATUS_NEVER_OPENED,
    ModelData,
    WorldData,
)


@wp.func
def record(m: ModelData, wd: WorldData, w: int, step: int, x: wp.array2d(dtype=wp.vec3)):
    """MU positions every rec_every steps; all knots at the snapshot steps."""
    if m.rec_every > 0:
        if step % m.rec_every == 0:
            frame = step / m.rec_every
            if frame < wd.mu_rec.shape[1]:
                for k in range(N_MU):
                    wd.mu_rec[w, frame, k] = x[w, m.n_knots + k]
    for k in range(m.snap_step.shape[0]):
        if m.snap_step[k] == step:
            for i in range(m.n_nodes):
                wd.snap[w, k, i] = x[w, i]


EVENT_NONE = wp.constant(0)
EVENT_CLOSE = wp.constant(1)  # closing starts at this step
EVENT_END = wp.constant(2)  # t_end reached: the world is DONE


@wp.func
def mu_planes(z0: float, z1: float, z2: float, z3: float):
    """The MU heights the trigger planes test: (centroid z, highest z)."""
    zc = 0.25 * (((z0 + z1) + z2) + z3)
    zmax = wp.max(wp.max(wp.max(z0, z1), z2), z3)
    return zc, zmax


@wp.func
def planes_needed(m: ModelData, step: int, phase: int, open_step: int):
    """Whether ``phase_logic`` at this step reads the MU heights: while t_open is not recorded, during
    THRUST, and at thrust-on. Otherwise its result does not depend on them."""
    return open_step < 0 or phase == PHASE_THRUST or (phase == PHASE_FREE and step >= m.on_step)


@wp.func
def phase_logic(m: ModelData, step: int, phase: int, status: int, open_step: int, close_step: int,
                end_step: int, pz: float, zc: float, zmax: float):
    """The phase machine of one active world at step n: t_open, thrust on, t_close (plane or
    timeout), t_end. ``pz``: target CoM height; ``zc``, ``zmax``: from ``mu_planes``.
    Returns (phase, status, open_step, close_step, end_step, event)."""
    event = EVENT_NONE
    if open_step < 0 and zc < pz + m.open_offset:
        open_step = step
    if phase == PHASE_FREE and step >= m.on_step:
        phase = PHASE_THRUST
    if phase == PHASE_THRUST:
        zt = zc
        if m.close_all != 0:
            zt = zmax
        crossed = zt < pz - m.close_offset
        if crossed or step >= m.on_step + m.timeout_steps:
            phase = PHASE_CLOSING
            close_step = step
            end_step = step + m.capture_steps
            event = EVENT_CLOSE
            if not crossed:
                status = status | STATUS_CLOSE_TIMEOUT
    if phase == PHASE_CLOSING and step >= end_step:
        if open_step < 0:
            status = status | STATUS_NEVER_OPENED
        phase = PHASE_DONE
        event = EVENT_END
    return phase, status, open_step, close_step, end_step, event


@wp.func
def world_update(m: ModelData, wd: WorldData, w: int, x: wp.array2d(dtype=wp.vec3)):
    """Advance the phase machine of world w from the state x at t_n = step * dt."""
    phase = wd.phase[w]
    if phase == PHASE_DONE:
        # the node update of the DONE step copied the final state into the other buffer
        wd.phase[w] = PHASE_FROZEN
        return
    if phase == PHASE_FROZEN:
        return
    step = wd.step[w]
    if wd.bad[w] != 0:
        wd.status[w] = wd.status[w] | STATUS_DIVERGED
        wd.phase[w] = PHASE_DONE
        return
    record(m, wd, w, step, x)
    k = m.n_knots
    zc, zmax = mu_planes(x[w, k][2], x[w, k + 1][2], x[w, k + 2][2], x[w, k + 3][2])
    phase, status, open_step, close_step, end_step, event = phase_logic(
        m, step, phase, wd.status[w], wd.open_step[w], wd.close_step[w], wd.end_step[w],
        wd.target_pos[w][2], zc, zmax)
    wd.phase[w] = phase
    wd.status[w] = status
    wd.open_step[w] = open_step
    wd.close_step[w] = close_step
    wd.end_step[w] = end_step
    if event == EVENT_END:
        return
    if event == EVENT_CLOSE:
        start_closing(m, wd, w, x)
    if phase == PHASE_CLOSING:
        update_closing(m, wd, w, float(step - close_step) * m.dt, x)
    # target pose for this step's node update, then advance the attitude to t_{n+1}
    q = wd.quat[w]
    om = wd.omega[w]
    rot, spin = pose_f32(q, om)
    wd.rot[w] = rot
    wd.spin[w] = spin
    q, om = rotation_step(q, om, m.euler_coef, m.dt64)
    wd.quat[w] = q
    wd.omega[w] = om
    wd.step[w] = step + 1
