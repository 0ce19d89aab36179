"""Newton baseline benchmark: the same tether net in Newton 1.8 (optional ``newton`` extra).

``python -m benchmarks -k newton_steps [--device cuda:0]``. Skips (one ``skipped`` record) when
``newton`` is not installed. See ``benchmarks/baselines/newton_net.py`` for the model and how it
differs from warpnet's physics.
"""

from __future__ import annotations

import os

from .registry import batch_sizes, benchmark


@benchmark("newton_steps")
def newton_steps(rec, device, repeats, quick):
    """Newton SolverSemiImplicit stepping of the reference net (one world per scenario): knot-steps/s."""
    from .baselines import newton_net

    if not newton_net.newton_available():
        rec.add("skipped", "newton not installed", "")
        return
    import newton
    import warp as wp

    wp.init()
    cache = wp.config.kernel_cache_dir
    cold = not (cache and os.path.isdir(cache) and any("newton" in e for e in os.listdir(cache)))
    cuda = device.startswith("cuda")
    if cuda:
        sizes = [256] if quick else [256, 2500, 10000, 20000]
        n_steps = 200 if quick else 2000
    else:
        sizes = [1, 2] if quick else [1, 4, 16]
        n_steps = 100 if quick else 1000
    sizes = batch_sizes(sizes)
    for k, n in enumerate(sizes):
        r = newton_net.run_newton(n, n_steps, device, repeats=repeats)
        cfg = {"n": n, "device": r.device, "n_steps": n_steps, "repeats": repeats, "dt": 1e-4,
               "newton": newton.__version__, "initial": "flat", "thrust": True,
               "target": "kinematic, spinning", "collide_every": 1, "steps_per_graph": 100 if cuda else 0}
        rec.add(f"knot_steps_per_s[n={n}]", r.knot_steps_per_s, "1/s",
                spread=[min(r.rates), max(r.rates)], rates=r.rates, finite=r.finite,
                note="stepping only, synchronised; collide + semi-implicit step + thrust + target spin",
                **cfg)
        cache_state = "cold" if cold and k == 0 else "warm"
        rec.add(f"compile_s[n={n}]", r.compile_s, "s", capture_s=r.capture_s, kernel_cache=cache_state,
                note="first steps: module load (compile when Warp's kernel cache is cold) and, on CUDA, "
                     "the first graph capture", **cfg)
        rec.add(f"build_s[n={n}]", r.build_s, "s", kernel_cache=cache_state,
                note="ModelBuilder.replicate + finalize + pipeline (with a cold cache it includes "
                     "compiling Newton's finalize kernels)", **cfg)
