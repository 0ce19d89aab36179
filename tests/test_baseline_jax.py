"""The optional JAX + diffrax Bosh3 baseline (benchmarks/baselines/jax_diffrax.py) against the float64
NumPy reference (benchmarks/baselines/reference.py) on the reference 23 x 23 net.

Skipped when jax or diffrax is not installed. About 30 s on 2 cores, most of it the float64 fixed-step
run to 10 s that makes the taut state (the rest: one XLA compile, SciPy's RK23 on the windows).

Tolerances (all measured on this machine, final knot and MU positions, max over nodes and axes):

* right-hand side: the same float64 expressions in another order, so ``<= 1e-9`` relative to the
  largest acceleration (measured 2.1e-11 on the taut net, where ``d - l`` of a 1e-5 strain cancels five
  digits, 1.1e-13 in contact, 0 in the packed state). This is the check that the equations are the
  same: a 0.1 % change of the thread stiffness, the thread damping, the contact friction or the
  contact damping moves it by 8e-4, 1.6e-4, 3.4e-6 and 1.1e-6.
* 0-0.5 s from the packed net: every node flies ballistically (no link is taut yet), which any
  Runge-Kutta method integrates exactly: ``<= 1e-9 m`` (measured 2e-16 m).
* 0-1 s: the corner threads jerk taut at ~0.9 s (a kink in the force, many step rejections). Both
  solvers control the RMS norm over 3,205 state components, so a single component may carry ~57x
  ``atol + rtol |y|`` per step. Against a SciPy rtol 1e-10 solution the global error at rtol 1e-6 is
  9.0e-5 m (SciPy) and 4.8e-5 m (JAX), at rtol 1e-8 5.7e-7 m and 4.7e-7 m; so the bounds are
  ``2e-4 m`` at rtol 1e-6 (measured difference 4.2e-5 m) and ``1e-6 m`` at rtol 1e-8 (measured 9.4e-8 m).
* 10.00-10.01 s, taut open net (state of the fixed-step scheme at 10 s, rtol 1e-6): global errors
  against a diffrax rtol 1e-10 solution 1.05e-6 m (SciPy) and 5.2e-7 m (JAX); the net is chaotic and
  the solvers keep injecting errors (the difference grows ~10x per 0.01 s: 1.2e-5 m at 0.02 s, 3.8e-4 m
  at 0.05 s), so only short windows compare pointwise: bound ``1e-5 m`` (measured 1.2e-6 m).
* 10.00-10.01 s with an MU hitting the rim of the tilted, spinning target (a synthetic start: the
  10 s net translated next to the target, 1 m/s towards it): bound ``1e-5 m`` (measured 7.7e-7 m; the
  bounce moves the MU 1.3 cm off its ballistic path).
* the close-trigger event (Newton root find on diffrax's dense output against SciPy's event location):
  ``|dt_close| <= 1e-6 s`` (measured 6e-13 s); the window then goes on in CLOSING.
* CLOSING (a synthetic start: the 10 s net with the winch segments about to go taut and a stretched lock
  link): right-hand side within 1e-9 of the largest force (measured 2e-14); 0.01 s window ``1e-5 m``
  (measured 2.0e-6 m); lock events (a pair sent towards its partner): the same locks as SciPy
  (measured 4), states within ``1e-5 m`` (measured 2.2e-6 m).
* accepted steps within 25 % of SciPy's (same I controller, exponent 1/3): measured 227/238, 713/713,
  1365/1410, 1370/1418.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("jax")
pytest.importorskip("diffrax")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.baselines import jax_diffrax as jd  # noqa: E402
from benchmarks.baselines import reference as ref  # noqa: E402

T_TAUT = 10.0


def _maxdiff(a: dict, b: dict) -> float:
    return float(np.abs(a["x_final"] - b["x_final"]).max())


@pytest.fixture(scope="module")
def world():
    """Reference net, centred Fixed-Control scenario, one compiled JaxNet, the fixed-step state at 10 s."""
    cfg = ref._config.reference()
    scen = ref._params.SPACE.mean
    model = ref.NetModel(cfg, scen)
    net = jd.JaxNet(model)
    fs = ref.simulate_fixed_step(cfg, scen, t_end=T_TAUT, snapshot_times=(T_TAUT,), record_dt=1.0)
    return {"cfg": cfg, "scen": scen, "model": model, "net": net, "taut": fs["snapshots"][0]}


def _contact_start(model: ref.NetModel, snap: dict) -> dict:
    """The 10 s net translated so that MU1 sits 2 mm off the top rim of the target tilted 30 deg about
    x (edge region of the SDF), every node given an extra 1 m/s downwards."""
    q = ref.euler321_to_quat(math.radians(30.0), 0.0, 0.0)
    rot = ref.quat_to_rotmat(q)
    mu1 = model.mu_idx[0]
    n_edge = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    rim = model.P + rot @ (np.array([model.R_cyl, 0.0, model.h_cyl]) + (model.radius[mu1] + 2e-3) * n_edge)
    x = snap["x"] - snap["x"][mu1] + rim
    v = snap["v"].copy()
    v[:, 2] -= 1.0
    return jd.start_from_state(model, x, v, q, model.w0, T_TAUT)


def _n_contacts(model: ref.NetModel, x: np.ndarray, v: np.ndarray, q: np.ndarray, w: np.ndarray) -> int:
    model.forces(np.concatenate([x, v], axis=1), 0.0, ref.PhaseState(), q, w, None)
    return model.n_contacts


# ----------------------------------------------------------------------------------------------------
def test_available_and_refusals(world):
    assert jd.AVAILABLE and jd.IMPORT_ERROR is None
    cfg, scen, net = world["cfg"], world["scen"], world["net"]
    ms = cfg.mission
    with pytest.raises(ValueError, match="close timeout"):
        jd.simulate_window(cfg, scen, 0.0, ms.t_on + ms.close_timeout, net=net, timed=False)
    snap = dict(world["taut"])
    ps = ref.PhaseState()
    ps.phase = ref.DONE
    snap["phase_state"] = ps
    with pytest.raises(ValueError, match="DONE"):
        jd.simulate_window(cfg, scen, None, T_TAUT + 0.01, y0=snap, net=net, timed=False)
    ps.phase, ps.t_close = ref.CLOSING, T_TAUT - ms.capture_duration
    with pytest.raises(ValueError, match="past t_end"):
        jd.simulate_window(cfg, scen, None, T_TAUT + 0.01, y0=snap, net=net, timed=False)


def test_rhs_matches_reference(world):
    """The jitted right-hand side equals the reference's (forces / m, Euler, quaternion kinematics) in
    free flight, with the thrust on, and with nodes pressed into the spinning target."""
    import jax

    model, net = world["model"], world["net"]
    rhs = jax.jit(net.rhs)
    nn = model.n_nodes
    snap = world["taut"]
    contact = _contact_start(model, snap)
    contact["x"] = contact["x"] + contact["v"] * 0.01  # 1 cm into the rim and moving on
    states = [
        (model.x0, model.v0, model.q0, model.w0, ref.FREE),
        (snap["x"], snap["v"], snap["q"], snap["w"], ref.FREE),
        (snap["x"], snap["v"], snap["q"], snap["w"], ref.THRUST),
        (contact["x"], contact["v"], contact["q"], contact["w"], ref.FREE),
    ]
    for x, v, q, w, phase in states:
        y = np.concatenate([x, v], axis=1)
        ps = ref.PhaseState()
        ps.phase = phase
        f = model.forces(y, 0.0, ps, q, w, None)
        dq, dw = ref._rot_rhs(tuple(q), tuple(w), model.inertia)
        want = np.concatenate([np.concatenate([v, f * model.inv_mass[:, None]], axis=1).ravel(), dq, dw])
        got = np.asarray(rhs(0.0, np.concatenate([y.ravel(), q, w]), 1.0 if phase == ref.THRUST else 0.0))
        scale = max(np.abs(want[: 6 * nn].reshape(nn, 6)[:, 3:]).max(), 1.0)  # m/s^2; 0 when packed
        assert np.abs(got - want).max() <= 1e-9 * scale, (phase, np.abs(got - want).max(), scale)
    assert model.n_contacts >= 1  # the last state is in contact


def test_slack_free_flight(world):
    cfg, scen, net, model = world["cfg"], world["scen"], world["net"], world["model"]
    # 0-0.5 s: ballistic, integrated exactly by both
    r = jd.simulate_window(cfg, scen, 0.0, 0.5, net=net, timed=False)
    rr = ref.simulate_rk23(cfg, scen, t_end=0.5, model=model)
    assert r["t_end"] == 0.5 and r["result"] == "successful"
    assert _maxdiff(r, rr) <= 1e-9
    # 0-1 s: the corner threads go taut
    for rtol, atol, tol in ((1e-6, 1e-9, 2e-4), (1e-8, 1e-11, 1e-6)):
        r = jd.simulate_window(cfg, scen, 0.0, 1.0, rtol=rtol, atol=atol, net=net, timed=False)
        rr = ref.simulate_rk23(cfg, scen, t_end=1.0, rtol=rtol, atol=atol, model=model)
        assert _maxdiff(r, rr) <= tol, (rtol, _maxdiff(r, rr))
        # the target's rotation inside the state, against the closed-form torque-free solution
        _, w_exact = ref.torque_free_axisymmetric(ref.quat_to_rotmat(model.q0), model.w0, model.inertia[0],
                                                  model.inertia[2], 1.0)
        assert np.abs(r["w_final"] - w_exact).max() <= 2 * rtol * np.abs(w_exact).max()
        assert np.abs(rr["w_final"] - w_exact).max() <= 2 * rtol * np.abs(w_exact).max()
        # the same controller (I control, error order 3): accepted steps within 25 %
        assert abs(r["n_accepted"] - rr["n_steps"]) <= 0.25 * rr["n_steps"], (r["n_accepted"], rr["n_steps"])


def test_taut_window(world):
    cfg, scen, net, model, snap = world["cfg"], world["scen"], world["net"], world["model"], world["taut"]
    t1 = T_TAUT + 0.01
    r = jd.simulate_window(cfg, scen, None, t1, y0=snap, net=net)
    rr = ref.simulate_rk23(cfg, scen, t_end=t1, start=snap, model=model)
    assert r["t_end"] == pytest.approx(t1, abs=1e-12) and not r["closing_reached"]
    assert _maxdiff(r, rr) <= 1e-5, _maxdiff(r, rr)
    assert abs(r["n_accepted"] - rr["n_steps"]) <= 0.25 * rr["n_steps"], (r["n_accepted"], rr["n_steps"])
    assert r["run_s"] > 0 and r["first_call_s"] > 0  # compile_s ~ 0 here: the JaxNet is already compiled


def test_contact_window(world):
    cfg, scen, net, model = world["cfg"], world["scen"], world["net"], world["model"]
    start = _contact_start(model, world["taut"])
    assert _n_contacts(model, start["x"], start["v"], start["q"], start["w"]) == 0
    t1 = T_TAUT + 0.01
    r = jd.simulate_window(cfg, scen, None, t1, y0=start, net=net, timed=False)
    rr = ref.simulate_rk23(cfg, scen, t_end=t1, start=start, model=model)
    assert r["n_contacts_end"] >= 1
    assert _n_contacts(model, rr["x_final"], rr["v_final"], rr["q_final"], rr["w_final"]) >= 1
    assert _maxdiff(r, rr) <= 1e-5, _maxdiff(r, rr)
    # the contact acted: MU1 is off its ballistic path by far more than the threads alone move it (~3e-5 m)
    mu = model.mu_idx[0]
    ballistic = start["x"][mu] + 0.01 * start["v"][mu]
    assert np.linalg.norm(r["x_final"][mu] - ballistic) > 1e-3


def test_close_trigger_event(world):
    """THRUST window ending at the close trigger: the event time matches SciPy's t_close."""
    cfg, scen, net, model, snap = world["cfg"], world["scen"], world["net"], world["model"], world["taut"]
    t0 = cfg.mission.t_on + 1.0
    plane = model.P[2] - cfg.mission.close_offset
    x = snap["x"].copy()
    x[:, 2] += plane + 5e-3 - x[model.mu_idx, 2].max()  # the highest MU 5 mm above the plane
    x[:, 0] += 30.0  # beside the target, tether still slack
    start = jd.start_from_state(model, x, snap["v"], snap["q"], snap["w"], t0, phase=ref.THRUST)
    assert _n_contacts(model, x, snap["v"], snap["q"], snap["w"]) == 0
    r = jd.simulate_window(cfg, scen, None, t0 + 0.01, y0=start, net=net, timed=False)
    # the default record_dt (0.1 s): the terminal event precedes every t_eval point (a regression
    # test of reference.simulate_rk23, which used to fail there)
    rr = ref.simulate_rk23(cfg, scen, t_end=t0 + 0.004, start=start, model=model)
    assert r["closing_reached"] and r["result"] == "close trigger"
    assert t0 < r["t_close"] < t0 + 0.01 and r["t_end"] == pytest.approx(t0 + 0.01, abs=1e-12)
    assert abs(r["t_close"] - rr["t_close"]) <= 1e-6, (r["t_close"], rr["t_close"])


