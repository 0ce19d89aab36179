#!/usr/bin/env bash
# Third GPU session: divergence on identical scenarios (GPU vs the CPU lists), rollouts with the
# default (reference) kernels and the winch cap, kernel parity, the 2,500-run Sobol study.
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu3}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
timeout 60 python3 - <<'PY' 2>&1 | grep -v -i warn | tee "$OUT/divergence.txt"
import numpy as np, warpnet
from benchmarks.cases import _targets
T = _targets(2500)[:160]
for kind in ("reference", "fused"):
    cfg = warpnet.reference().replace(integrator={"kernel": kind})
    r = warpnet.Simulator(cfg, device="cuda:0").run(T, controller=warpnet.FixedControl())
    print(kind, "capped, scenarios 0..159 diverged:", np.where(~r.ok)[0].tolist(), "stop", (r.steps[~r.ok] * 1e-4).round(2).tolist())
PY
B="python3 -m benchmarks --device cuda:0"
BENCH_SIZES=256,2500 timeout 100 $B -k rollout_reference --repeats 2 --out "$OUT/rollout.json" 2>&1 | grep -v -i warn | tail -14
timeout 80 $B -k saltelli_fixed --out "$OUT/saltelli.json" 2>&1 | grep -v -i warn | tail -8
timeout 80 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | grep -v -i warn | tail -12
