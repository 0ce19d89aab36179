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
    pz = wd.target_pos[w][2]
    zsum = 0.0
    zmax = -1.0e30
    for k in range(N_MU):
        z = x[w, m.n_knots + k][2]
        zsum = zsum + z
        zmax = wp.max(zmax, z)
    zc = 0.25 * zsum
    if wd.open_step[w] < 0 and zc < pz + m.open_offset:
        wd.open_step[w] = step
    if phase == PHASE_FREE and step >= m.on_step:
        phase = PHASE_THRUST
    if phase == PHASE_THRUST:
        zt = zc
        if m.close_all != 0:
            zt = zmax
        crossed = zt < pz - m.close_offset
        if crossed or step >= m.on_step + m.timeout_steps:
            phase = PHASE_CLOSING
            wd.close_step[w] = step
            wd.end_step[w] = step + m.capture_steps
            if not crossed:
                wd.status[w] = wd.status[w] | STATUS_CLOSE_TIMEOUT
            start_closing(m, wd, w, x)
    if phase == PHASE_CLOSING:
        if step >= wd.end_step[w]:
            if wd.open_step[w] < 0:
                wd.status[w] = wd.status[w] | STATUS_NEVER_OPENED
            wd.phase[w] = PHASE_DONE
            return
        update_closing(m, wd, w, float(step - wd.close_step[w]) * m.dt, x)
    wd.phase[w] = phase
    # target pose for this step's node update, then advance the attitude to t_{n+1}
    q = wd.quat[w]
    om = wd.omega[w]
    rot, spin = pose_f32(q, om)
    wd.rot[w] = rot
    wd.spin[w] = spin
    q, om = rotation_step(q, om, m.inertia, m.dt64)
    wd.quat[w] = q
    wd.omega[w] = om
    wd.step[w] = step + 1
