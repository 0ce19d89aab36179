"""Shared helpers: small configs and custom particle-link systems stepped by the real kernels."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

import warpnet
from warpnet.model import Links, NetModel

FAR = 1.0e3  # m: parking spot for unused MUs, far from everything


def free_config(dt: float = 1e-4, **groups) -> warpnet.SimConfig:
    """Small-net config with contact and tether off and the thrusters never switched on."""
    cfg = warpnet.small().replace(
        contact={"enabled": False}, tether={"enabled": False}, mission={"t_on": 1e3},
        integrator={"dt": dt, "steps_per_launch": 100, "cpu_threads": 1},
    )
    return cfg.replace(**groups) if groups else cfg


def custom_sim(cfg, *, x0, v0, mass, links=None, anchors=None, n_knots=None) -> warpnet.Simulator:
    """Simulator over an explicit node set: ``n_knots`` knots then 4 MUs (the last 4 rows)."""
    x0 = np.asarray(x0, float)
    n_nodes = len(x0)
    if links is None:
        links = Links(*(np.zeros(0, dtype=t) for t in (int, int, float, float, float)))
    model = NetModel.from_links(cfg, n_knots=n_nodes - 4 if n_knots is None else n_knots, x0=x0, v0=v0,
                                mass=mass, links=links, anchors=anchors)
    return warpnet.Simulator(cfg, device="cpu", model=model)


def mean_scenario(**overrides) -> np.ndarray:
    row = warpnet.SPACE.mean.copy()
    for k, v in overrides.items():
        row[warpnet.SPACE.index(k)] = v
    return row[None, :]


def parked_mus(n: int = 4) -> np.ndarray:
    return FAR + np.arange(n)[:, None] * np.array([[10.0, 0.0, 0.0]])


@pytest.fixture
def cpu_blocks():
    """Warp's CPU block launches (the fused kernel on the CPU), for one test."""
    old = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    yield
    wp.config.enable_cpu_blocks = old


@pytest.fixture(scope="session")
def small_sim():
    return warpnet.Simulator(warpnet.small().replace(integrator={"cpu_threads": 2}), device="cpu")


def random_scenarios(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return warpnet.SPACE.from_unit(rng.random((n, 18)))
