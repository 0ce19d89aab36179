"""Timing of the float64 reference (one CPU core).

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.baselines.bench_reference full  --out results/ref_full.pkl
    OMP_NUM_THREADS=1 python -m benchmarks.baselines.bench_reference short --snapshots results/ref_full.pkl \
        --lock-rest at_lock

``full`` runs one complete capture of the reference config (Fixed-Control mean scenario) with the fixed-step
scheme at dt = 1e-4 s and stores its result, with full-state snapshots every second from 10 s on
(``--lock-rest at_lock``: the lock-link variant without pre-stretch, see reference.NetModel).
``short`` times both integrators on 2 s of free flight from t = 0 and on 2 s around the first contact,
started from the last whole-second snapshot (of ``full``) before the first recorded contact.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402

from benchmarks.baselines.reference import _config, _params, simulate_fixed_step, simulate_rk23  # noqa: E402


def _summary(r: dict) -> dict:
    keys = ("t_open", "t_close", "t_end", "fuel", "locked_pairs", "V_n", "S_n", "q_n", "cqi", "success",
            "never_opened", "close_timeout", "diverged", "truncated", "n_steps", "wall_time_s", "nfev")
    return {k: (r[k].item() if hasattr(r[k], "item") else r[k]) for k in keys if k in r}


def full(out: str, dt: float, lock_rest: str) -> None:
    cfg = _config.reference()
    scen = _params.SPACE.mean
    t0 = time.perf_counter()
    r = simulate_fixed_step(cfg, scen, dt=dt, snapshot_times=tuple(np.arange(10.0, 36.0, 1.0)),
                            lock_rest=lock_rest)
    wall = time.perf_counter() - t0
    s = _summary(r)
    s["wall_per_sim_s"] = wall / r["t_end"]
    s["lock_rest"] = lock_rest
    print(json.dumps(s, indent=1), flush=True)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    with open(out, "wb") as fh:
        pickle.dump(r, fh)


def _report(name: str, t_s: float, r: dict) -> None:
    sim = r["t_end"] - t_s
    extra = f", {r['n_steps']} steps, nfev {r['nfev']}" if "nfev" in r else f", {r['n_steps']} steps"
    print(f"{name}: [{t_s:.2f}, {r['t_end']:.2f}] s: {r['wall_time_s']:.2f} s wall, "
          f"{r['wall_time_s'] / sim:.2f} s wall per simulated s{extra}; diverged {r['diverged']}", flush=True)


def short(snapshots: str | None, dt: float, horizon: float, lock_rest: str, rk_horizon: float,
          which: str) -> None:
    cfg = _config.reference()
    scen = _params.SPACE.mean
    if which in ("all", "free"):
        r = simulate_fixed_step(cfg, scen, dt=dt, t_end=horizon, lock_rest=lock_rest)
        _report("fixed-step free flight", 0.0, r)
        r = simulate_rk23(cfg, scen, t_end=horizon, lock_rest=lock_rest)
        _report("rk23 free flight", 0.0, r)
    if snapshots and which in ("all", "contact"):
        with open(snapshots, "rb") as fh:
            full_r = pickle.load(fh)
        con = np.flatnonzero(full_r["n_contacts"] > 0)
        t_c = full_r["mu_t"][con[0]]
        snap = max((s for s in full_r["snapshots"] if s["t"] <= t_c + 1e-9), key=lambda s: s["t"])
        t_s = snap["t"]
        r = simulate_fixed_step(cfg, scen, dt=dt, t_end=t_s + horizon, start=snap, lock_rest=lock_rest)
        _report(f"fixed-step contact (first contact {t_c:.1f} s)", t_s, r)
        r = simulate_rk23(cfg, scen, t_end=t_s + rk_horizon, start=snap, lock_rest=lock_rest)
        _report(f"rk23 contact (first contact {t_c:.1f} s)", t_s, r)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("mode", choices=["full", "short"])
    ap.add_argument("--out", default="results/ref_full.pkl")
    ap.add_argument("--snapshots", default=None)
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--horizon", type=float, default=2.0)
    ap.add_argument("--lock-rest", default="zero", choices=["zero", "at_lock"])
    ap.add_argument("--rk-horizon", type=float, default=2.0, help="RK23 horizon from the contact snapshot, s")
    ap.add_argument("--which", default="all", choices=["all", "free", "contact"])
    a = ap.parse_args()
    if a.mode == "full":
        full(a.out, a.dt, a.lock_rest)
    else:
        short(a.snapshots, a.dt, a.horizon, a.lock_rest, a.rk_horizon, a.which)


if __name__ == "__main__":
    main()