def _closing_start(model: ref.NetModel, snap: dict, locked=(0,), v=None) -> dict:
    """The 10 s net in CLOSING since 9.7 s: winch segments 0.2 m longer than the pairs' distances at
    10 s (so they go taut within 0.1 s), the pairs in ``locked`` locked at 99 % of their distance."""
    ps = ref.PhaseState()
    ps.phase, ps.t_close = ref.CLOSING, T_TAUT - 0.3
    seg = model.segment_lengths(snap["x"])
    ps.seg_len0 = seg + 0.2
    for s_ in locked:
        ps.locked[s_], ps.lock_len[s_] = True, 0.99 * seg[s_]
    start = jd.start_from_state(model, snap["x"], snap["v"] if v is None else v, snap["q"], snap["w"], T_TAUT,
                                phase=ref.CLOSING)
    start["phase_state"] = ps
    return start


def test_closing_rhs_and_window(world):
    """CLOSING: winch segments (reeled in, tension capped) and a stretched lock link; the right-hand
    side against the reference's (``<= 1e-9`` of the largest force, measured 2e-14) and a 0.01 s window
    against SciPy (``<= 1e-5 m`` as the taut window, measured 2.0e-6 m)."""
    import jax.numpy as jnp

    cfg, scen, net, model, snap = world["cfg"], world["scen"], world["net"], world["model"], world["taut"]
    start = _closing_start(model, snap)
    ps = start["phase_state"]
    y = np.concatenate([snap["x"], snap["v"]], axis=1)
    want = model.forces(y, T_TAUT, ps, snap["q"], snap["w"], None)
    closing = (jnp.float64(ps.t_close), jnp.asarray(ps.seg_len0), jnp.asarray(ps.locked, dtype=jnp.float64),
               jnp.asarray(ps.lock_len))
    yj = jnp.asarray(y)
    seg = np.asarray(net.closing_forces(yj, T_TAUT, closing))
    got = np.asarray(net.forces(yj, jnp.asarray(snap["q"]), jnp.asarray(snap["w"]), 0.0)) + seg
    assert np.abs(seg).max() > 1.0  # the closing forces act
    assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max(), np.abs(got - want).max()
    t1 = T_TAUT + 0.01
    r = jd.simulate_window(cfg, scen, None, t1, y0=start, net=net, timed=False)
    rr = ref.simulate_rk23(cfg, scen, t_end=t1, start=start, model=model)
    assert r["result"] == "successful" and r["locked_pairs"] == rr["locked_pairs"] == 1
    assert _maxdiff(r, rr) <= 1e-5, _maxdiff(r, rr)


