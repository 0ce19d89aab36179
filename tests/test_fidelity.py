"""The float32 Warp kernels against the independent float64 NumPy reference (benchmarks/baselines),
written from docs/physics.md without reading the kernels: same scenario, same scheme, same step."""

import numpy as np
import pytest

import warpnet
from benchmarks.baselines import reference as ref


@pytest.mark.parametrize("preset", ["small", "reference"])
def test_kernels_match_float64_reference_before_the_net_goes_taut(preset):
    cfg = warpnet.preset(preset)
    scen = warpnet.SPACE.mean[None].copy()
    b = warpnet.Simulator(cfg, device="cpu").batch(scen)
    x32 = {}
    for t in (0.5, 1.0):
        b.advance(int(round(t / 1e-4)) - b.steps)
        x32[t] = b.state()[0][0].astype(float)
    for t, tol_max in ((0.5, 1e-6),):
        x64 = ref.simulate_fixed_step(cfg, scen[0], dt=1e-4, t_end=t)["x_final"]
        # Same equations, float32 against float64: positions are Kahan-compensated (ulp 1.2e-7 at
        # 1 m) and the velocity rounding of 5,000 steps random-walks to ~1e-8 m (measured 1.7e-8):
        # a 1e-6 m bound is 60x that yet 4 orders below any modelling difference (a wrong mass,
        # stiffness or damping shows at 1e-3 m within 0.5 s).
        assert np.abs(x32[t] - x64).max() < tol_max
    x64 = ref.simulate_fixed_step(cfg, scen[0], dt=1e-4, t_end=1.0)["x_final"]
    d = np.linalg.norm(x32[1.0] - x64, axis=1)
    # by 1 s the corner threads snap taut: a threshold event that amplifies rounding (the max knot
    # deviation reaches ~1 cm, chaos, not disagreement); the bulk of the net still agrees
    assert np.median(d) < 1e-6
    assert d[-4:].max() < 1e-3  # the 2 kg MUs barely feel it (measured 3.9e-5 m)
