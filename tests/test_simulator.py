"""Rollout API: batch parity, poisoned outputs, divergence isolation, chunking, recording, bad input."""

import numpy as np
import pytest
from conftest import random_scenarios

import warpnet
from kernels import types as T

FIELDS = ("cqi", "V_n", "S_n", "q_n", "fuel", "t_open", "t_close", "t_end", "locked_pairs", "status")


def small(**integrator):
    return warpnet.Simulator(warpnet.small().replace(integrator={"cpu_threads": 2, **integrator}),
                             device="cpu")


@pytest.fixture(scope="module")
def eight():
    sim = small()
    scen = random_scenarios(8, seed=11)
    return sim, scen, sim.run(scen, keep_final=True)


def test_world_alone_equals_world_in_batch_of_eight(eight):
    # Worlds never interact: world 5 alone (one lane) and inside 8 worlds split over 2 CPU lanes
    # must agree bit for bit.
    sim, scen, res8 = eight
    res1 = sim.run(scen[5:6], keep_final=True)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(res1, f)[0], getattr(res8, f)[5], err_msg=f)
    np.testing.assert_array_equal(res1.final_positions[0], res8.final_positions[5])


def test_chunked_batches_equal_one_batch(eight):
    sim, scen, res8 = eight
    chunked = small(max_batch=3).run(scen, keep_final=True)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(chunked, f), getattr(res8, f), err_msg=f)


def test_every_output_written(eight):
    # The second state buffer starts as NaN and recordings start as NaN: anything a kernel fails
    # to write would surface here.
    sim, scen, res = eight
    assert res.ok.all()
    for f in ("cqi", "V_n", "S_n", "q_n", "fuel", "t_close", "t_end"):
        assert np.all(np.isfinite(getattr(res, f))), f
    assert np.all(np.isfinite(res.final_positions))
    b = sim.batch(scen[:2])
    b.advance(3)  # odd: the latest state is the buffer that started poisoned
    x, v = b.state()
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(v))


def test_results_follow_the_model(eight):
    sim, scen, res = eight
    cfg = sim.cfg
    np.testing.assert_allclose(res.t_end - res.t_close, cfg.mission.capture_duration, atol=1e-9)
    assert np.all(res.t_close >= cfg.mission.t_on)
    assert np.all(res.t_close <= cfg.mission.t_on + cfg.mission.close_timeout + 1e-9)
    np.testing.assert_allclose(res.fuel, 4 * 0.0014 * (res.t_close - 15.0) * scen[:, 17])
    timeout = (res.status & 2) != 0
    np.testing.assert_allclose(res.t_close[timeout], 25.0, atol=1e-9)
    np.testing.assert_allclose(res.cqi, warpnet.cqi(res.V_n, res.S_n, res.q_n, cfg.target))
    assert np.all((res.locked_pairs >= 0) & (res.locked_pairs <= 12))


def test_diverged_world_is_flagged_and_isolated():
    sim = small(cpu_threads=1)
    scen = random_scenarios(3, seed=4)
    clean = sim.run(scen, keep_final=True)
    b = sim.batch(scen)
    b.advance(10_000)
    x, v = b.state()
    v[1, 7] = np.nan  # world 1 goes non-finite mid-flight
    b.set_state(x, v)
    while not b.done():
        b.advance(1000)
    res = b.results(keep_final=True)
    assert list(res.ok) == [True, False, True]
    assert np.isnan(res.cqi[1]) and not res.success[1]
    assert warpnet.status_names(res.status[1]).endswith("diverged")
    assert b.world()["step"][1] <= 10_001  # frozen at once
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(res, f)[[0, 2]], getattr(clean, f)[[0, 2]], err_msg=f)
    s = res.summary()
    assert s["n_diverged"] == 1 and s["n_ok"] == 2  # excluded from the statistics


def test_explicit_blow_up_is_flagged():
    # dt far above the stability limit (1.7e-4 s): the explicit step blows up and must be flagged
    sim = warpnet.Simulator(warpnet.small().replace(integrator={"dt": 1e-3, "steps_per_launch": 100}),
                            device="cpu")
    res = sim.run(random_scenarios(2, seed=1))
    assert not res.ok.any() and np.all(np.isnan(res.cqi))


def test_recording_mu_positions_and_snapshots():
    sim = small()
    scen = random_scenarios(2, seed=3)
    res = sim.run(scen, record_mu=True, record_rate=10.0, snapshot_times=[0.0, 5.0])
    assert res.mu_positions.shape[1:] == (len(res.mu_times), 4, 3)
    np.testing.assert_allclose(np.diff(res.mu_times), 0.1)
    # frame 0 is the packed state; frames up to t_end are written, later ones stay NaN
    x0_mu = np.broadcast_to(sim.model.x0[-4:], (2, 4, 3))
    np.testing.assert_allclose(res.mu_positions[:, 0], x0_mu, atol=1e-6)
    for w in range(2):
        live = res.mu_times <= res.t_end[w] - 1e-9
        assert np.all(np.isfinite(res.mu_positions[w, live]))
        assert np.all(np.isnan(res.mu_positions[w, res.mu_times > res.t_end[w] + 1e-9]))
    # MUs fly at 2 m/s along -k until t_on (the net barely pulls a 2 kg MU): z(5 s) ~ -10 m
    k5 = np.argmin(np.abs(res.mu_times - 5.0))
    assert np.all(np.abs(res.mu_positions[:, k5, :, 2] + 10.0) < 0.5)
    assert res.snapshots.shape == (2, 2, sim.model.n_nodes, 3)
    np.testing.assert_allclose(res.snapshots[:, 1, -4:], res.mu_positions[:, k5], atol=1e-5)


