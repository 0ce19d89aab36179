"""warpnet: batched simulation of space-debris capture with robotic tether-nets (NVIDIA Warp).

>>> import warpnet
>>> sim = warpnet.Simulator(warpnet.reference(), device="cpu")
>>> res = sim.run(targets, controller=warpnet.FixedControl())
>>> res.cqi, res.fuel, res.success
"""

from .config import (
    ClosingConfig,
    ContactConfig,
    IntegratorConfig,
    MaterialConfig,
    MissionConfig,
    MUConfig,
    NetConfig,
    SimConfig,
    TargetConfig,
    TetherConfig,
    preset,
    reference,
    small,
    training,
)
from .controllers import ConstantControl, Controller, FixedControl, thrust_vectors
from .model import NetModel
from .params import CONTROL_NAMES, NAMES, SPACE, TARGET_NAMES, ParameterSpace
from .qoi import cqi, hull_volume_area
from .results import Results, status_names
from .simulator import Simulator, default_device

__all__ = [
    "SimConfig", "NetConfig", "MaterialConfig", "MUConfig", "TetherConfig", "TargetConfig", "ContactConfig",
    "ClosingConfig", "MissionConfig", "IntegratorConfig", "reference", "small", "training", "preset",
    "ParameterSpace", "SPACE", "NAMES", "TARGET_NAMES", "CONTROL_NAMES",
    "NetModel", "Simulator", "default_device", "Results", "status_names",
    "Controller", "FixedControl", "ConstantControl", "thrust_vectors", "cqi", "hull_volume_area",
]