def test_lock_events(world):
    """Lock events: lock_distance 2 mm below the shortest pair, whose second anchor is sent at 1 m/s
    towards the first; each lock is a terminal event and restarts the solve. The same pairs lock as in
    SciPy's RK23 (measured: 4, in 5 pieces) and the states agree within ``1e-5 m`` (measured 2.2e-6 m)."""
    cfg0, scen, snap = world["cfg"], world["scen"], world["taut"]
    seg = world["model"].segment_lengths(snap["x"])
    s1 = int(np.argmin(seg))
    cfg = cfg0.replace(closing={"lock_distance": float(seg[s1] - 2e-3)})
    model = ref.NetModel(cfg, scen)
    net = jd.JaxNet(model)
    a, b = model.pair_a[s1], model.pair_b[s1]
    v = snap["v"].copy()
    v[b] += (snap["x"][a] - snap["x"][b]) / seg[s1]
    start = _closing_start(model, snap, locked=(), v=v)
    t1 = T_TAUT + 0.01
    r = jd.simulate_window(cfg, scen, None, t1, y0=start, net=net, timed=False)
    rr = ref.simulate_rk23(cfg, scen, t_end=t1, start=start, model=model)
    assert r["locked"][s1] and r["n_pieces"] >= 2 and r["result"] == "successful"
    assert r["locked_pairs"] == rr["locked_pairs"] >= 1
    assert _maxdiff(r, rr) <= 1e-5, _maxdiff(r, rr)
