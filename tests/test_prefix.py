"""The shared trajectory (warpnet.prefix): a run that starts worlds at thrust-on from the shared
prefix, or later from the trunk of worlds with the same controls, must be, bit for bit, the run from
t = 0; a world its target can reach before then must not start from it."""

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
    p = sim.shared_prefix(record_mu=True, snapshot_times=[1.0, t_on + 0.5])
    use = p.eligible(scen)
    assert use[3:].all() and not use[:3].any()
    # the others leave the shared world at the end of a stretch of the prefix before their target acts
    join = p.join_steps(scen)
    assert (join[3:] == p.steps).all() and (0 < join[:3]).all() and (join[:3] < p.steps).all()
    assert a.meta["prefix_worlds"] == 3 and a.meta["checkpoint_worlds"] == 3
    assert a.meta["shared_steps"] == join.sum()
    _assert_identical(a, b)
    # the check is not vacuous: a reachable world started from the prefix misses what happened to it
    # before t_on (here its t_open, recorded before t_on on the run from t = 0)
    assert (b.t_open[:3] < t_on).all()
    batch = sim.batch(scen[:3])
    sim.shared_prefix().start(batch)
    assert (batch.world()["open_step"] < 0).all()
    # ... and so does one started from the first stretch end after its t_open
    late = sim.batch(scen[:1])
    p = sim.shared_prefix()
    G = int(p.cp_steps[np.searchsorted(p.cp_steps, round(b.t_open[0] / cfg.integrator.dt) + 1)])
    assert join[0] < G < p.steps
    p.seat(late, G)
    p.admit(late, 0, 1, G)
    while not late.done():
        late.advance(cfg.integrator.steps_per_launch)
    assert late.results().t_open[0] != b.t_open[0]


def test_prefix_world_faster_than_its_cap_is_stepped_again(cpu_blocks, monkeypatch):
    # where bounds are sampled (fused kernel) the prefix world runs with a divergence speed of
    # PREFIX_MAX_SPEED (the reach rests on it); at 0.1 m/s the MUs (ejected at 2.5 m/s) exceed it, so
    # the prefix is stepped again with integrator.max_speed, and the run is still the run from t = 0
    import warpnet.prefix

    monkeypatch.setattr(warpnet.prefix, "PREFIX_MAX_SPEED", 0.1)
    cfg = warpnet.small().replace(mission={"t_on": 0.2, "close_timeout": 0.1, "capture_duration": 0.1},
                                  integrator={"kernel": "fused"})
    scen = random_scenarios(2, seed=2)
    a, b, sim = _runs(cfg, scen)
    p = sim.shared_prefix(record_mu=True)
    assert p.speed_cap == cfg.integrator.max_speed
    dt = cfg.integrator.dt
    assert p.reach == pytest.approx(warpnet.prefix.SAMPLE_EVERY * dt * cfg.integrator.max_speed)
    assert a.meta["prefix_worlds"] == 2
    _assert_identical(a, b)


# Fixed-Control targets of the small net: high ones leave the trunk soon after t_on, low ones late
TRUNK_Z = [-40.0, -42.0, -45.0, -50.0, -55.0, -60.0]


def _fixed(P):
    scen = np.tile(warpnet.SPACE.mean, (len(P), 1))
    scen[:, 0:3] = P
    return scen


def test_trunk_run_is_the_run_from_t0_bit_for_bit():
    # reference kernels (exact bounds), two lanes; worlds with the same controls join the batch at
    # different launches past t_on; recordings and snapshots fall inside the trunk's stretch
    cfg = warpnet.small().replace(integrator={"cpu_threads": 2})
    scen = _fixed([[0, 0, z] for z in TRUNK_Z] + [[9, 9, -45], [-9, 5, -50]])
    a, b, sim = _runs(cfg, scen, snapshot_times=[14.0, 15.55, 17.0])
    trunk = sim.shared_trunk(warpnet.SPACE.mean[9:18], record_mu=True, snapshot_times=[14.0, 15.55, 17.0])
    depth = trunk.depth(scen[:, 0:3])
    # joins spread over the trunk (ordered by height), the lowest target at its end (16.4 s)
    assert len(set(depth.tolist())) >= 6 and (np.diff(depth[:6]) >= 0).all() and depth[5] == len(trunk.steps)
    assert trunk.steps[-1] * cfg.integrator.dt > 18.0 and (depth > 0).all()
    assert a.meta["trunk_worlds"] == 8 and a.meta["prefix_worlds"] == 8
    K = cfg.integrator.steps_per_launch
    assert a.meta["shared_steps"] == int((150_000 + K * depth).sum())
    assert a.meta["shared_world_steps"] == 150_000 + trunk.world_steps
    assert a.ok.all()
    _assert_identical(a, b)


