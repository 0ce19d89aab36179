"""One fused launch of the reference net under a profiler's range, for Nsight Compute.

``ncu --profile-from-start off --clock-control none -k regex:rollout_fused --set full python3 -m
benchmarks.profile_launch --phase packed|closing [--n 2500]``: sets up ``n`` Fixed-Control worlds
(``cases._targets``), brings them to the phase asked for and makes one batch launch
(``steps_per_launch`` steps) between ``cuProfilerStart`` and ``cuProfilerStop``, so that the profiler
reads the counters of that launch only:

- ``packed``: from t = 0.2 s, the packed net whose threads are all slack (``-k steps_reference``'s
  workload);
- ``closing``: whole captures from the shared prefix, launched until at least half the worlds are in
  the closing phase (the phase a capture spends most of its time in, NOTES item 40).

Prints the phases' counts at the profiled launch. Without a profiler (or on the CPU) it runs as well:
the range calls then do nothing.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util

import numpy as np


def _profiler(on: bool) -> None:
    """cuProfilerStart / cuProfilerStop on the current context (no-op where there is no CUDA driver)."""
    name = ctypes.util.find_library("cuda") or "libcuda.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return
    (lib.cuProfilerStart if on else lib.cuProfilerStop)()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.profile_launch", description=__doc__)
    p.add_argument("--phase", choices=("packed", "closing"), default="packed")
    p.add_argument("--n", type=int, default=2500, help="worlds")
    p.add_argument("--device", default="cuda:0")
    a = p.parse_args(argv)
    if a.n < 1:
        p.error(f"--n = {a.n}: allowed n >= 1")

    import warp as wp

    from kernels.types import PHASE_CLOSING

    from .cases import _controls_mean, _sim, _targets

    sim = _sim(a.device)
    sim.warmup()
    K = sim.cfg.integrator.steps_per_launch
    scen = np.hstack([_targets(a.n), np.tile(_controls_mean(), (a.n, 1))])
    b = sim.batch(scen)
    if a.phase == "packed":
        b.advance(2000)
    else:
        sim.shared_prefix().start(b)
        while (b.wd.phase.numpy() == PHASE_CLOSING).mean() < 0.5:
            if b.steps >= sim._max_steps() - K:
                raise RuntimeError("fewer than half the worlds reached the closing phase")
            b.advance(K)
    wp.synchronize_device(sim.device)
    phases = np.bincount(b.wd.phase.numpy(), minlength=6)
    with wp.ScopedDevice(sim.device):
        _profiler(True)
        b.advance(K)
        wp.synchronize_device(sim.device)
        _profiler(False)
    print(f"profiled one launch of {K} steps at step {b.steps - K} ({a.phase}): worlds by phase "
          f"{phases.tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
