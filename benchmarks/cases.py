"""The registered benchmarks. Each reports through ``rec.add(metric, value, unit, **config)``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .registry import batch_sizes, benchmark

SEED = 2025


def _targets(n: int, seed: int = SEED) -> np.ndarray:
    import warpnet

    return warpnet.SPACE.from_unit(np.random.default_rng(seed).random((n, 18)))[:, :9]


def _integrator(**over) -> dict:
    """Integrator options from the environment (WARPNET_KERNEL, WARPNET_FUSED_NPT, WARPNET_FAST_MATH,
    WARPNET_SHARED_PREFIX, WARPNET_SHARED_TRUNK: tuning runs and same-run baselines), then ``over``."""
    opts = {"kernel": os.environ.get("WARPNET_KERNEL", "auto")}
    if os.environ.get("WARPNET_SHARED_PREFIX"):
        opts["shared_prefix"] = os.environ["WARPNET_SHARED_PREFIX"] == "1"
    if os.environ.get("WARPNET_SHARED_TRUNK"):
        opts["shared_trunk"] = os.environ["WARPNET_SHARED_TRUNK"] == "1"
    if os.environ.get("WARPNET_FUSED_NPT"):
        opts["nodes_per_thread"] = int(os.environ["WARPNET_FUSED_NPT"])
    if os.environ.get("WARPNET_FAST_MATH"):
        opts["fast_math"] = os.environ["WARPNET_FAST_MATH"] == "1"
    return {**opts, **over}


def _sim(device: str, preset: str = "reference", cfg=None, **integrator):
    import warpnet

    cfg = warpnet.preset(preset) if cfg is None else cfg
    return warpnet.Simulator(cfg.replace(integrator=_integrator(**integrator)), device=device)


@benchmark("compile")
def compile_time(rec, device, repeats, quick):
    """Kernel compile time (cold when Warp's kernel cache holds no warpnet module yet) and cached load."""
    import warp as wp

    wp.init()
    cache = wp.config.kernel_cache_dir
    for kernel in ("reference", "fused"):
        code = ("import time, warp as wp; wp.config.log_level = wp.LOG_WARNING;"
                "wp.config.enable_cpu_blocks = True; import warpnet;"
                f"cfg = warpnet.reference().replace(integrator={{'kernel': {kernel!r}}});"
                f"s = warpnet.Simulator(cfg, device={device!r}); t = time.perf_counter(); s.warmup();"
                "print(time.perf_counter() - t)")
        mod = "integrate" if kernel == "reference" else "rollout_fused"
        cold = not any(mod in e for e in os.listdir(cache)) if cache and os.path.isdir(cache) else True
        for label in ("cold" if cold else "first", "cached"):
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                 env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
            rec.add(f"{kernel}_{label}_s", float(out.stdout.strip().splitlines()[-1]), "s", device=device)


def _rollout(rec, sim, n, repeats, label="rollout"):
    import warpnet

    t = _targets(n)
    walls, steps, scores, prefix = [], [], [], []
    for _ in range(repeats):
        sim.forget_prefix()  # every repeat steps its own shared prefix
        res = sim.run(t, controller=warpnet.FixedControl())
        walls.append(res.meta["wall_s"])
        steps.append(res.meta["step_s"])
        scores.append(res.meta["score_s"])
        prefix.append(res.meta["prefix_s"])
    # knot-steps stepped: the worlds that joined the shared trajectory did not step it themselves;
    # its own world did, once
    m = res.meta
    knot_steps = float(res.steps.sum() - m["shared_steps"] + m["shared_world_steps"]) * sim.model.n_knots
    cfg = {"n": n, "device": sim.device, "preset": sim.cfg.name, "dt": sim.cfg.integrator.dt,
           "repeats": repeats, "walls": walls, "shared_prefix": sim.cfg.integrator.shared_prefix,
           "shared_trunk": sim.cfg.integrator.shared_trunk,
           "prefix_worlds": m["prefix_worlds"], "trunk_worlds": m["trunk_worlds"],
           "shared_steps": m["shared_steps"], "prefix_s": prefix}
    rec.add(f"{label}_wall_s[n={n}]", float(np.median(walls)), "s", **cfg)
    rec.add(f"{label}_scenarios_per_s[n={n}]", n / float(np.median(walls)), "1/s", **cfg)
    rec.add(f"{label}_knot_steps_per_s[n={n}]", knot_steps / float(np.median(steps)), "1/s",
            note="knot-steps stepped (shared prefix once) per second of stepping (scoring excluded)", **cfg)
    rec.add(f"{label}_capture_knot_steps_per_s[n={n}]", float(res.steps.sum()) * sim.model.n_knots
            / float(np.median(steps)), "1/s", note="knot-steps of the whole captures (t = 0 to t_end) per "
            "second of stepping: above the stepped rate by what the shared prefix saves", **cfg)
    rec.add(f"{label}_score_s[n={n}]", float(np.median(scores)), "s", note="hulls and QoIs on the host",
            **cfg)
    rec.add(f"{label}_success_rate[n={n}]", float(res.success.mean()), "", **cfg)
    rec.add(f"{label}_n_diverged[n={n}]", int((~res.ok).sum()), "", **cfg)
    return res


@benchmark("bandwidth", devices=("cuda",))
def bandwidth(rec, device, repeats, quick):
    """The card's device-to-device copy bandwidth (read + write), the roofline's memory floor."""
    import warp as wp

    wp.init()
    n = (1 << 26) if quick else (1 << 28)  # float32 elements: 256 MiB / 1 GiB per buffer
    a = wp.zeros(n, dtype=float, device=device)
    b = wp.empty(n, dtype=float, device=device)
    wp.copy(b, a)
    wp.synchronize_device(device)
    rates = []
    for _ in range(max(repeats, 3)):
        t0 = time.perf_counter()
        for _ in range(10):
            wp.copy(b, a)
        wp.synchronize_device(device)
        rates.append(10 * 2 * 4 * n / (time.perf_counter() - t0))
    rec.add("copy_bytes_per_s", float(np.median(rates)), "B/s", note="read + write", bytes=4 * n,
            spread=[float(min(rates)), float(max(rates))], device=device)


@benchmark("rollout_reference")
def rollout_reference(rec, device, repeats, quick):
    """Full-physics Fixed-Control rollouts of the reference 23x23 net: scenarios/s and knot-steps/s."""
    sim = _sim(device)
    sim.warmup()
    if device == "cpu":
        sizes = [1, 2] if quick else [1, 16, 64]
    else:
        sizes = [256] if quick else [256, 2500, 10000]
    sizes = batch_sizes(sizes)
    for n in sizes:
        _rollout(rec, sim, n, 1 if n >= 64 or quick else repeats)


@benchmark("steps_reference")
def steps_reference(rec, device, repeats, quick):
    """Stepping throughput of the reference net over 2,000 free-flight steps from t = 0.2 s, with spread:
    the packed net, whose threads are all slack (the cheapest phase of a capture; rollout_phases has
    the rate by phase, rollout_reference over whole captures)."""
    sim = _sim(device)
    sim.warmup()
    if device == "cpu":
        sizes = [2] if quick else [1, 16, 64]
    else:
        sizes = [256] if quick else [256, 2500, 10000, 20000]
    sizes = batch_sizes(sizes)
    for n in sizes:
        b = sim.batch(np.hstack([_targets(n), np.tile(_controls_mean(), (n, 1))]))
        b.advance(2000)  # warm-up (graph capture, first launches)
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            b.advance(2000)
            b.done()  # host read: synchronises
            rates.append(n * 2000 * sim.model.n_knots / (time.perf_counter() - t0))
        rec.add(f"knot_steps_per_s[n={n}]", float(np.median(rates)), "1/s", n=n, device=sim.device,
                spread=[float(min(rates)), float(max(rates))], repeats=repeats)


@benchmark("rollout_phases")
def rollout_phases(rec, device, repeats, quick):
    """Where a batch of whole captures spends its time: stepping rate and wall time by phase (free
    flight, thrust, closing, the tail of the last worlds), from 1,000-step chunks timed one by one
    (each ends with a read of the worlds' steps, so the chunks are synchronised), with a plot;
    ``python -m benchmarks.phases`` summarises a stored result the same way."""
    from kernels.types import PHASE_CLOSING, PHASE_DONE, PHASE_FREE, PHASE_THRUST

    from . import phases

    sim = _sim(device)
    sim.warmup()
    n = batch_sizes([2] if device == "cpu" or quick else [2500])[0]
    b = sim.batch(np.hstack([_targets(n), np.tile(_controls_mean(), (n, 1))]))
    K = sim.cfg.integrator.steps_per_launch
    chunks = []
    s0 = b.wd.step.numpy().copy()  # (on the CPU numpy() is a view)
    while True:
        ph = b.wd.phase.numpy()
        live = ph < PHASE_DONE
        if not live.any():
            break
        t0 = time.perf_counter()
        b.advance(K)
        s1 = b.wd.step.numpy().copy()  # host read: synchronises
        chunks.append([b.steps - K, int(live.sum()), *(int((ph == k).sum()) for k in
                                                       (PHASE_FREE, PHASE_THRUST, PHASE_CLOSING)),
                       time.perf_counter() - t0, int((s1 - s0).sum())])
        s0 = s1
    rec.add(f"chunks[n={n}]", len(chunks), "", n=n, device=sim.device, columns=phases.COLUMNS, chunks=chunks)
    out = os.environ.get("OUT", os.path.join(os.path.dirname(__file__), "results"))
    os.makedirs(out, exist_ok=True)
    rec.add("plot", phases.plot(chunks, sim.cfg.integrator.dt, sim.model.n_knots, sim.device,
                                os.path.join(out, f"phases_{device.split(':')[0]}.png")), "")
    for key, (nc, wall, rate) in phases.summarize(chunks, sim.model.n_knots).items():
        cfg = {"n": n, "device": sim.device, "chunks": nc, "note": "chunks by benchmarks/phases.py:category"}
        rec.add(f"{key}_wall_s[n={n}]", wall, "s", **cfg)
        rec.add(f"{key}_knot_steps_per_s[n={n}]", rate, "1/s", **cfg)


@benchmark("taut_fraction")
def taut_fraction(rec, device, repeats, quick):
    """The share of the net's threads that are taut (longer than their natural length) at a few times
    of a Fixed-Control capture: why ``steps_reference`` (t = 0.2 s, the packed net) is the cheapest
    phase of a capture."""
    sim = _sim(device)
    n = batch_sizes([2])[0]
    b = sim.batch(np.hstack([_targets(n), np.tile(_controls_mean(), (n, 1))]))
    L, dt = sim.model.links, sim.cfg.integrator.dt
    net = np.flatnonzero((L.i < sim.model.n_knots) & (L.j < sim.model.n_knots))  # threads between knots
    for t in ([0.2, 1.0] if quick else [0.2, 2.0, 5.0, 10.0, 15.0]):
        b.advance(int(round(t / dt)) - b.steps)
        x, _ = b.state()
        d = np.linalg.norm(x[:, L.j[net]] - x[:, L.i[net]], axis=-1)
        rec.add(f"taut[t={t:g}s]", float((d > L.rest[net]).mean()), "", n=n, device=sim.device,
                threads=int(len(net)))


def _controls_mean():
    import warpnet

    return warpnet.SPACE.mean[9:]


@benchmark("agreement", devices=("cuda",))
def agreement(rec, device, repeats, quick):
    """The same scenarios on cuda and cpu: MU trajectories, trigger times, CQI and success."""
    import warpnet

    for preset, n in (("small", 32), ("reference", 16 if not quick else 2)):
        t = _targets(n, seed=7)
        out = {}
        for dev in (device, "cpu"):
            sim = _sim(dev, preset)
            out[dev] = sim.run(t, controller=warpnet.FixedControl(), record_mu=True)
        g, c = out[device], out["cpu"]
        dx = np.linalg.norm(g.mu_positions - c.mu_positions, axis=-1).max(axis=(0, 2))
        times = g.mu_times
        cfg = {"preset": preset, "n": n}
        for tt in (5.0, 10.0, 15.0, 20.0):
            k = np.searchsorted(times, tt)
            rec.add(f"{preset}_mu_max_dev_until_{tt:g}s", float(np.nanmax(dx[: k + 1])), "m", **cfg)
        rec.add(f"{preset}_t_open_max_diff", float(np.nanmax(np.abs(g.t_open - c.t_open))), "s", **cfg)
        rec.add(f"{preset}_t_close_max_diff", float(np.nanmax(np.abs(g.t_close - c.t_close))), "s", **cfg)
        rec.add(f"{preset}_cqi_median_abs_diff", float(np.nanmedian(np.abs(g.cqi - c.cqi))), "", **cfg)
        rec.add(f"{preset}_success_agree", float(np.mean(g.success == c.success)), "", **cfg)
        rec.add(f"{preset}_success_rate_gpu_cpu", [float(g.success.mean()), float(c.success.mean())], "",
                **cfg)
        rec.add(f"{preset}_diverged_gpu_cpu", [int((~g.ok).sum()), int((~c.ok).sum())], "", **cfg)


@benchmark("convergence")
def convergence(rec, device, repeats, quick):
    """Time-step convergence of the reference net: the same Fixed-Control scenarios at halved steps."""
    import warpnet
    from warpnet.convergence import convergence_study

    n = 8 if device == "cpu" or quick else 512
    out = os.environ.get("OUT", "runs")
    rep = convergence_study(warpnet.reference(), dts=[2e-4, 1e-4, 5e-5, 2.5e-5], n=n, device=device,
                            out=os.path.join(out, "convergence"), progress=False)
    for s in rep["steps"]:
        cfg = {"n": n, "dt": s["dt"], "vs": s["vs"]}
        for k in ("n_diverged", "t_close_max_abs_diff", "cqi_median_abs_diff", "cqi_mean_diff",
                  "success_rate_diff"):
            rec.add(f"{k}[dt={s['dt']:g}]", s[k], "", **cfg)
    rec.add("report", rep, "")


def _sobol_study(rec, device, label: str, study, M: int, n_runs: int, names, **kw):
    """Run ``study(sim, M=M, ...)`` end to end (design, rollouts, indices, files) and report its wall
    time and indices (first order Saltelli 2010, total Jansen, per output)."""
    sim = _sim(device)
    sim.warmup()
    out = os.path.join(os.environ.get("OUT", "runs"), f"{label}_M{M}")
    shutil.rmtree(out, ignore_errors=True)  # a benchmark times the whole study, never a resumed one
    t0 = time.perf_counter()
    st = study(sim, M=M, seed=0, out=out, **kw)
    wall = time.perf_counter() - t0
    cfg = {"runs": n_runs, "device": sim.device, "kernel": sim.kernel,
           "shared_prefix": sim.cfg.integrator.shared_prefix}
    rec.add(f"wall_s[M={M}]", wall, "s", timings=st.timings, **cfg)
    rec.add(f"results_s[M={M}]", st.timings["total_s"], "s", note="design, rollouts, indices and their JSON "
            "(the plots, written after, excluded)", **cfg)
    for name, oi in st.result.outputs.items():
        for key, est, vals, cis in (("S", "saltelli2010", oi.first, oi.first_ci),
                                    ("ST", "jansen", oi.total, oi.total_ci)):
            rec.add(f"{name}_{key}_{est}", {k: float(v) for k, v in zip(names, vals[est], strict=True)}, "",
                    ci={k: [float(a) for a in c] for k, c in zip(names, cis[est], strict=True)})


@benchmark("saltelli_fixed")
def saltelli_fixed(rec, device, repeats, quick):
    """The paper's Fixed-Control Sobol study (M = 500: 2,500 runs) end to end: design, rollouts, indices."""
    import uq
    from uq.studies import POSITION

    M = 2 if quick else (500 if device != "cpu" else 20)
    _sobol_study(rec, device, "saltelli_fixed", uq.fixed_control_sobol, M, M * 5, POSITION, n_boot=1000)


@benchmark("saltelli_all", devices=("cuda",))
def saltelli_all(rec, device, repeats, quick):
    """Sobol over all 18 inputs with M = 1,000 (20,000 runs) end to end: design, rollouts, indices."""
    import uq
    import warpnet

    M = 2 if quick else int(os.environ.get("SALTELLI_ALL_M", "1000"))
    _sobol_study(rec, device, "saltelli_all", uq.all_inputs_sobol, M, M * (len(warpnet.NAMES) + 2),
                 warpnet.NAMES, n_boot=200)


@benchmark("ppo_batch")
def ppo_batch(rec, device, repeats, quick):
    """One PPO update's worth of captures (2,048 one-decision episodes), random targets and controls.

    2,048 is stable-baselines3's default rollout buffer (n_steps = 2048); full physics. The PPO
    gradient step itself is not included (the policy is a small MLP)."""
    import warpnet

    n = 16 if quick or device == "cpu" else int(os.environ.get("PPO_BATCH", "2048"))
    rng = np.random.default_rng(SEED)
    scen = warpnet.SPACE.from_unit(rng.random((n, 18)))
    sim = _sim(device)
    sim.warmup()
    walls = []
    for _ in range(1 if n >= 64 else repeats):
        res = sim.run(scen)
        walls.append(res.meta["wall_s"])
    cfg = {"n": n, "device": sim.device, "kernel": sim.kernel}
    rec.add(f"wall_s[n={n}]", float(np.median(walls)), "s", walls=walls, **cfg)
    rec.add(f"captures_per_s[n={n}]", n / float(np.median(walls)), "1/s", **cfg)
    rec.add(f"success_rate[n={n}]", float(res.success.mean()), "", **cfg)
    rec.add(f"n_diverged[n={n}]", int((~res.ok).sum()), "", **cfg)


@benchmark("prefix_bounds")
def prefix_bounds(rec, device, repeats, quick):
    """The shared free-flight prefix of the reference net (warpnet.prefix): where its nodes went by
    t_on (the box, the least MU centroid height), how many of the benchmark's 2,500 targets may start
    from it, how long after t_on they join the Fixed-Control trunk, and the fastest node seen at
    1,000 samples (what PREFIX_MAX_SPEED is set against)."""
    import warpnet

    sim = _sim(device)
    t0 = time.perf_counter()
    p = sim.shared_prefix()
    cfg = {"device": sim.device, "kernel": sim.kernel, "reach_m": p.reach, "speed_cap": p.speed_cap}
    rec.add("prefix_s", time.perf_counter() - t0, "s", note="compile included", **cfg)
    rec.add("box_lowest_z", float(p.lo[2]), "m", **cfg)
    rec.add("mu_centroid_lowest_z", float(p.zc_min), "m", **cfg)
    rec.add("lead_of_lowest_node_over_mu_centroid", float(p.zc_min - p.lo[2]), "m", **cfg)
    n = 100 if quick else 2500
    scen = sim.scenarios(_targets(n), controller=warpnet.FixedControl())
    use = p.eligible(scen)
    rec.add(f"worlds_from_prefix[n={n}]", int(use.sum()), "", **cfg)
    # the others leave the prefix at the end of a stretch before their target acts
    early = p.join_steps(scen)[~use] * sim.cfg.integrator.dt
    rec.add(f"checkpoint_join_s[n={n}]", early.tolist(), "s", **cfg)
    # the Fixed-Control trunk past t_on: where the worlds join it
    t0 = time.perf_counter()
    tr = sim.shared_trunk(warpnet.SPACE.mean[9:18])
    rec.add("trunk_s", time.perf_counter() - t0, "s", **{**cfg, "reach_m": tr.reach})
    dt, K = sim.cfg.integrator.dt, sim.cfg.integrator.steps_per_launch
    rec.add("trunk_end_s", float(tr.steps[-1] * dt), "s", stretches=len(tr.steps), **cfg)
    joined = tr.depth(warpnet.SPACE.to_si(scen[use])[:, 0:3]) * K * dt
    rec.add(f"trunk_join_after_t_on_mean[n={n}]", float(joined.mean()), "s",
            quantiles_0_10_50_90_100=np.quantile(joined, [0, 0.1, 0.5, 0.9, 1]).round(2).tolist(), **cfg)
    b = sim.batch(warpnet.SPACE.mean[None, :])
    every = max(1, p.steps // 1000)
    vmax = 0.0
    while b.steps < p.steps:
        b.advance(min(every, p.steps - b.steps))
        vmax = max(vmax, float(np.linalg.norm(b.state()[1][0], axis=1).max()))
    rec.add("fastest_node_sampled", vmax, "m/s", samples=-(-p.steps // every), **cfg)


@benchmark("shared_world")
def shared_world(rec, device, repeats, quick):
    """The shared prefix and the Fixed-Control trunk with the fused kernel, their samples written by
    the shared world's own launches (``warpnet.prefix.KERNEL_SAMPLES``, one launch per stretch) or by a
    launch of SAMPLE_EVERY steps per sample (the loop before session 16), alternately; the small net
    on the CPU (``quick``: also on a GPU), else the reference net. Compile time excluded (``warmup``)."""
    import warp as wp

    import warpnet

    if device == "cpu":
        wp.config.enable_cpu_blocks = True
    preset = "small" if device == "cpu" or quick else "reference"
    sim = _sim(device, preset, kernel="fused")
    sim.warmup()
    cfg = {"device": sim.device, "preset": preset}
    for rep in range(max(2, repeats)):
        for on in (True, False):
            warpnet.prefix.KERNEL_SAMPLES = on
            try:
                sim.forget_prefix()
                t0 = time.perf_counter()
                sim.shared_prefix()
                wp.synchronize_device(sim.device)
                t1 = time.perf_counter()
                sim.shared_trunk(warpnet.SPACE.mean[9:18])
                wp.synchronize_device(sim.device)
                t2 = time.perf_counter()
            finally:
                warpnet.prefix.KERNEL_SAMPLES = True
            tag = "kernel_samples" if on else "launch_per_sample"
            rec.add(f"prefix_s[{tag}]", t1 - t0, "s", repeat=rep, **cfg)
            rec.add(f"trunk_s[{tag}]", t2 - t1, "s", repeat=rep, **cfg)


@benchmark("trunk_groups")
def trunk_groups(rec, device, repeats, quick):
    """An 18-input Saltelli design (M = 4, 80 rows; on a GPU M = 100, 2,000 rows) with and without the
    shared trunks (``integrator.shared_trunk``: one per set of controls that several rows share, here
    B's row with the C_i of the nine target inputs), alternately, on the small net (the reference net
    on a GPU unless ``quick``); checks the CQI are the same. Compile time excluded (``warmup``)."""
    import uq

    small = device == "cpu" or quick
    preset = "small" if small else "reference"
    X = uq.SaltelliDesign(None, M=4 if device == "cpu" else 100, seed=3).X
    cfg = {"device": device, "preset": preset, "rows": len(X)}
    cqi = {}
    for rep in range(max(2, repeats)):
        for on in (True, False):
            sim = _sim(device, preset, shared_trunk=on)
            sim.warmup()
            t0 = time.perf_counter()
            r = sim.run(X)
            tag = "trunks" if on else "no_trunk"
            rec.add(f"wall_s[{tag}]", time.perf_counter() - t0, "s", repeat=rep, prefix_s=r.meta["prefix_s"],
                    trunk_worlds=r.meta["trunk_worlds"], trunk_steps=r.meta["trunk_steps"], **cfg)
            cqi.setdefault(tag, np.nan_to_num(r.cqi))
    rec.add("cqi_identical", bool(np.array_equal(cqi["trunks"], cqi["no_trunk"])), "", **cfg)


@benchmark("plot_workers", devices=("cpu",))
def plot_workers(rec, device, repeats, quick):
    """A Sobol study's four plots (3 inputs, 3 outputs, 2,500 rows of synthetic outputs): the Sobol
    chart alone, and the four drawn in this process against drawn by uq.plotjobs workers (started 8 s
    before, as a study starts them before its evaluation), and what a worker saves by skipping the
    interpreter's shutdown (host only)."""
    import tempfile

    import uq
    from uq.plotjobs import PlotJobs
    from uq.plots import plot_sobol

    d = uq.SaltelliDesign(["X_D", "Y_D", "Z_D"], 500, seed=0)
    rng = np.random.default_rng(0)
    res = uq.analyze_sobol(d, {k: rng.random(len(d.X)) for k in ("cqi", "fuel", "log1p_cqi")}, n_boot=200,
                           seed=0)
    workers = min(4, os.cpu_count() or 1)
    with tempfile.TemporaryDirectory() as tmp:
        def jobs(tag):
            return [("plot_sobol", (res,), Path(tmp) / f"{tag}_s.png", {})] + [
                ("plot_scatter", (d.X_sub, d.names, res.data), Path(tmp) / f"{tag}_{k}.png", {"output": k})
                for k in res.data]

        PlotJobs(0).draw(jobs("warm"))  # matplotlib imported, fonts loaded
        inline, pooled, sobol = [], [], []
        for r in range(repeats):
            t0 = time.perf_counter()
            plot_sobol(res, Path(tmp) / f"sobol_{r}.png")  # the slowest of the four
            sobol.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            PlotJobs(0).draw(jobs(f"i{r}"))
            inline.append(time.perf_counter() - t0)
            pj = PlotJobs(workers)
            time.sleep(2 if quick else 8)
            t0 = time.perf_counter()
            pj.draw(jobs(f"w{r}"))
            pooled.append(time.perf_counter() - t0)
    cfg = {"plots": 4, "rows": len(d.X_sub), "repeats": repeats, "cores": os.cpu_count()}
    rec.add("plot_sobol_s", float(np.median(sobol)), "s", all=sobol, **cfg)
    rec.add("inline_draw_s", float(np.median(inline)), "s", all=inline, **cfg)
    rec.add("workers_draw_s", float(np.median(pooled)), "s", all=pooled, workers=workers, **cfg)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    walls = {}
    for key, code in (("exit", "import uq.plots"), ("os_exit", "import uq.plots, os; os._exit(0)")):
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, env=env)
            ts.append(time.perf_counter() - t0)
        walls[key] = float(np.median(ts))
    rec.add("worker_shutdown_saved_s", walls["exit"] - walls["os_exit"], "s",
            note="a process importing uq.plots: normal exit against os._exit", **walls)


def _worlds_differing(a, b) -> int:
    """Worlds of two runs of the same scenarios that differ in any bit of their results, final state or
    MU recordings (NaN equal to NaN)."""
    same = np.ones(len(a.cqi), bool)
    for f in ("t_open", "t_close", "locked_pairs", "status", "cqi", "steps", "final_positions",
              "mu_positions"):
        eq = np.isclose(getattr(a, f), getattr(b, f), rtol=0, atol=0, equal_nan=True)
        same &= eq.reshape(len(same), -1).all(axis=1)
    return int((~same).sum())


@benchmark("kernel_parity", devices=("cuda",))
def kernel_parity(rec, device, repeats, quick):
    """Fused against reference kernels on the same device and scenarios (results and final state)."""
    import warpnet

    for preset, n in (("small", 64), ("reference", 32)):
        t = _targets(n, seed=11)
        out = {}
        for kind in ("reference", "fused"):
            out[kind] = _sim(device, preset, kernel=kind).run(t, controller=warpnet.FixedControl(),
                                                                    keep_final=True, record_mu=True)
        a, b = out["reference"], out["fused"]
        dx = np.linalg.norm(a.mu_positions - b.mu_positions, axis=-1).max(axis=(0, 2))
        k15 = np.searchsorted(a.mu_times, 15.0)
        cfg = {"preset": preset, "n": n}
        differ = np.zeros(n, bool)
        for f in ("t_open", "t_close", "locked_pairs", "status", "cqi"):
            differ |= ~np.isclose(getattr(a, f), getattr(b, f), rtol=0, atol=0, equal_nan=True)
        rec.add(f"{preset}_worlds_differing", int(differ.sum()), "", **cfg)
        both = a.ok & b.ok
        diff = np.abs(a.final_positions[both] - b.final_positions[both]).max() if both.any() else float("nan")
        rec.add(f"{preset}_final_state_max_diff_ok_worlds", float(diff), "m", **cfg)
        rec.add(f"{preset}_diverged_ref_fused", [int((~a.ok).sum()), int((~b.ok).sum())], "", **cfg)
        rec.add(f"{preset}_mu_max_dev_until_15s", float(np.nanmax(dx[: k15 + 1])), "m", **cfg)
        rec.add(f"{preset}_t_close_max_diff", float(np.nanmax(np.abs(a.t_close - b.t_close))), "s", **cfg)
        rec.add(f"{preset}_success_rates_ref_fused", [float(a.success.mean()), float(b.success.mean())], "",
                **cfg)
        # the shared prefix (on above, the default) against every world stepped from t = 0
        c = _sim(device, preset, kernel="fused", shared_prefix=False).run(
            t, controller=warpnet.FixedControl(), keep_final=True, record_mu=True)
        rec.add(f"{preset}_prefix_worlds_differing", _worlds_differing(b, c), "",
                prefix_worlds=b.meta["prefix_worlds"], trunk_worlds=b.meta["trunk_worlds"],
                note="fused, shared prefix and trunk against none: results, final state and MU recordings",
                **cfg)
        # three sets of controls that several worlds share (a trunk each, stepped together) and worlds
        # with controls of their own, against every world stepped from t = 0
        scen = _sim(device, preset).scenarios(t, warpnet.FixedControl())
        rng = np.random.default_rng(12)
        lo_c, hi_c = warpnet.SPACE.lower[9:18], warpnet.SPACE.upper[9:18]
        sets = lo_c + (hi_c - lo_c) * rng.random((3, 9))
        own = np.arange(n) % 4 == 3
        scen[~own, 9:18] = sets[np.arange(n)[~own] % 4]
        scen[own, 9:18] = lo_c + (hi_c - lo_c) * rng.random((int(own.sum()), 9))
        runs = [_sim(device, preset, kernel="fused", shared_prefix=sp).run(
            scen, keep_final=True, record_mu=True) for sp in (True, False)]
        rec.add(f"{preset}_trunk_groups_worlds_differing", _worlds_differing(*runs), "",
                prefix_worlds=runs[0].meta["prefix_worlds"], trunk_worlds=runs[0].meta["trunk_worlds"],
                note="fused, three trunks of shared controls and worlds of their own, against no shared "
                     "trajectory: results, final state and MU recordings", **cfg)


def _reference_capture(args):
    import warpnet
    from benchmarks.baselines import reference as ref

    preset, row = args
    return ref.simulate_fixed_step(warpnet.preset(preset), row, dt=1e-4, record_dt=0.1)


@benchmark("fidelity", devices=("cpu", "cuda"))
def fidelity(rec, device, repeats, quick):
    """warpnet (float32) against the float64 NumPy reference on a fixed set of whole captures."""
    from concurrent.futures import ProcessPoolExecutor

    import warpnet

    n = 2 if quick else int(os.environ.get("FIDELITY_N", "8"))
    t = _targets(n, seed=3)
    sim = _sim(device)
    res = sim.run(t, controller=warpnet.FixedControl(), record_mu=True)
    scen = res.inputs
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as ex:
        refs = list(ex.map(_reference_capture, [("reference", row) for row in scen]))
    keys = ("t_open", "t_close", "cqi", "locked_pairs")
    f64 = {k: np.array([r[k] for r in refs], dtype=float) for k in keys}
    succ64 = np.array([bool(r["success"]) for r in refs])
    mu64 = [r["mu_traj"] for r in refs]
    for tt in (5.0, 10.0, 15.0):
        k = int(round(tt / 0.1))
        dev = max(float(np.linalg.norm(res.mu_positions[w, k] - mu64[w][k], axis=-1).max()) for w in range(n))
        rec.add(f"mu_max_dev_at_{tt:g}s", dev, "m", n=n, device=sim.device)
    rec.add("t_open_max_abs_diff", float(np.nanmax(np.abs(res.t_open - f64["t_open"]))), "s", n=n)
    rec.add("t_close_abs_diff", np.abs(res.t_close - f64["t_close"]).tolist(), "s", n=n)
    rec.add("cqi_f32_f64", [res.cqi.tolist(), f64["cqi"].tolist()], "", n=n)
    rec.add("locked_f32_f64", [res.locked_pairs.tolist(), f64["locked_pairs"].astype(int).tolist()], "", n=n)
    rec.add("success_agree", float(np.mean(res.success == succ64)), "", n=n)
    rec.add("reference_wall_s_per_capture", float(np.mean([r["wall_time_s"] for r in refs])), "s", n=n)


@benchmark("scaling")
def scaling(rec, device, repeats, quick):
    """Stepping cost against batch size and net size N (free flight), with a plot."""
    from concurrent.futures import ThreadPoolExecutor

    import warpnet

    Ns = [7, 15] if quick else [7, 11, 15, 23, 31]
    if device == "cpu":
        batches = [1, 4] if quick else [1, 4, 16, 64]
    else:
        batches = [16, 256] if quick else [1, 16, 256, 1024, 4096, 16384]
    steps = 200 if quick else (5000 if device == "cpu" else 2000)
    lanes = (os.cpu_count() or 1) if device == "cpu" else 1
    table = {}
    for N in Ns:
        sim = _sim(device, cfg=warpnet.reference().replace(net={"n_side": N, "side_length": float(N - 1)}))
        for nb in batches:
            scen = np.hstack([_targets(nb), np.tile(_controls_mean(), (nb, 1))])
            parts = np.array_split(np.arange(nb), min(lanes, nb))
            bs = [sim.batch(scen[p]) for p in parts]
            for b in bs:
                b.advance(2)  # compile, first launches, graph capture
            rates = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                if len(bs) == 1:
                    bs[0].advance(steps)
                    bs[0].done()
                else:
                    with ThreadPoolExecutor(len(bs)) as ex:
                        list(ex.map(lambda b: (b.advance(steps), b.done()), bs))
                rates.append(nb * steps * N * N / (time.perf_counter() - t0))
            table[(N, nb)] = float(np.median(rates))
            rec.add(f"knot_steps_per_s[N={N},n={nb}]", table[(N, nb)], "1/s", N=N, n=nb, steps=steps,
                    lanes=len(bs), device=sim.device, spread=[float(min(rates)), float(max(rates))])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for N in Ns:
        ax.plot(batches, [table[(N, b)] for b in batches], "o-", label=f"N = {N} ({N * N} knots)")
    ax.set(xscale="log", yscale="log", xlabel="worlds per batch", ylabel="knot-steps / s",
           title=f"warpnet stepping throughput ({device})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = os.environ.get("OUT", os.path.join(os.path.dirname(__file__), "results"))
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, f"scaling_{device.split(':')[0]}.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    rec.add("plot", path, "")


@benchmark("launch_parts", devices=("cuda",))
def launch_parts(rec, device, repeats, quick):
    """Where a fused launch's time goes at 2,500 worlds (from the thrust-on state of the shared prefix):
    the attitude-ahead kernel alone, the fused kernel alone, and the host loop of a run (``advance``,
    which overlaps the attitude ahead with the launch before on a second stream, then a read of the
    phases); and the shared prefix and trunk, each timed apart."""
    import warp as wp

    from kernels import fused as _fused
    from kernels.types import world_block

    sim = _sim(device)
    sim.warmup()
    n = batch_sizes([256] if quick else [2500])[0]
    K = sim.cfg.integrator.steps_per_launch
    t0 = time.perf_counter()
    prefix = sim.shared_prefix()
    wp.synchronize_device(sim.device)
    t_prefix = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.shared_trunk(_controls_mean())
    wp.synchronize_device(sim.device)
    t_trunk = time.perf_counter() - t0
    scen = np.hstack([_targets(n), np.tile(_controls_mean(), (n, 1))])
    b = sim.batch(scen)
    prefix.start(b)
    b.advance(K)  # first launches (attitude buffers, module load)
    nn = sim.model.n_nodes
    reps = max(3, repeats)

    def timed(fn):
        wp.synchronize_device(sim.device)
        t = time.perf_counter()
        for _ in range(reps):
            fn()
        wp.synchronize_device(sim.device)
        return (time.perf_counter() - t) / reps

    buf = b._atts[0]

    def att():  # on the batch's stream, alone (a run overlaps it with the launch before: Batch._attitude)
        wp.launch(_fused.attitude_ahead, dim=n, inputs=[b.m, b.wd, buf, 0, 1, buf, K, n], device=b.device,
                  block_dim=world_block(b.device))

    def fused():
        kernel = _fused.fused_kernel(nn, b._npt, sim.cfg.integrator.fast_math)
        wp.launch_tiled(kernel, dim=[n], inputs=[b.m, b.wd, b.a, buf, K, _fused._no_samples(b.device)],
                        block_dim=_fused.block_dim(nn, b._npt), device=b.device)

    def loop():
        b.advance(K)
        b.frozen()

    cfg = {"n": n, "device": sim.device, "steps_per_launch": K}
    rec.add("prefix_s", t_prefix, "s", **cfg)
    rec.add("trunk_s", t_trunk, "s", **cfg)
    rec.add(f"attitude_ahead_ms[n={n}]", 1e3 * timed(att), "ms", **cfg)
    rec.add(f"fused_ms[n={n}]", 1e3 * timed(fused), "ms", **cfg)
    rec.add(f"advance_and_read_ms[n={n}]", 1e3 * timed(loop), "ms", **cfg)


@benchmark("contact_warps", devices=("cpu",))
def contact_warps(rec, device, repeats, quick):
    """How many node warps of the fused kernel (32 consecutive nodes, one per thread) hold a node that
    runs each stage of the contact test, by phase: inside the target's bounding sphere, past the
    body-frame reject, in penetration (the reference kernels on 8 whole Fixed-Control captures from
    t = 0, sampled every 200 steps)."""
    import warp as wp

    import warpnet
    from kernels import contact as _contact
    from kernels.types import PHASE_CLOSING, PHASE_DONE, PHASE_THRUST

    sim = _sim(device, kernel="reference", shared_prefix=False, shared_trunk=False)
    tg = sim.cfg.target
    R, H, rad = tg.radius, 0.5 * tg.length, sim.model.radius
    bound = np.hypot(R, H) + rad.max() + 0.01
    n = 2 if quick else 8
    b = sim.batch(sim.scenarios(_targets(n), controller=warpnet.FixedControl()))
    nn = sim.model.n_nodes
    warps = -(-nn // 32)

    def sdf(pb):  # the kernels' signed distance (kernels.contact.cylinder_sdf) of body-frame points
        d, g = (wp.empty(len(pb), dtype=t, device=sim.device) for t in (float, wp.vec3))
        wp.launch(_contact.sdf_kernel, dim=len(pb), inputs=[
            wp.array(pb.astype(np.float32), dtype=wp.vec3, device=sim.device), R, H, d, g], device=sim.device)
        return d.numpy().copy()

    def count(mask):  # warps with a node in mask, nodes in mask
        pad = np.zeros(warps * 32, bool)
        pad[:nn] = mask
        return int(pad.reshape(warps, 32).any(axis=1).sum()), int(mask.sum())

    stats = {PHASE_THRUST: [], PHASE_CLOSING: []}
    while not b.done():
        b.advance(200)
        x, _ = b.state()
        ph, rot, c = b.wd.phase.numpy(), b.wd.rot.numpy(), b.wd.target_pos.numpy()
        for w in np.flatnonzero(ph < PHASE_DONE):
            if int(ph[w]) not in stats:
                continue
            r = x[w] - c[w]
            sphere = (r * r).sum(axis=1) < bound * bound
            pb = r @ rot[w]  # body frame: R^T r
            reach = (sphere & (pb[:, 0] ** 2 + pb[:, 1] ** 2 < (R + rad + 1e-3) ** 2)
                     & (np.abs(pb[:, 2]) < H + rad + 1e-3))
            stats[int(ph[w])].append([*count(sphere), *count(reach), *count(reach & (rad - sdf(pb) > 0))])
    for phase, rows in stats.items():
        m = np.asarray(rows, float).mean(axis=0)
        cfg = {"n": n, "warps": warps, "samples": len(rows), "phase": int(phase)}
        name = "thrust" if phase == PHASE_THRUST else "closing"
        for k, stage in enumerate(("sphere", "reach", "penetration")):
            rec.add(f"{name}_warps_{stage}", float(m[2 * k]), "", nodes=float(m[2 * k + 1]), **cfg)
