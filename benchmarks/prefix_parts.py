"""Time the shared prefix and trunk of the reference net apart, three times each, and the trunk with
its samples not kept (the box test only): ``python -m benchmarks.prefix_parts [device]`` (session 14,
NOTES item 44)."""

from __future__ import annotations

import sys
import time

import numpy as np
import warp as wp

import warpnet
from warpnet import prefix as P

from .cases import _targets


def main(device: str = "cuda:0") -> None:
    sim = warpnet.Simulator(warpnet.reference(), device=device)
    sim.warmup()
    ctrl = warpnet.SPACE.mean[9:18]
    for keep in (True, False, True):
        sim.forget_prefix()
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        pre = P.compute(sim, 0, np.zeros(0, np.int64))
        wp.synchronize_device(sim.device)
        t1 = time.perf_counter()
        if keep:
            tr = P.compute_trunk(sim, pre, 0, np.zeros(0, np.int64), ctrl)
        else:
            saved = P.SAMPLE_KEEP
            P.SAMPLE_KEEP = False
            tr = P.compute_trunk(sim, pre, 0, np.zeros(0, np.int64), ctrl)
            P.SAMPLE_KEEP = saved
        wp.synchronize_device(sim.device)
        t2 = time.perf_counter()
        d = tr.depth(_targets(2500)[:, :3])  # the benchmark's 2,500 targets (rollout_reference)
        t3 = time.perf_counter()
        print(f"keep samples {keep}: prefix {t1 - t0:.3f} s, trunk {t2 - t1:.3f} s, depth {t3 - t2:.4f} s, "
              f"mean depth {d.mean():.2f} stretches", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:])
