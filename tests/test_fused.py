"""The fused one-block-per-world kernel against the reference kernels (CPU, cooperative fibers)."""

import numpy as np
import pytest
import warp as wp
from conftest import random_scenarios

import warpnet


@pytest.mark.parametrize("npt,law", [(1, "winch"), (2, "winch"), (3, "winch"), (1, "constant_force")])
def test_fused_kernel_reproduces_reference_kernels(cpu_blocks, npt, law):
    # Same physics functions in the same order: every result, recording and the final state must
    # agree bit for bit. A shortened timeline keeps it fast while covering every phase.
    # planes moved up to z = -4 m (open) and -5 m (close) for Z_D = -40 m, so that the short timeline
    # crosses both
    # an 11 x 11 net, at 1-3 nodes per thread
    base = warpnet.small().replace(mission={"t_on": 2.0, "close_timeout": 1.0, "capture_duration": 1.5,
                                            "open_offset": 36.0, "close_offset": -35.0},
                                   net={"n_side": 11, "side_length": 10.0}, closing={"law": law})
    scen = random_scenarios(3, seed=5)
    scen[:, 2] = -40.0
    # world 0 never reaches its close plane (-25 m): closed by timeout, its t_end is the step budget's
    # last step, where a DONE world must still end FROZEN (not be reported diverged)
    scen[0, 2] = -60.0
    out = {}
    for kind in ("reference", "fused"):
        integ = {"kernel": kind, "cpu_threads": 1, "nodes_per_thread": npt, "steps_per_launch": 500}
        sim = warpnet.Simulator(base.replace(integrator=integ), device="cpu")
        if kind == "fused":
            assert sim._nodes_per_thread() == npt
        # recording steps that do not fall on launch boundaries (every 300 steps; a snapshot at step
        # 12,345): the fused launches are split there (launch_spans)
        dt = base.integrator.dt
        out[kind] = sim.run(scen, keep_final=True, record_mu=True, record_rate=1.0 / (300 * dt),
                            snapshot_times=[1.0, 12345 * dt, 3.0])
    a, b = out["reference"], out["fused"]
    assert a.ok.all() and (a.t_close < 3.0 + 1e-9).all()
    assert a.status[0] & 2 and a.t_end[0] == pytest.approx(base.mission.t_max)
    for f in ("cqi", "t_open", "t_close", "t_end", "locked_pairs", "status", "steps"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_array_equal(a.final_positions, b.final_positions)
    np.testing.assert_array_equal(a.mu_positions, b.mu_positions)
    np.testing.assert_array_equal(a.snapshots, b.snapshots)


def test_launch_spans_start_at_every_recording_step():
    from kernels.fused import launch_spans

    spans = launch_spans(950, 1100, 500, 300, [1000, 1234, 5000])
    assert spans == [(950, 1000), (1000, 1200), (1200, 1234), (1234, 1450), (1450, 1500), (1500, 1800),
                     (1800, 1950), (1950, 2050)]
    assert launch_spans(0, 1000, 500, 0, []) == [(0, 500), (500, 1000)]


def test_nodes_per_thread_fits_large_nets(cpu_blocks):
    # 1,229 nodes need 2 nodes per thread for a block of <= 1,024 threads; 4,229 fit no block, so
    # 'auto' runs the reference kernels there and 'fused' is refused with a clear error
    big = warpnet.Simulator(warpnet.reference().replace(net={"n_side": 35}), device="cpu")
    assert big._nodes_per_thread() == 2
    huge = warpnet.reference().replace(net={"n_side": 65})
    sim = warpnet.Simulator(huge, device="cpu")
    assert sim._nodes_per_thread() == 0
    fused = warpnet.Simulator(huge.replace(integrator={"kernel": "fused"}), device="cpu")
    with pytest.raises(ValueError, match="does not fit one block"):
        fused.batch(fused.scenarios(random_scenarios(1, seed=1)))


def test_net_without_lane_assignment_runs_the_reference_kernels(cpu_blocks):
    # a knot with five links has no lane assignment (model._lanes): 'auto' runs the reference
    # kernels, 'fused' is refused with a clear error
    from conftest import custom_sim, free_config, parked_mus

    from warpnet.model import Links

    x0 = np.vstack([np.zeros((1, 3)), np.eye(3), -np.eye(3)[:2], parked_mus()])
    links = Links(np.zeros(5, int), np.arange(1, 6), np.ones(5), np.full(5, 10.0), np.zeros(5))
    kw = {"x0": x0, "v0": np.zeros_like(x0), "mass": np.ones(len(x0)), "links": links}
    sim = custom_sim(free_config(), **kw)
    assert not sim.model.lanes_ok and sim._nodes_per_thread() == 0
    fused = custom_sim(free_config(integrator={"kernel": "fused", "cpu_threads": 1}), **kw)
    with pytest.raises(ValueError, match=r"no lane\s+assignment"):
        fused.batch(fused.scenarios(random_scenarios(1, seed=1)))


def test_fused_needs_cpu_blocks_on_cpu():
    sim = warpnet.Simulator(warpnet.small().replace(integrator={"kernel": "fused"}), device="cpu")
    old = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = False
    try:
        with pytest.raises(ValueError, match="enable_cpu_blocks"):
            sim.batch(random_scenarios(1))
    finally:
        wp.config.enable_cpu_blocks = old


def test_fused_diverged_world_is_flagged_and_isolated(cpu_blocks):
    # A NaN velocity planted mid-flight: the fused kernel reads its divergence flag every
    # BAD_EVERY steps (written at the half period), so the world must be frozen within
    # 2 * BAD_EVERY steps, reported diverged, and its neighbours in the batch left bit-identical
    # to the reference kernels.
    from kernels.fused import BAD_EVERY

    scen = random_scenarios(3, seed=4)
    out = {}
    for kind in ("reference", "fused"):
        sim = warpnet.Simulator(warpnet.small().replace(integrator={"kernel": kind, "cpu_threads": 1}),
                                device="cpu")
        b = sim.batch(sim.scenarios(scen))
        b.advance(10_001)
        x, v = b.state()
        v[1, 7] = np.nan
        b.set_state(x, v)
        while not b.done():
            b.advance(1000)
        out[kind] = (b.results(keep_final=True), b.world()["step"])
    (ra, sa), (rb, sb) = out["reference"], out["fused"]
    assert list(rb.ok) == [True, False, True] and list(ra.ok) == [True, False, True]
    assert warpnet.status_names(rb.status[1]).endswith("diverged")
    assert sa[1] == 10_002 and 10_002 <= sb[1] <= 10_001 + 2 * BAD_EVERY
    for f in ("cqi", "t_open", "t_close", "t_end", "locked_pairs", "status", "steps"):
        np.testing.assert_array_equal(getattr(ra, f)[[0, 2]], getattr(rb, f)[[0, 2]], err_msg=f)
    np.testing.assert_array_equal(ra.final_positions[[0, 2]], rb.final_positions[[0, 2]])


@pytest.mark.parametrize("npt", [1, 2, 3])
def test_fused_contact_reproduces_reference_kernels(cpu_blocks, npt):
    # Contact, friction against the spinning surface and the attitude rows of the fused kernel: the
    # 11 x 11 net is placed flat 5 cm above the top cap of an upright target (Euler angles 0, spin
    # about the axis) and falls onto it at 1 m/s; after 0.3 s both kernel sets must agree bit for bit.
    cfg = warpnet.small().replace(net={"n_side": 11, "side_length": 10.0})
    scen = random_scenarios(2, seed=8)
    scen[:, 3:6] = 0.0
    out = {}
    for kind in ("reference", "fused"):
        integ = {"kernel": kind, "cpu_threads": 1, "nodes_per_thread": npt}
        sim = warpnet.Simulator(cfg.replace(integrator=integ), device="cpu")
        b = sim.batch(sim.scenarios(scen))
        b.advance(2)
        x, v = b.state()
        for w in range(2):
            x[w, :, :2] += scen[w, :2] - x[w, :, :2].mean(axis=0)
            x[w, :, 2] = scen[w, 2] + 5.5 + 0.05
        v[:] = 0.0
        v[:, :, 2] = -1.0
        b.set_state(x, v)
        b.advance(3000)
        out[kind] = b.state()
    (xa, va), (xb, vb) = out["reference"], out["fused"]
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(va, vb)
    # contact acted: the knots over the cap (radius 1.95 m) were stopped, not only slowed by threads
    over = np.linalg.norm(xa[:, :121, :2] - scen[:, None, :2], axis=-1) < 1.5
    assert np.all(va[:, :121, 2][over] > -0.5)


def test_warmup_loads_the_modules_the_launches_use(cpu_blocks):
    # Warp builds a module per block size; warmup() must load the fused kernel's and the attitude
    # kernel's at the block sizes launch_fused uses, so that the first run compiles nothing
    from kernels import fused

    sim = warpnet.Simulator(warpnet.small().replace(integrator={"kernel": "fused"}), device="cpu")
    sim.warmup()
    mods = [fused.fused_kernel(sim.model.n_nodes, sim._nodes_per_thread(), False).module,
            wp.get_module("kernels.fused")]
    before = [set(m.execs) for m in mods]
    b = sim.batch(sim.scenarios(random_scenarios(1, seed=3)))
    b.advance(4)
    assert [set(m.execs) for m in mods] == before
