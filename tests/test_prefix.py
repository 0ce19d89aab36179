"""The shared free-flight prefix (warpnet.prefix): a run that starts worlds at thrust-on from the
shared state must be, bit for bit, the run from t = 0; a world its target can reach before t_on
must not start from it."""

import numpy as np
import pytest
from conftest import random_scenarios

import warpnet
from warpnet.prefix import MARGIN

FIELDS = ("cqi", "V_n", "S_n", "q_n", "fuel", "t_open", "t_close", "t_end", "locked_pairs", "status", "steps",
          "mu_positions", "snapshots", "final_positions")


def _runs(cfg, scen, **kw):
    """The same scenarios with and without the shared prefix."""
    out, sims = {}, {}
    for shared in (True, False):
        sims[shared] = warpnet.Simulator(cfg.replace(integrator={"shared_prefix": shared}), device="cpu")
        out[shared] = sims[shared].run(scen, keep_final=True, record_mu=True, **kw)
    return out[True], out[False], sims[True]


def _assert_identical(a, b):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_prefix_run_is_the_run_from_t0_bit_for_bit():
    # reference kernels (CPU: bounds tracked at every step); snapshots before, at and after t_on
    cfg = warpnet.small().replace(integrator={"cpu_threads": 2})
    scen = random_scenarios(4, seed=3)
    a, b, _ = _runs(cfg, scen, snapshot_times=[5.0, 15.0, 15.0 + 1e-4, 20.0])
    # the default target bounds keep every target out of the net's reach until t_on (15 s)
    assert a.meta["prefix_worlds"] == 4 and a.meta["prefix_steps"] == 150_000
    assert b.meta["prefix_worlds"] == 0
    assert a.ok.all()
    _assert_identical(a, b)


def test_prefix_is_kept_and_reused():
    sim = warpnet.Simulator(warpnet.small().replace(mission={"t_on": 1.0, "close_timeout": 0.5,
                                                              "capture_duration": 0.5}), device="cpu")
    scen = random_scenarios(2, seed=1)
    first = sim.run(scen)
    again = sim.run(scen)
    assert first.meta["prefix_s"] > 0 and again.meta["prefix_s"] == 0
    assert sim.shared_prefix() is sim.shared_prefix()
    sim.forget_prefix()
    assert sim.run(scen).meta["prefix_s"] > 0
    # a prefix per recording setting: a new one for MU recording
    assert sim.shared_prefix(record_mu=True) is not sim.shared_prefix()
    _assert_identical(first, again)


@pytest.mark.parametrize("kernel", ["reference", "fused"])
def test_worlds_the_target_can_reach_run_from_t0(cpu_blocks, kernel):
    # reference kernels (bounds at every step): t_on = 21 s, the MUs (2 m/s along -k) pass z = -40 m
    # near 20 s, so a high target is reached (its t_open plane at Z_D + 5.5 m, then contact) before
    # thrust-on and a low one is not. Fused kernel (bounds sampled, inflated by SAMPLE_EVERY * dt *
    # max_speed; slow on the CPU): a shorter prefix with the t_open plane 36 m above the target.
    if kernel == "reference":
        t_on, mission = 21.0, {}
    else:
        t_on, mission = 5.0, {"open_offset": 36.0}
    cfg = warpnet.small().replace(mission={"t_on": t_on, "close_timeout": 1.0, "capture_duration": 1.0,
                                           **mission},
                                  integrator={"kernel": kernel, "cpu_threads": 2, "steps_per_launch": 500})
    scen = random_scenarios(6, seed=7)
    scen[:, 2] = [-40.0, -42.0, -44.0, -55.0, -58.0, -60.0]
    a, b, sim = _runs(cfg, scen, snapshot_times=[1.0, t_on + 0.5])
    use = sim.shared_prefix(record_mu=True, snapshot_times=[1.0, t_on + 0.5]).eligible(scen)
    assert use[3:].all() and not use[:3].any()
    assert a.meta["prefix_worlds"] == 3
    _assert_identical(a, b)
    # the check is not vacuous: a reachable world started from the prefix misses what happened to it
    # before t_on (here its t_open, recorded before t_on on the run from t = 0)
    assert (b.t_open[:3] < t_on).all()
    batch = sim.batch(scen[:3])
    sim.shared_prefix().start(batch)
    assert (batch.world()["open_step"] < 0).all()


def test_prefix_world_faster_than_its_cap_is_stepped_again(monkeypatch):
    # the prefix world runs with a divergence speed of PREFIX_MAX_SPEED (the sampled bounds' reach
    # rests on it); at 0.1 m/s the MUs (ejected at 2.5 m/s) exceed it, so the prefix is stepped
    # again with integrator.max_speed, and the run is still the run from t = 0
    import warpnet.prefix

    monkeypatch.setattr(warpnet.prefix, "PREFIX_MAX_SPEED", 0.1)
    cfg = warpnet.small().replace(mission={"t_on": 1.0, "close_timeout": 0.5, "capture_duration": 0.5})
    scen = random_scenarios(2, seed=2)
    a, b, sim = _runs(cfg, scen)
    assert sim.shared_prefix(record_mu=True).speed_cap == cfg.integrator.max_speed
    assert a.meta["prefix_worlds"] == 2
    _assert_identical(a, b)


def test_clearance_bounds():
    # contact: the t_open plane moved 100 m below the target CoM, so only the bounding sphere counts
    cfg = warpnet.small().replace(mission={"t_on": 1.0, "open_offset": -100.0})
    p = warpnet.Simulator(cfg, device="cpu").shared_prefix()
    mid, r = 0.5 * (p.lo + p.hi), p.bound_radius
    P = np.array([
        [mid[0], mid[1], p.lo[2] - r - 2 * MARGIN],  # below the box, the sphere just clear of it
        [mid[0], mid[1], p.lo[2] - r + 2 * MARGIN],  # just reaching into it
        [p.hi[0] + r + 2 * MARGIN, mid[1], mid[2]],  # beside it, clear
        [p.hi[0] + r * 0.8, p.hi[1] + r * 0.8, mid[2]],  # off a vertical edge: gap 1.13 r, clear
        [p.hi[0] + r * 0.6, p.hi[1] + r * 0.6, mid[2]],  # gap 0.85 r: reached
    ])
    np.testing.assert_array_equal(p.clear_of(P), [True, False, True, True, False])
    # the t_open plane (Z_D + 5.5 m) against the least MU centroid height, targets far to the side
    p = warpnet.Simulator(warpnet.small().replace(mission={"t_on": 1.0}), device="cpu").shared_prefix()
    z = p.zc_min - p.open_offset  # the target height whose plane is at the centroid bound
    far = p.hi[0] + 50.0
    np.testing.assert_array_equal(p.clear_of([[far, 0, z - 2 * MARGIN], [far, 0, z]]), [True, False])


def test_start_and_load_rows_check_their_step():
    sim = warpnet.Simulator(warpnet.small().replace(mission={"t_on": 1.0}), device="cpu")
    scen = random_scenarios(2, seed=4)
    b = sim.batch(scen)
    b.advance(2)
    with pytest.raises(ValueError, match="only at step 0; it is at step 2"):
        sim.shared_prefix().start(b)
    with pytest.raises(ValueError, match="2 worlds at step 2 into 2 rows at step 0"):
        sim.batch(scen).load_rows(b, np.array([0, 1]))
