"""``python -m uq <study>``: run one of the paper's studies and write its files into ``--out``.

Examples::

    python -m uq fixed-control --M 500 --device cpu --out results/fixed
    python -m uq fixed-control --M 500 --out results/fixed --resume      # continue after an interruption
    python -m uq active-noise --controller fixed --noise 4.8 --out results/noise
    python -m uq perturbation-vs-mc --sigma 2.77 --delta 1 --n-mc 1000 --out results/pert
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

from .studies import STUDIES

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m uq", description="Run a UQ study of the tether-net capture.")
    ap.add_argument("study", choices=sorted(STUDIES), help="which study")
    ap.add_argument("--M", type=int, default=None,
                    help="base sample size (default 500; all-inputs 4000); the design has M (p + 2) rows")
    ap.add_argument("--sampler", choices=("random", "lhs", "sobol"), default="random",
                    help="base sampler (sobol needs M a power of two); default random")
    ap.add_argument("--seed", type=int, default=0, help="seed of the design, Monte Carlo draws and bootstrap")
    ap.add_argument("--device", default=None,
                    help="warpnet device, e.g. cpu or cuda:0 (default: cuda if available)")
    ap.add_argument("--preset", default="reference", help="warpnet config preset: reference, small, training")
    ap.add_argument("--sim", default="warpnet",
                    help="'warpnet' (warpnet.Simulator) or module:factory, called as "
                         "factory(preset, device), returning a simulator with .run or a batched "
                         "evaluator (a surrogate)")
    ap.add_argument("--controller", default="fixed",
                    help="Active studies: 'fixed' (warpnet.FixedControl) or module:attr (a controller, or a "
                         "class instantiated without arguments)")
    ap.add_argument("--out", default=None, help="output directory (default results/<study>)")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted study in --out")
    ap.add_argument("--chunk-size", type=int, default=500,
                    help="rows per simulator call, each saved when done (0: the whole design in one call)")
    ap.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples")
    ap.add_argument("--conf", type=float, default=0.95, help="confidence level of the intervals")
    ap.add_argument("--outputs", default="cqi,fuel", help="comma-separated result fields")
    ap.add_argument("--noise", type=float, default=4.8, help="active-noise: half-width of U[-h, h] in m")
    ap.add_argument("--sigma", type=float, default=2.77, help="perturbation-vs-mc: input sigma in m")
    ap.add_argument("--delta", type=float, default=1.0, help="perturbation-vs-mc: finite-difference step")
    ap.add_argument("--scheme", choices=("forward", "central"), default="forward")
    ap.add_argument("--n-mc", type=int, default=1000, help="perturbation-vs-mc: Monte Carlo samples")
    ap.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ap.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    return ap


def _import(spec: str):
    mod, _, attr = spec.partition(":")
    if not attr:
        raise SystemExit(f"expected module:attr, got {spec!r}")
    obj = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _make_sim(args):
    if args.sim == "warpnet":
        import warpnet  # lazy: heavy, and absent where only the analyses are used

        # the simulator's own bar shows the stepping inside each chunk (hours per chunk on a CPU)
        return warpnet.Simulator(warpnet.config.preset(args.preset), device=args.device,
                                 progress=not args.no_progress)
    return _import(args.sim)(args.preset, args.device)


def _make_controller(spec: str):
    if spec == "fixed":
        import warpnet

        return warpnet.FixedControl()
    obj = _import(spec)
    return obj() if isinstance(obj, type) else obj


def main(argv: Sequence[str] | None = None, *, sim=None, controller=None) -> int:
    """Run the CLI. ``sim`` / ``controller`` override the ones built from the arguments (tests)."""
    args = build_parser().parse_args(argv)
    out = args.out or f"results/{args.study.replace('-', '_')}"
    sim = sim if sim is not None else _make_sim(args)
    outputs = tuple(s for s in args.outputs.split(",") if s)
    kw = dict(out=out, resume=args.resume, chunk_size=args.chunk_size or None, progress=not args.no_progress,
              outputs=outputs, plots=not args.no_plots)
    if args.study in ("active-control", "active-noise") or (args.study == "perturbation-vs-mc"
                                                           and args.controller != "fixed"):
        if controller is None and hasattr(sim, "run"):
            controller = _make_controller(args.controller)
    if args.study == "perturbation-vs-mc":
        res = STUDIES[args.study](sim, controller, sigma=args.sigma, delta=args.delta, scheme=args.scheme,
                                  n_mc=args.n_mc, seed=args.seed, **kw)
        print(json.dumps({k: {kk: round(vv, 6) if isinstance(vv, float) else vv for kk, vv in v.items()}
                          for k, v in res.result["comparison"].items()}, indent=1))
    else:
        sobol_kw = dict(sampler=args.sampler, seed=args.seed, n_boot=args.n_boot, conf_level=args.conf, **kw)
        M = args.M or (4000 if args.study == "all-inputs" else 500)
        if args.study in ("active-control", "active-noise"):
            sobol_kw["controller"] = controller
        if args.study == "active-noise":
            sobol_kw["noise_halfwidth"] = args.noise
        res = STUDIES[args.study](sim, M=M, **sobol_kw)
        print(res.result.summary())
    t = res.timings
    print(f"evaluated {t.get('rows_evaluated_this_run')} of {t.get('rows')} rows this run in "
          f"{t.get('evaluate_s', 0):.2f} s; total {t.get('total_s', 0):.2f} s; files in {out}",
          file=sys.stderr)
    return 0
