"""``warpnet`` command line: simulate capture scenarios, write a results table, a summary and plots.

    warpnet run --n 16 --controller fixed --out runs/demo        # random targets, Fixed Control
    warpnet run --scenarios my.csv --out runs/mine               # given (n, 18) scenarios
    warpnet convergence --dt 2e-4 1e-4 5e-5 --n 8                # time-step convergence study
    warpnet info                                                 # config, device, model figures

Results are written chunk by chunk (``--chunk`` scenarios at a time) to ``results.csv``; ``--resume``
continues an interrupted run where it stopped, so nothing finished is lost.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="warpnet", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(s):
        s.add_argument("--preset", default="reference", help="reference | small | training")
        s.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: cuda if present)")
        s.add_argument("--dt", type=float, default=None, help="override the integration step, s")

    r = sub.add_parser("run", help="simulate scenarios and score them")
    common(r)
    r.add_argument("--n", type=int, default=16, help="number of random scenarios")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--scenarios", type=Path, help="CSV (header with the 18 input names) or .npy (n, 18)")
    r.add_argument("--controller", choices=["fixed", "inputs"], default="fixed",
                   help="fixed: the paper's Fixed-Control Net; inputs: use the scenarios' own controls")
    r.add_argument("--out", type=Path, default=Path("runs/latest"))
    r.add_argument("--chunk", type=int, default=0, help="scenarios per saved chunk (default: all, or 256)")
    r.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    r.add_argument("--record", action="store_true", help="record MU trajectories (10 Hz) and plot them")
    r.add_argument("--no-plots", action="store_true")

    c = sub.add_parser("convergence", help="time-step convergence study (CQI and t_close)")
    common(c)
    c.add_argument("--dts", type=float, nargs="+", default=[2e-4, 1e-4, 5e-5, 2.5e-5])
    c.add_argument("--n", type=int, default=8)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", type=Path, default=Path("runs/convergence"))

    i = sub.add_parser("info", help="print the config, device and model figures")
    common(i)
    return p


def _config(args):
    import warpnet

    cfg = warpnet.preset(args.preset)
    if args.dt:
        cfg = cfg.replace(integrator={"dt": args.dt})
    return cfg


def _load_scenarios(path: Path) -> np.ndarray:
    import warpnet

    if path.suffix == ".npy":
        return warpnet.SPACE.validate(np.load(path), what=str(path))
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path} has no rows")
    cols = {n: np.array([float(r[n]) for r in rows]) for n in warpnet.NAMES if n in rows[0]}
    return warpnet.SPACE.validate(warpnet.SPACE.from_records(cols), what=str(path))


def cmd_run(args) -> int:
    import warpnet

    cfg = _config(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    scen_file = out / "scenarios.npy"
    if args.resume and scen_file.exists():
        scen = np.load(scen_file)
    elif args.scenarios:
        scen = _load_scenarios(args.scenarios)
    else:
        if args.n < 1:
            raise SystemExit(f"--n = {args.n} is invalid: allowed >= 1")
        rng = np.random.default_rng(args.seed)
        scen = warpnet.SPACE.from_unit(rng.random((args.n, 18)))
    controller = warpnet.FixedControl() if args.controller == "fixed" else None
    sim = warpnet.Simulator(cfg, device=args.device, progress=True)
    # the scenarios as simulated (controls filled in) are saved before anything runs
    scen = sim.scenarios(scen[:, :9], controller) if controller else sim.scenarios(scen)
    np.save(scen_file, scen)
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    table = out / "results.csv"
    done = 0
    if args.resume and table.exists():
        with table.open() as fh:
            done = max(0, sum(1 for _ in fh) - 1)
    elif table.exists():
        table.unlink()
    chunk = args.chunk or (len(scen) if sim.device != "cpu" else min(len(scen), 256))
    print(f"warpnet: {len(scen)} scenarios ({cfg.name} net, dt = {cfg.integrator.dt:g} s) on {sim.device}; "
          f"{done} already done", file=sys.stderr)
    t0 = time.perf_counter()
    parts = []
    for lo in range(done, len(scen), chunk):
        res = sim.run(scen[lo:lo + chunk], record_mu=args.record)
        _append_rows(table, res, lo)
        parts.append(res)
        m = res.meta
        took = f"{m['prefix_s']:.1f} s" if m["prefix_s"] else "kept from before"
        shared = (f", {m['prefix_worlds']} from the shared free flight to t_on ({took})"
                  if m["prefix_worlds"] else "")
        if m["trunk_worlds"]:
            past = m["trunk_steps"] / m["prefix_worlds"] * cfg.integrator.dt
            shared += f", {m['trunk_worlds']} of them on along the shared thrust ({past:.1f} s on average)"
        print(f"  scenarios {lo}..{lo + len(res) - 1}: {m['wall_s']:.1f} s, "
              f"success {res.success.mean():.0%}{shared}", file=sys.stderr)
    wall = time.perf_counter() - t0
    allres = _read_table(table, scen)
    summary = allres.summary()
    summary.update({"device": sim.device, "preset": cfg.name, "dt": cfg.integrator.dt,
                    "wall_s_this_session": wall, "controller": args.controller})
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _print_summary(summary)
    if not args.no_plots:
        from .plots import capture_map, mu_trajectories

        capture_map(allres, out / "capture_map.png")
        recorded = [p for p in parts if p.mu_positions is not None]
        if recorded:
            mu_trajectories(recorded[0], out / "mu_trajectories.png")
    print(f"wrote {table}, {out / 'summary.json'} and plots in {out}", file=sys.stderr)
    return 0


def _append_rows(table: Path, res, offset: int) -> None:
    new = not table.exists()
    tmp = table.with_suffix(".part.csv")
    res.save_csv(tmp)
    with tmp.open() as src, table.open("a") as dst:
        header = src.readline()
        if new:
            dst.write(header)
        for line in src:
            k, rest = line.split(",", 1)
            dst.write(f"{int(k) + offset},{rest}")
    tmp.unlink()


def _read_table(table: Path, scen: np.ndarray):
    from .results import SCALARS, Results

    with table.open() as fh:
        rows = list(csv.DictReader(fh))
    idx = np.array([int(r["scenario"]) for r in rows])
    cols = {}
    for k in SCALARS:
        a = np.array([float(r[k]) for r in rows])
        if k in ("locked_pairs", "status", "steps"):
            a = a.astype(np.int64)
        cols[k] = a > 0.5 if k == "success" else a
    return Results(inputs=scen[idx], **cols)


def _print_summary(s: dict) -> None:
    keys = ["n", "n_ok", "n_diverged", "success_rate", "cqi_median", "fuel_median_kg", "locked_pairs_mean",
            "n_close_timeout", "n_never_opened"]
    for k in keys:
        if k in s:
            v = s[k]
            print(f"{k:>20s}  {v:.4g}" if isinstance(v, float) else f"{k:>20s}  {v}")


def cmd_convergence(args) -> int:
    from .convergence import convergence_study

    convergence_study(_config(args), dts=args.dts, n=args.n, seed=args.seed, device=args.device, out=args.out)
    return 0


def cmd_info(args) -> int:
    import warpnet

    cfg = _config(args)
    sim = warpnet.Simulator(cfg, device=args.device)
    nm = sim.model
    print(f"preset {cfg.name}: {cfg.net.n_side} x {cfg.net.n_side} knots, {nm.n_nodes} nodes, "
          f"{len(nm.links.i)} links, net mass {nm.net_mass:.3f} kg")
    print(f"device {sim.device}; dt {cfg.integrator.dt:g} s; highest frequency bound "
          f"{nm.highest_frequency():.0f} rad/s (explicit limit ~{2 / nm.highest_frequency():.2e} s)")
    print(json.dumps(cfg.to_dict(), indent=1))
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": cmd_run, "convergence": cmd_convergence, "info": cmd_info}[args.cmd](args)
    except ValueError as e:
        print(f"warpnet: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
