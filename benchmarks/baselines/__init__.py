"""Independent baselines for warpnet: a float64 NumPy/SciPy reference of the capture model."""

from benchmarks.baselines.reference import (
    NetModel,
    PhaseState,
    compute_cqi,
    hull_volume_area,
    quat_to_rotmat,
    simulate_fixed_step,
    simulate_rk23,
    target_rotation_rk4,
    torque_free_axisymmetric,
)

__all__ = [
    "NetModel",
    "PhaseState",
    "compute_cqi",
    "hull_volume_area",
    "quat_to_rotmat",
    "simulate_fixed_step",
    "simulate_rk23",
    "target_rotation_rk4",
    "torque_free_axisymmetric",
]