def test_trunk_run_with_every_kind_of_entry():
    # one run whose worlds join at t = 0 (t_open plane above the prefix's MU centroid bound), at t_on,
    # one launch after t_on and later: the t_open plane 10.4 m above the target puts the first three
    # planes at -29.6, -29.7 and -29.9 m, about where the MU centroid stands at t_on (-29.64 m)
    cfg = warpnet.small().replace(integrator={"cpu_threads": 2}, mission={"open_offset": 10.4})
    scen = _fixed([[0, 0, z] for z in (-60.0, -40.3, -40.1, -40.0)])
    a, b, sim = _runs(cfg, scen)
    use = sim.shared_prefix(record_mu=True).eligible(scen)
    depth = sim.shared_trunk(warpnet.SPACE.mean[9:18], record_mu=True).depth(scen[:, 0:3])
    np.testing.assert_array_equal(np.where(use, depth, -1)[::-1][:3], [-1, 0, 1])
    assert depth[0] > 1 and a.meta["prefix_worlds"] == 3 and a.meta["trunk_worlds"] == 2
    _assert_identical(a, b)


def test_trunk_run_fused_kernel(cpu_blocks):
    # fused kernel (bounds sampled every SAMPLE_EVERY steps, inflated by TRUNK_MAX_SPEED's reach); a
    # short mission whose t_open plane (36 m above the target) is crossed in the trunk's stretch (the
    # small net's prefix, faster than PREFIX_MAX_SPEED, was stepped at max_speed: its 2.5 m reach keeps
    # planes above about -10.7 m, targets above -46.7 m, from it)
    cfg = warpnet.small().replace(mission={"t_on": 4.0, "close_timeout": 1.5, "capture_duration": 0.3,
                                           "open_offset": 36.0},
                                  integrator={"kernel": "fused", "steps_per_launch": 500})
    scen = _fixed([[0, 0, z] for z in (-47.0, -48.0, -49.5, -60.0)])
    a, b, sim = _runs(cfg, scen)
    trunk = sim.shared_trunk(warpnet.SPACE.mean[9:18], record_mu=True)
    assert trunk.reach == pytest.approx(warpnet.prefix.SAMPLE_EVERY * cfg.integrator.dt
                                        * warpnet.prefix.TRUNK_MAX_SPEED)
    depth = trunk.depth(scen[:, 0:3])
    assert len(set(depth.tolist())) == 4 and depth[-1] == len(trunk.steps) and a.meta["trunk_worlds"] == 4
    assert (a.t_open[:3] > 4.0).all()  # each recorded after t_on, by the world itself
    _assert_identical(a, b)


def _groups():
    """Worlds of two sets of controls (three targets each; the second thrusts harder and in other
    directions) and one world whose controls no other world has."""
    scen = _fixed([[0, 0, z] for z in (-47.0, -49.5, -60.0)] * 2 + [[0, 0, -49.5]])
    scen[3:6, 9:13] = [20.0, -30.0, 140.0, -100.0]
    scen[3:6, 17] = 11.0
    scen[6, 17] = 6.0
    return scen


def test_trunk_groups_run_is_the_run_from_t0_bit_for_bit(cpu_blocks, monkeypatch):
    # each set of controls that several worlds share gets its own trunk, stepped together; the world
    # whose controls are its own starts at thrust-on; the same run bit for bit as from t = 0, also when
    # only the first stretch keeps its samples (contact tested against the box beyond) and when only
    # three stretches' states may be kept
    import warpnet.prefix

    cfg = warpnet.small().replace(mission={"t_on": 4.0, "close_timeout": 1.5, "capture_duration": 0.3,
                                           "open_offset": 36.0},
                                  integrator={"kernel": "fused", "steps_per_launch": 500})
    scen = _groups()
    a, b, sim = _runs(cfg, scen)
    trunk = sim._trunks[next(iter(sim._trunks))]
    assert trunk.groups == 2 and len(trunk.states) == len(trunk.samples) == len(trunk.steps)
    grp = np.array([0, 0, 0, 1, 1, 1])  # the groups in np.unique's order of the controls
    assert np.array_equal(trunk.controls[grp], scen[:6, 9:18])
    depth = trunk.depth(scen[:6, 0:3], grp)
    assert (depth > 0).all() and not np.array_equal(depth[:3], depth[3:])  # each group its own trunk
    K = cfg.integrator.steps_per_launch
    S = sim.shared_prefix(record_mu=True).steps
    assert a.meta["trunk_worlds"] == 6 and a.meta["prefix_worlds"] == 7
    assert a.meta["shared_steps"] == int(7 * S + (K * depth).sum())
    _assert_identical(a, b)
    per = warpnet.prefix._samples(K) * 2 * sim.model.n_nodes * 12
    monkeypatch.setattr(warpnet.prefix, "SAMPLE_BYTES", per)
    c = warpnet.Simulator(cfg, device="cpu")
    res = c.run(scen, keep_final=True, record_mu=True)
    box = c._trunks[next(iter(c._trunks))]
    assert len(box.samples) == 1 and len(box.steps) == len(trunk.steps)
    assert (box.depth(scen[:6, 0:3], grp) <= depth).all()
    _assert_identical(res, b)
    # the states of three stretches at most: the trunks stop there, the worlds join by then
    monkeypatch.setattr(warpnet.prefix, "STATE_BYTES", 3 * 3 * 2 * sim.model.n_nodes * 12)
    c = warpnet.Simulator(cfg, device="cpu")
    res = c.run(scen, keep_final=True, record_mu=True)
    short = c._trunks[next(iter(c._trunks))]
    assert len(short.steps) == 3 and (short.depth(scen[:6, 0:3], grp) == np.minimum(depth, 3)).all()
    _assert_identical(res, b)


