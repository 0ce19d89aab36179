"""Benchmarks of the optional baselines (need extra packages; each skips cleanly without them)."""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

from .registry import benchmark

# One capture's time split by regime for the centred Fixed-Control scenario (benchmarks/NOTES.md): the
# whole-capture estimate below weights the measured rates by it.
CAPTURE_SPLIT_S = {"slack": 1.0, "taut": 17.0, "contact": 0.3, "closing": 10.0}
ONE_CORE_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


@benchmark("rk23_jax", devices=("cpu",))
def rk23_jax(rec, device, repeats, quick):
    """JAX + diffrax Bosh3 (the paper's stack) against SciPy RK23, float64, one world: wall s per sim. s.

    Regimes of the centred Fixed-Control capture of the reference net: slack (from the packed net),
    taut (open net at 10 s) and contact (from the first recorded contact), the start states from the
    float64 fixed-step scheme. XLA runs on one core (``XLA_FLAGS``, unless jax was imported earlier or
    the variable is set), like SciPy.
    """
    if "jax" not in sys.modules:  # XLA reads this when jax is first imported
        os.environ.setdefault("XLA_FLAGS", ONE_CORE_XLA)
    from .baselines import jax_diffrax as jd

    if not jd.AVAILABLE:
        rec.add("skipped", "jax/diffrax not installed", "")
        return
    import diffrax
    import jax

    from .baselines import reference as ref

    cfg = ref._config.reference()
    scen = ref._params.SPACE.mean
    model = ref.NetModel(cfg, scen)
    rtol, atol = 1e-6, 1e-9
    t_taut = 10.0
    w_slack, w_taut, w_contact, w_closing = (1.0, 0.02, 0.01, 0.01) if quick else (2.0, 0.2, 0.1, 0.1)
    short = {"slack": 1.0, "taut": 0.01, "contact": 0.01, "closing": 0.01}
    repeats = max(1, int(repeats))
    common = {"preset": cfg.name, "scenario": "SPACE.mean (centred Fixed-Control)", "n_nodes": model.n_nodes,
              "rtol": rtol, "atol": atol, "jax": jax.__version__, "diffrax": diffrax.__version__,
              "xla_flags": os.environ.get("XLA_FLAGS", ""), "device": "cpu", "repeats": repeats}

    # start states: the float64 fixed-step scheme (the kernels' scheme) from t = 0, snapshots at 10 s
    # (open, taut net), every 0.1 s up to the first recorded contact, and at 19.5 s (closing since 19.03 s)
    t_closing = 19.5
    t_stop = t_closing + 0.1
    snaps = (t_taut,) + tuple(np.round(np.arange(17.0, 19.0 + 1e-9, 0.1), 6)) + (t_closing,)
    w0 = time.perf_counter()
    fs = ref.simulate_fixed_step(cfg, scen, t_end=t_stop, snapshot_times=snaps, model=ref.NetModel(cfg, scen))
    fs_wall = time.perf_counter() - w0
    rec.add("fixed_step_wall_per_sim_s", fs_wall / fs["t_end"], "s/s", window=[0.0, fs["t_end"]],
            n_steps=fs["n_steps"], note="float64 NumPy semi-implicit Euler, dt = 1e-4 s (makes the start "
            "states)", **common)
    con = np.flatnonzero(fs["n_contacts"] > 0)
    if con.size == 0:
        rec.add("error", "no contact before 19 s in the fixed-step run", "")
        return
    t_c = float(fs["mu_t"][con[0]])
    by_t = {round(s["t"], 6): s for s in fs["snapshots"]}
    starts = {
        "slack": (None, 0.0, w_slack),
        "taut": (by_t[round(t_taut, 6)], t_taut, w_taut),
        "contact": (by_t[round(t_c, 6)], t_c, w_contact),
        "closing": (by_t[round(t_closing, 6)], t_closing, w_closing),
    }
    if by_t[round(t_closing, 6)]["phase_state"].phase != ref.CLOSING:
        rec.add("error", f"the fixed-step run is not closing at {t_closing} s", "")
        return

    net = jd.JaxNet(model)
    rates = {}
    for regime, (snap, t0, width) in starts.items():
        t1 = t0 + width
        cfg_w = {"window": [t0, t1], **common}
        if snap is not None:
            model.forces(np.concatenate([snap["x"], snap["v"]], axis=1), t0, snap["phase_state"], snap["q"],
                         snap["w"], None)
            cfg_w.update(start_phase=ref.PHASE_NAMES[snap["phase_state"].phase],
                         start=f"fixed-step snapshot at {t0:g} s", contacts_at_start=model.n_contacts)
        else:
            cfg_w.update(start_phase="FREE", start="packed net", contacts_at_start=0)
        # JAX: the first call of the first window includes tracing and XLA compilation
        r = jd.simulate_window(cfg, scen, None, t1, rtol=rtol, atol=atol, y0=snap, net=net, timed=True)
        runs = [r["run_s"]]
        for _ in range(repeats - 1):
            runs.append(jd.simulate_window(cfg, scen, None, t1, rtol=rtol, atol=atol, y0=snap, net=net,
                                           timed=False)["first_call_s"])
        if regime == "slack":
            rec.add("jax_compile_s", r["compile_s"], "s", note="first call minus second call (trace + XLA "
                    "compile; one compilation serves every window)", first_call_s=r["first_call_s"], **cfg_w)
        jax_run = statistics.median(runs)
        sims = []
        for _ in range(repeats):
            rr = ref.simulate_rk23(cfg, scen, rtol=rtol, atol=atol, t_end=t1, start=snap, model=model)
            sims.append(rr["wall_time_s"])
        sp_run = statistics.median(sims)
        sim_s = r["t_end"] - t0
        if (r["closing_reached"] and regime != "closing") or r["result"] != "successful":
            rec.add(f"{regime}_warning", f"JAX window ended early: {r['result']} at {r['t_end']:.6f} s", "",
                    **cfg_w)
        dist = np.linalg.norm(r["x_final"] - rr["x_final"], axis=1)
        rates[regime] = (jax_run / sim_s, sp_run / (rr["t_end"] - t0))
        rec.add(f"{regime}_jax_wall_per_sim_s", rates[regime][0], "s/s", runs_s=runs,
                contacts_at_end=r["n_contacts_end"], **cfg_w)
        rec.add(f"{regime}_scipy_rk23_wall_per_sim_s", rates[regime][1], "s/s", runs_s=sims, **cfg_w)
        rec.add(f"{regime}_ratio_scipy_over_jax", rates[regime][1] / rates[regime][0], "", **cfg_w)
        rec.add(f"{regime}_jax_steps", r["n_accepted"], "", rejected=r["n_rejected"], **cfg_w)
        rec.add(f"{regime}_scipy_rk23_steps", int(rr["n_steps"]), "", nfev=int(rr["nfev"]), **cfg_w)
        rec.add(f"{regime}_max_dx_jax_vs_scipy_m", float(dist.max()), "m", median_m=float(np.median(dist)),
                note="final knot/MU positions (distance per node); both rtol 1e-6 solvers of the same ODE, "
                "but the unfolding and the taut net are chaotic: see the short window", **cfg_w)
        # pointwise agreement over a short window from the same start (tests/test_baseline_jax.py)
        t1s = t0 + short[regime]
        a = jd.simulate_window(cfg, scen, None, t1s, rtol=rtol, atol=atol, y0=snap, net=net, timed=False)
        b = ref.simulate_rk23(cfg, scen, rtol=rtol, atol=atol, t_end=t1s, start=snap, model=model)
        dist = np.linalg.norm(a["x_final"] - b["x_final"], axis=1)
        rec.add(f"{regime}_max_dx_short_window_m", float(dist.max()), "m", median_m=float(np.median(dist)),
                **{**cfg_w, "window": [t0, t1s]})

    note = ("rates weighted by 1 s slack + 17 s taut + 0.3 s contact + 10 s closing (the centred capture: "
            "first contact at ~18.7 s, t_close 19.03 s, capture_duration 10 s)")
    for i, name in enumerate(("jax", "scipy_rk23")):
        est = sum(CAPTURE_SPLIT_S[k] * rates[k][i] for k in rates)
        rec.add(f"capture_estimate_{name}_s", est, "s", split_s=CAPTURE_SPLIT_S, note=note, **common)
