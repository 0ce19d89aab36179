"""Time-step convergence study: the same scenarios at successively halved steps.

t_close is decided before the net wraps the target and converges per scenario; CQI after contact is
chaotic (a float-rounding-sized change can flip a marginal capture), so it is compared both per
scenario (median difference) and through batch statistics (mean CQI, success rate).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["convergence_study"]


def convergence_study(cfg, *, dts, n: int = 8, seed: int = 0, device=None, out=None, targets=None,
                      progress: bool = True) -> dict:
    """Run the same Fixed-Control scenarios at each step in ``dts`` and compare consecutive steps.

    Args:
        cfg: base config (its dt is replaced).
        dts: steps to try, s (sorted from coarse to fine).
        n: number of scenarios (random target states, seeded) unless ``targets`` is given.
        out: folder for ``convergence.json``, ``convergence.md`` and ``convergence.png``.
    Returns:
        dict with per-dt results and the differences to the next finer step.
    """
    import warpnet

    dts = sorted((float(d) for d in dts), reverse=True)
    if targets is None:
        rng = np.random.default_rng(seed)
        targets = warpnet.SPACE.from_unit(rng.random((n, 18)))[:, :9]
    rows = {}
    for dt in dts:
        sim = warpnet.Simulator(cfg.replace(integrator={"dt": dt}), device=device, progress=progress)
        res = sim.run(targets, controller=warpnet.FixedControl())
        rows[dt] = {"cqi": res.cqi.tolist(), "t_close": res.t_close.tolist(), "ok": res.ok.tolist(),
                    "success": res.success.tolist(), "locked": res.locked_pairs.tolist(),
                    "wall_s": res.meta["wall_s"], "device": sim.device}
    report = {"preset": cfg.name, "n": len(targets), "seed": seed, "dts": dts, "runs": rows, "steps": []}
    for coarse, fine in zip(dts[:-1], dts[1:], strict=True):
        a, b = rows[coarse], rows[fine]
        ok = np.array(a["ok"]) & np.array(b["ok"])
        dc = np.abs(np.array(a["cqi"]) - np.array(b["cqi"]))[ok]
        dtc = np.abs(np.array(a["t_close"]) - np.array(b["t_close"]))[ok]
        ca, cb = np.array(a["cqi"])[ok], np.array(b["cqi"])[ok]
        sa, sb = np.array(a["success"])[ok], np.array(b["success"])[ok]
        any_ok = bool(ok.any())
        report["steps"].append({
            "dt": coarse, "vs": fine, "n_diverged": int((~np.array(a["ok"])).sum()),
            "t_close_max_abs_diff": float(dtc.max()) if any_ok else None,
            "cqi_median_abs_diff": float(np.median(dc)) if any_ok else None,
            "cqi_mean_diff": float(ca.mean() - cb.mean()) if any_ok else None,
            "success_rate_diff": float(sa.mean() - sb.mean()) if any_ok else None,
        })
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "convergence.json").write_text(json.dumps(report, indent=2))
        lines = ["| dt (s) | vs (s) | diverged | max abs dt_close (s) | median abs dCQI | d mean CQI "
                 "| d success |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for s in report["steps"]:
            def f(v):
                return "n/a" if v is None else f"{v:.4g}"
            lines.append(f"| {s['dt']:g} | {s['vs']:g} | {s['n_diverged']} | "
                         f"{f(s['t_close_max_abs_diff'])} | {f(s['cqi_median_abs_diff'])} | "
                         f"{f(s['cqi_mean_diff'])} | {f(s['success_rate_diff'])} |")
        (out / "convergence.md").write_text("\n".join(lines) + "\n")
        _plot(report, out / "convergence.png")
        print("\n".join(lines))
    return report


def _plot(report, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dts = report["dts"]
    cq = np.array([report["runs"][d]["cqi"] for d in dts])
    tc = np.array([report["runs"][d]["t_close"] for d in dts])
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(dts, np.log1p(cq), "o-", lw=0.8)
    ax[0].set(xscale="log", xlabel="dt (s)", ylabel="log(1 + CQI)", title="CQI per scenario")
    ax[1].plot(dts, tc - tc[-1], "o-", lw=0.8)
    ax[1].set(xscale="log", xlabel="dt (s)", ylabel="t_close - t_close(finest) (s)", title="t_close")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