def test_trunk_depth_is_not_vacuous(monkeypatch):
    # a world admitted later than its depth misses what its target did to it (here the t_open of the
    # highest target and the contact the net makes with it)
    cfg = warpnet.small()
    scen = _fixed([[0, 0, -40.0], [0, 0, -60.0]])
    truth = warpnet.Simulator(cfg.replace(integrator={"shared_prefix": False}), device="cpu").run(scen)
    sim = warpnet.Simulator(cfg, device="cpu")
    trunk = sim.shared_trunk(warpnet.SPACE.mean[9:18])
    monkeypatch.setattr(warpnet.prefix.Trunk, "depth",
                        lambda self, P, g=None: np.full(len(P), len(self.steps)))
    late = sim.run(scen)
    assert late.meta["trunk_worlds"] == 2 and trunk.depth(scen[:, :3])[0] == len(trunk.steps)
    assert late.t_open[0] != truth.t_open[0]  # recorded too late
    assert late.t_open[1] == truth.t_open[1] and late.cqi[1] == truth.cqi[1]  # the low one was clear


def test_no_trunk_for_different_controls_or_when_off():
    cfg = warpnet.small().replace(mission={"t_on": 1.0, "close_timeout": 0.5, "capture_duration": 0.5})
    scen = random_scenarios(3, seed=5)
    res = warpnet.Simulator(cfg, device="cpu").run(scen)
    assert res.meta["prefix_worlds"] == 3 and res.meta["trunk_worlds"] == 0
    off = warpnet.Simulator(cfg.replace(integrator={"shared_trunk": False}), device="cpu")
    res = off.run(_fixed(scen[:, 0:3]))
    assert res.meta["prefix_worlds"] == 3 and res.meta["trunk_worlds"] == 0
    assert off.shared_trunk(warpnet.SPACE.mean[9:18]) is None
    assert warpnet.Simulator(cfg, device="cpu").run(_fixed(scen[:, 0:3])).meta["trunk_worlds"] == 3


def test_trunk_faster_than_its_cap_is_cut(cpu_blocks, monkeypatch):
    # a stretch in which the trunk world exceeded its divergence speed (and the stretch before it,
    # where the flag may lag) is not used: at 3 m/s the thrusting MUs exceed it within 0.3 s
    import warpnet.prefix

    monkeypatch.setattr(warpnet.prefix, "TRUNK_MAX_SPEED", 3.0)
    cfg = warpnet.small().replace(mission={"t_on": 0.2, "close_timeout": 1.0, "capture_duration": 0.1},
                                  integrator={"kernel": "fused", "steps_per_launch": 200})
    sim = warpnet.Simulator(cfg, device="cpu")
    p = sim.shared_prefix()
    sh = warpnet.prefix._Shared(sim, warpnet.SPACE.mean, 0, np.zeros(0, np.int32), 3.0)
    p.start(sh.b)
    while sh.healthy(1).all() or sh.b.steps == p.steps:
        sh.stretch(sh.b.steps + 200)
    cut = sh.b.steps  # the end of the first stretch that shows the flag
    trunk = sim.shared_trunk(warpnet.SPACE.mean[9:18])
    assert cut < p.steps + 10_000 and (trunk is None or trunk.steps[-1] <= cut - 400)


def test_trunk_admit_checks_its_step():
    sim = warpnet.Simulator(warpnet.small(), device="cpu")
    trunk = sim.shared_trunk(warpnet.SPACE.mean[9:18])
    b = sim.batch(_fixed([[0, 0, -60.0]]))
    sim.shared_prefix().start(b)
    b.active = 0
    with pytest.raises(ValueError, match="join at step 151000; the batch is at step 150000"):
        trunk.admit(b, 0, 1, 1)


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


