"""Reference 23 x 23 net, end to end (slow): the physical sanity of MODEL.md under Fixed Control."""

import numpy as np
import pytest

import warpnet


@pytest.mark.slow
def test_reference_net_fixed_control_capture_and_miss():
    # mean rotation, target on the net's path at Z_D = -50 m, then 9 m off in X and Y
    base = warpnet.SPACE.mean[:9].copy()
    offsets = [(0, 0), (9, 9), (-9, -9), (9, -9), (-9, 9)]
    targets = np.repeat(base[None], len(offsets), axis=0)
    targets[:, :2] = offsets
    sim = warpnet.Simulator(warpnet.reference(), device="cpu")
    res = sim.run(targets, controller=warpnet.FixedControl())
    assert res.ok.all()
    # on the path: captured (CQI < 2.5 with at least 11 locked pairs)
    assert res.success[0] and res.cqi[0] < 2.5 and res.locked_pairs[0] >= 11
    # the net wraps the target: its hull is near the target's size, its CoM within a few L_c
    assert res.q_n[0] < 2.5 * 1.95 and 0.5 * 131.4 < res.V_n[0] < 4 * 131.4
    # 9 m off in both X and Y: mostly missed
    assert res.success[1:].sum() <= 1
    assert np.all(res.cqi[1:] > res.cqi[0])
    # timeline: opened, closed inside the thrust window, scored 10 s later
    assert np.all(res.t_open < res.t_close) and np.all(res.t_close <= 25.0 + 1e-9)
    np.testing.assert_allclose(res.t_end - res.t_close, 10.0, atol=1e-9)


@pytest.mark.slow
def test_wrapped_net_stays_finite_with_the_winch_stall():
    # Scenario 3 of benchmarks/cases.py's 2,500: with the spec's uncapped winch the wrapped net is
    # pulled at kN, a knot hits the target at 70 m/s and the world diverges at t = 21.39 s; the
    # 22 N stall keeps it finite to t_end.
    from benchmarks.cases import _targets

    t = _targets(2500)[[3]]
    capped = warpnet.Simulator(warpnet.reference(), device="cpu").run(t, controller=warpnet.FixedControl())
    assert capped.ok.all() and np.isfinite(capped.cqi).all()
    uncapped = warpnet.Simulator(warpnet.reference().replace(closing={"max_tension": None}), device="cpu")
    res = uncapped.run(t, controller=warpnet.FixedControl())
    assert not res.ok[0]  # the spec's literal law: flagged, frozen, excluded
