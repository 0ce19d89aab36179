"""Controllers map observed target states to the 9 controls, and the controls to thrust vectors.

A controller is any callable ``obs (n, 9) -> controls (n, 9)``: observations are the target-state
inputs (X_D, Y_D, Z_D, O_Dx0.., w_Dx0..) and controls are (psi_1..4, theta_1..4, F_T), both in the
table units of :mod:`warpnet.params` (m, deg, deg/s, N). A trained policy plugs in the same way
(see ``rl``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .model import MU_SIGNS
from .params import CONTROL_NAMES, ParameterSpace

__all__ = ["Controller", "FixedControl", "ConstantControl", "thrust_vectors", "CONTROL_SPACE"]

CONTROL_SPACE = ParameterSpace(CONTROL_NAMES)


class Controller(Protocol):
    def __call__(self, observations: np.ndarray) -> np.ndarray: ...


class ConstantControl:
    """The same 9 controls for every scenario."""

    def __init__(self, controls):
        self.controls = CONTROL_SPACE.validate(np.asarray(controls, dtype=float).reshape(1, -1),
                                               what="controls")[0]

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(np.asarray(observations, dtype=float))
        return np.repeat(self.controls[None, :], len(obs), axis=0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.controls.tolist()})"


class FixedControl(ConstantControl):
    """The paper's Fixed-Control Net: every control at the mean of its bound
    (psi = 0 deg, theta = 45 deg, F_T = 8.5 N)."""

    def __init__(self):
        super().__init__(CONTROL_SPACE.mean)

    def __repr__(self) -> str:
        return "FixedControl()"


def thrust_vectors(controls_si: np.ndarray) -> np.ndarray:
    """Thrust force of each MU, ``(n, 4, 3)`` N, from SI controls ``(n, 9)`` (angles in rad).

    F_i = F (s_x sin(theta_i) cos(psi_i), s_y sin(theta_i) sin(psi_i), -cos(theta_i)) (MODEL.md 3).
    """
    c = np.atleast_2d(controls_si)
    psi, theta, f = c[:, 0:4], c[:, 4:8], c[:, 8:9]
    out = np.empty((len(c), 4, 3))
    out[..., 0] = f * MU_SIGNS[None, :, 0] * np.sin(theta) * np.cos(psi)
    out[..., 1] = f * MU_SIGNS[None, :, 1] * np.sin(theta) * np.sin(psi)
    out[..., 2] = -f * np.cos(theta)
    return out