def test_load_rows_consecutive_and_scattered():
    # consecutive rows are copied on the device, others through the host: the same rows either way
    sim = warpnet.Simulator(warpnet.small().replace(mission={"t_on": 1.0}), device="cpu")
    scen = random_scenarios(3, seed=6)
    src = sim.batch(scen[:2])
    src.advance(20)
    for rows in ([1, 2], [2, 0]):
        dst = sim.batch(scen)
        dst.advance(20)
        dst.load_rows(src, np.array(rows))
        np.testing.assert_array_equal(dst.state()[0][rows], src.state()[0])
        np.testing.assert_array_equal(dst.world()["quat"][rows], src.world()["quat"])
        np.testing.assert_array_equal(dst.wd.target_pos.numpy()[rows], src.wd.target_pos.numpy())


def test_sample_depth_finds_the_first_stretch_a_node_comes_close():
    # the trunk's contact test where bounds are sampled (kernels.prefix.sample_depth, one launch per
    # stretch): two shared worlds of two nodes, three stretches of two samples; a target is reached in
    # the first stretch in which a sampled node of its own group's world comes closer than the radius,
    # and never beyond its planes' limit
    import warp as wp

    from kernels.prefix import sample_depth

    far = [100.0, 0.0, 0.0]
    world0 = [[[far, far], [far, far]],  # stretch 0
              [[far, [0.0, 0.0, 5.0]], [far, far]],  # stretch 1: node 1 passes 5 m above the origin
              [[[0.0, 0.0, 0.5], far], [far, far]]]  # stretch 2: node 0 at 0.5 m
    world1 = [[[far, far], [[0.0, 0.0, 0.2], far]], [[far, far], [far, far]], [[far, far], [far, far]]]
    stretches = [np.array([a, b], np.float32).transpose(1, 0, 2, 3)
                 for a, b in zip(world0, world1, strict=True)]
    P = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 3.0], [50.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                 np.float32)
    group = np.array([0, 0, 0, 0, 1], np.int32)
    limit = np.array([3, 1, 3, 3, 3], np.int32)
    out = {}
    for r in (1.0, 6.0):
        depth = wp.array(limit, dtype=int, device="cpu")
        for j, smp in enumerate(stretches):
            args = [wp.array(smp, dtype=wp.vec3, device="cpu"), j, wp.array(P, dtype=wp.vec3, device="cpu"),
                    wp.array(group, dtype=int, device="cpu"), depth, r * r]
            wp.launch(sample_depth, dim=(len(P), 2), inputs=args, device="cpu", block_dim=1)
        out[r] = depth.numpy().tolist()
    # within 1 m: node 0 in stretch 2 (target 1 stops at its limit 1); group 1's world in stretch 0
    assert out[1.0] == [2, 1, 3, 3, 0]
    assert out[6.0] == [1, 1, 1, 3, 0]  # within 6 m: node 1 in stretch 1


def test_fused_launches_sample_as_the_launch_per_sample(cpu_blocks, monkeypatch):
    # the shared world's fused launches write the samples themselves (kernels.fused.Samples): the same
    # states, bounds and kept samples, bit for bit, as a launch of SAMPLE_EVERY steps per sample; with
    # MU recordings, so that the stretches are cut into several launches, and a stretch that is not a
    # whole number of SAMPLE_EVERY steps
    cfg = warpnet.small().replace(mission={"t_on": 0.5},
                                  integrator={"kernel": "fused", "steps_per_launch": 230})
    out = {}
    for on in (True, False):
        monkeypatch.setattr(warpnet.prefix, "KERNEL_SAMPLES", on)
        sim = warpnet.Simulator(cfg, device="cpu")
        p = sim.shared_prefix(record_mu=True, record_rate=300.0)
        t = sim.shared_trunk(warpnet.SPACE.mean[9:18], record_mu=True, record_rate=300.0)
        out[on] = (p, t)
    (p1, t1), (p0, t0) = out[True], out[False]
    assert len(p1.cp_steps) == 22 and p1.cp_steps[-1] == 5000 and len(t1.steps) > 1
    for f in ("cp_x", "cp_v", "cp_xc", "cp_lo", "cp_hi", "cp_zc", "mu_rec"):
        np.testing.assert_array_equal(getattr(p1, f), getattr(p0, f), err_msg=f)
    for f in ("lo", "hi", "zc_min", "zt_min", "mu_rec", "usable"):
        np.testing.assert_array_equal(getattr(t1, f), getattr(t0, f), err_msg=f)
    assert len(t1.states) == len(t0.states) == len(t1.samples) == len(t0.samples) == len(t1.steps)
    assert t1.per_stretch == t0.per_stretch == 6
    for a, b in zip(t1.states + t1.samples, t0.states + t0.samples, strict=True):
        np.testing.assert_array_equal(a.numpy(), b.numpy())
        assert np.isfinite(a.numpy()).all()
