"""Warp structs shared by the kernels: the model (shared by all worlds), the per-world data, the state.

Phases and status bits are data (so that a captured CUDA graph needs no host branch):
FREE -> THRUST -> CLOSING -> DONE (the step that copies the final state into both buffers) -> FROZEN.
"""

import warp as wp

PHASE_FREE = wp.constant(0)
PHASE_THRUST = wp.constant(1)
PHASE_CLOSING = wp.constant(2)
PHASE_DONE = wp.constant(3)
PHASE_FROZEN = wp.constant(4)

STATUS_NEVER_OPENED = wp.constant(1)
STATUS_CLOSE_TIMEOUT = wp.constant(2)
STATUS_DIVERGED = wp.constant(4)

CLOSING_WINCH = wp.constant(0)
CLOSING_CONSTANT_FORCE = wp.constant(1)

N_ANCHORS = wp.constant(12)
N_MU = wp.constant(4)


def world_block(device) -> int:
    """Threads per block of the kernels that run one thread per world (target attitude, bounds): one
    on the CPU (a launch is one task there), a whole warp on CUDA, where a block of one thread fills a
    warp of which one lane works. With the attitude rows laid out step-major (``fused.Attitude``) the
    attitude ahead of a 1,000-step launch of 2,500 worlds fell from 1.6 to 0.49 ms on an H100
    (benchmarks/NOTES.md item 37)."""
    return 1 if wp.get_device(device).is_cpu else 32


@wp.struct
class ModelData:
    """Everything that does not change during a rollout and is shared by all worlds."""

    # topology: per node, up to nbr.shape[1] links (net threads, corner thread); -1 pads
    nbr: wp.array2d(dtype=wp.int32)
    nbr_rest: wp.array2d(dtype=float)
    nbr_k: wp.array2d(dtype=float)
    nbr_c: wp.array2d(dtype=float)
    # each link once (fused kernel, model._lanes): the other end of the link a node owns in lane s
    # (-1 pads) and its constants, and the owner of the link it receives in lane s (-1 pads)
    own_other: wp.array2d(dtype=wp.int32)
    own_rest: wp.array2d(dtype=float)
    own_k: wp.array2d(dtype=float)
    own_c: wp.array2d(dtype=float)
    in_src: wp.array2d(dtype=wp.int32)
    # per node
    inv_mass: wp.array(dtype=float)
    mass: wp.array(dtype=float)
    radius: wp.array(dtype=float)
    friction: wp.array(dtype=float)
    contact_c: wp.array(dtype=float)
    anchor_slot: wp.array(dtype=wp.int32)
    # closing ring: anchor node of slot s, damping of segment s (slot s to s+1) and of its lock link
    anchor: wp.array(dtype=wp.int32)
    seg_c: wp.array(dtype=float)
    lock_c: wp.array(dtype=float)
    n_knots: int
    n_nodes: int
    # main tether (tether_node = -1: none)
    tether_node: int
    tether_anchor: wp.vec3
    tether_rest: float
    tether_k: float
    tether_c: float
    # contact against the capped cylinder (body z axis)
    contact_on: int
    k_contact: float
    friction_v: float
    cyl_radius: float
    cyl_half: float
    bound_radius: float
    # closing mechanism
    closing_law: int
    k_seg: float
    max_tension: float
    reel_speed: float
    pull_force: float
    lock_dist: float
    k_lock: float
    # timeline (steps) and triggers
    dt: float
    dt64: wp.float64
    on_step: int
    timeout_steps: int
    capture_steps: int
    open_offset: float
    close_offset: float
    close_all: int
    euler_coef: wp.vec3d  # target: the constants of Euler's equations (target.euler_coefficients)
    max_speed: float
    # recording: MU positions every rec_every steps (0 = off); knot snapshots at snap_step[k]
    rec_every: int
    snap_step: wp.array(dtype=wp.int32)


@wp.struct
class WorldData:
    """Per-world scenario, control, phase machine, target attitude and recordings (leading axis nworld)."""

    target_pos: wp.array(dtype=wp.vec3)
    thrust: wp.array2d(dtype=wp.vec3)
    step: wp.array(dtype=wp.int32)
    phase: wp.array(dtype=wp.int32)
    status: wp.array(dtype=wp.int32)
    open_step: wp.array(dtype=wp.int32)
    close_step: wp.array(dtype=wp.int32)
    end_step: wp.array(dtype=wp.int32)
    bad: wp.array(dtype=wp.int32)
    # target attitude: float64 state at t_n, float32 pose used by the node update of step n
    quat: wp.array(dtype=wp.quatd)
    omega: wp.array(dtype=wp.vec3d)
    rot: wp.array(dtype=wp.mat33)
    spin: wp.array(dtype=wp.vec3)
    # closing ring
    seg_rest0: wp.array2d(dtype=float)
    seg_rest: wp.array2d(dtype=float)
    locked: wp.array2d(dtype=wp.int32)
    lock_rest: wp.array2d(dtype=float)
    # recordings
    mu_rec: wp.array3d(dtype=wp.vec3)
    snap: wp.array3d(dtype=wp.vec3)


@wp.struct
class State:
    """Node positions and velocities, (nworld, n_nodes); knots first, then the 4 MUs.

    ``xc`` is the Kahan compensation of the position sums: a float32 coordinate of 50 m has an ulp
    of 4e-6 m, and plain accumulation of 2e-4 m steps loses up to 1 % of each step systematically
    (2.6 cm after 30 m of flight, measured); compensated, the positions stay at float32 resolution.
    """

    x: wp.array2d(dtype=wp.vec3)
    v: wp.array2d(dtype=wp.vec3)
    xc: wp.array2d(dtype=wp.vec3)
