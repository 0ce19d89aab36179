"""Corner thrust: on from t_on until t_close (phase THRUST), per-world vectors from the controls."""

import warp as wp

from .types import PHASE_THRUST


@wp.func
def thrust_force(phase: int, thrust: wp.vec3):
    """Thrust of one MU in the given phase: the control vector while thrusting, else zero."""
    f = wp.vec3(0.0)
    if phase == PHASE_THRUST:
        f = thrust
    return f
