"""Analytic test functions with exact Sobol' indices (for tests, benchmarks and examples).

Each ``*_space`` returns the input Box; each ``*_exact`` returns ``(S, ST, variance)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .designs import Box

__all__ = ["ishigami", "ishigami_space", "ishigami_exact", "g_function", "g_space", "g_exact", "G_PAPER_A",
           "linear", "linear_exact"]

G_PAPER_A = (78.0, 12.0, 0.5, 2.0, 97.0, 33.0)
"""The classic six-input G function coefficients."""


def ishigami(X: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """``sin x1 + a sin^2 x2 + b x3^4 sin x1`` on ``[-pi, pi]^3``."""
    X = np.asarray(X, dtype=float)
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def ishigami_space() -> Box:
    return Box(("x1", "x2", "x3"), -np.pi, np.pi)


def ishigami_exact(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray, float]:
    """Exact indices: V1 = (1 + b pi^4 / 5)^2 / 2, V2 = a^2 / 8, V13 = b^2 pi^8 (1/18 - 1/50)."""
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v, float(v)


def g_function(X: np.ndarray, a: Sequence[float] = G_PAPER_A) -> np.ndarray:
    """Sobol' G function ``prod (|4 x_i - 2| + a_i) / (1 + a_i)`` on ``[0, 1]^d``."""
    X = np.asarray(X, dtype=float)
    a = np.asarray(a, dtype=float)
    return np.prod((np.abs(4 * X - 2) + a) / (1 + a), axis=1)


def g_space(d: int = len(G_PAPER_A)) -> Box:
    return Box([f"x{i + 1}" for i in range(d)], 0.0, 1.0)


def g_exact(a: Sequence[float] = G_PAPER_A) -> tuple[np.ndarray, np.ndarray, float]:
    """``V_i = 1 / (3 (1 + a_i)^2)``, ``V = prod(1 + V_i) - 1``, ``S_i = V_i / V``,
    ``S_Ti = V_i prod_{j != i} (1 + V_j) / V``."""
    a = np.asarray(a, dtype=float)
    vi = 1.0 / (3.0 * (1.0 + a) ** 2)
    v = np.prod(1 + vi) - 1
    return vi / v, vi * np.prod(1 + vi) / (1 + vi) / v, float(v)


def linear(X: np.ndarray, c: Sequence[float], c0: float = 0.0) -> np.ndarray:
    """``c0 + sum c_i x_i``."""
    return c0 + np.asarray(X, dtype=float) @ np.asarray(c, dtype=float)


def linear_exact(c: Sequence[float], variances: Sequence[float]) -> tuple[np.ndarray, np.ndarray, float]:
    """``S_i = S_Ti = c_i^2 var_i / sum c_j^2 var_j`` (no interactions)."""
    w = np.asarray(c, dtype=float) ** 2 * np.asarray(variances, dtype=float)
    return w / w.sum(), w / w.sum(), float(w.sum())
