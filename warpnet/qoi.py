"""Quantities of interest at t_end: convex hull of the knots, net CoM offset, CQI (MODEL.md 7)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import ConvexHull, QhullError

if TYPE_CHECKING:  # this file imports nothing else of warpnet: the hull workers load it alone
    from .config import TargetConfig

__all__ = ["hull_volume_area", "hulls", "cqi", "CQI_SUCCESS", "LOCKS_SUCCESS"]

CQI_SUCCESS = 2.5
"""Success needs CQI below this [src] ..."""
LOCKS_SUCCESS = 10
"""... and more than this many locked pairs [src]."""


def hull_volume_area(points: np.ndarray) -> tuple[float, float]:
    """Volume and surface area of the convex hull of ``(k, 3)`` points.

    A flat (coplanar) set has volume 0 and area twice its planar hull area; a collinear or single
    point set has both 0. Non-finite points give NaN.
    """
    p = np.asarray(points, dtype=float)
    if not np.all(np.isfinite(p)):
        return float("nan"), float("nan")
    centred = p - p.mean(axis=0)
    # singular values tell the dimension of the set (relative to its size)
    s = np.linalg.svd(centred, compute_uv=False)
    scale = max(s[0], 1e-300)
    if s[0] < 1e-12 or s[1] < 1e-9 * scale:
        return 0.0, 0.0
    if s[2] < 1e-9 * scale:
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        flat = centred @ vt[:2].T
        return 0.0, 2.0 * float(ConvexHull(flat).volume)
    try:
        h = ConvexHull(p)
    except QhullError:
        h = ConvexHull(p, qhull_options="QJ")
    return float(h.volume), float(h.area)


def hulls(points: np.ndarray, threads: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Hull volume and area of each world's point set, ``points`` (n, k, 3); threaded."""
    n = len(points)
    vol = np.full(n, np.nan)
    area = np.full(n, np.nan)
    if n == 0:
        return vol, area

    def one(w):
        vol[w], area[w] = hull_volume_area(points[w])

    if threads == 1 or n < 8:
        for w in range(n):
            one(w)
    else:
        with ThreadPoolExecutor(max_workers=threads or None) as ex:
            list(ex.map(one, range(n)))
    return vol, area


def cqi(volume, area, offset, target: TargetConfig) -> np.ndarray:
    """Capture Quality Index J = 0.1 |V_n - V_D|/V_D + 0.1 |S_n - S_D|/S_D + 0.8 |q_n|/L_c."""
    volume, area, offset = (np.asarray(a, dtype=float) for a in (volume, area, offset))
    return (0.1 * np.abs(volume - target.volume) / target.volume
            + 0.1 * np.abs(area - target.area) / target.area
            + 0.8 * np.abs(offset) / target.char_length)