def test_fixed_control_and_observations():
    sim = small()
    targets = random_scenarios(3, seed=2)[:, :9]
    res = sim.run(targets, controller=warpnet.FixedControl())
    np.testing.assert_allclose(res.inputs[:, 9:], np.repeat(warpnet.SPACE.mean[None, 9:], 3, axis=0))
    np.testing.assert_array_equal(res.inputs[:, :9], targets)
    seen = []

    def spy(obs):
        seen.append(obs.copy())
        return warpnet.FixedControl()(obs)

    noisy = targets + 1.0
    sim.scenarios(targets, spy, observations=noisy)
    np.testing.assert_array_equal(seen[0], noisy)


@pytest.mark.parametrize("bad,match", [
    (np.zeros((2, 17)), r"shape \(n, 18\)"),
    (np.full((1, 18), np.nan), "X_D"),
])
def test_bad_scenarios_rejected(bad, match):
    with pytest.raises(ValueError, match=match):
        small().run(bad)


def test_out_of_range_names_field_value_and_range():
    scen = random_scenarios(2)
    scen[1, 13] = 70.0
    msg = r"theta_1 \(column 13\) of row 1 is 70 deg: allowed range \[35, 55\]"
    with pytest.raises(ValueError, match=msg):
        small().run(scen)


def test_bad_controller_and_options_rejected():
    sim = small()
    t = random_scenarios(2)[:, :9]
    with pytest.raises(ValueError, match=r"controller returned shape"):
        sim.run(t, controller=lambda obs: np.zeros((2, 8)))
    with pytest.raises(ValueError, match="F_T"):
        sim.run(t, controller=lambda obs: np.tile(np.r_[np.zeros(4), np.full(4, 45.0), 99.0], (2, 1)))
    with pytest.raises(ValueError, match="record_rate"):
        sim.run(random_scenarios(1), record_mu=True, record_rate=-1.0)
    with pytest.raises(ValueError, match="snapshot_times"):
        sim.run(random_scenarios(1), snapshot_times=[100.0])
    with pytest.raises(ValueError, match="observations"):
        sim.run(t, controller=warpnet.FixedControl(), observations=np.zeros((3, 9)))


def test_phases_reach_frozen():
    sim = small()
    b = sim.batch(random_scenarios(2))
    while not b.done():
        b.advance(5000)
    assert np.all(b.world()["phase"] == T.PHASE_FROZEN)


@pytest.mark.parametrize("scorer", ["thread", "processes"])
def test_prescored_hulls_equal_hulls_at_the_end(eight, scorer):
    # on a GPU the host computes the hulls of finished worlds while the device steps the others
    # (Batch.prescore), on a thread or in worker processes (warpnet.hullpool); the scores must be
    # those computed once every world is frozen
    from warpnet.hullpool import HullPool, HullThread

    sim, scen, res8 = eight
    b = sim.batch(scen)
    ex = HullThread() if scorer == "thread" else HullPool(2)
    try:
        while True:  # as Simulator._run_chunk does
            b.advance(sim.cfg.integrator.steps_per_launch)
            if b.done():
                break
            b.prescore(ex)
        res = b.results(keep_final=True, scorer=ex)
    finally:
        ex.close()
    assert 0 < b._prescored.sum() < len(scen) and b._hull_jobs
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(res, f), getattr(res8, f), err_msg=f)


def test_hull_pool_matches_hulls_and_survives_a_dead_worker():
    from warpnet.hullpool import HullPool
    from warpnet.qoi import hulls

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(40, 60, 3)) * [3.0, 2.0, 1.0]
    vol, area = hulls(pts, 1)
    pool = HullPool(2)
    try:
        assert len(pool) == 2
        jobs = pool.map(pts)
        assert len(jobs) == 2
        for rows, job in jobs:  # the same function on the same points: the same bits
            v, a = job.result(timeout=60)
            np.testing.assert_array_equal(v, vol[rows])
            np.testing.assert_array_equal(a, area[rows])
        pool._workers[0].proc.kill()
        pool._workers[0].proc.wait()
        job = pool.submit(pts[:3])  # goes to the live worker, or fails (results() then computes here)
        try:
            np.testing.assert_array_equal(job.result(timeout=60)[0], vol[:3])
        except RuntimeError:
            pass
        pool._workers[1].proc.kill()
        pool._workers[1].proc.wait()
        with pytest.raises(RuntimeError):
            for _ in range(3):  # once the readers have seen both deaths, every job fails
                pool.submit(pts[:3]).result(timeout=60)
    finally:
        pool.close()
