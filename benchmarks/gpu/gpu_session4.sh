#!/usr/bin/env bash
# Fourth GPU session (probe of the fused kernel v2): cold compile of both kernels, fused-vs-reference
# parity on the card, stepping throughput of both, fused rollouts and the 2,500-run Sobol study.
# Ran at commit c1b689e (fused v2); WARPNET_FUSED_REGS existed only in commits c1b689e-ddc2c2c.
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu4}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
B="python3 -m benchmarks --device cuda:0"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
timeout 240 $B -k compile --out "$OUT/compile.json" 2>&1 | q | tail -6
timeout 120 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | tail -14
for K in reference fused; do
  WARPNET_KERNEL=$K timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_$K.json" 2>&1 | q | tail -5
done
WARPNET_KERNEL=fused WARPNET_FUSED_REGS=112 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_fused_r112.json" 2>&1 | q | tail -5
WARPNET_KERNEL=fused BENCH_SIZES=2500 timeout 100 $B -k rollout_reference --repeats 2 --out "$OUT/rollout_fused.json" 2>&1 | q | tail -8
WARPNET_KERNEL=fused timeout 80 $B -k saltelli_fixed --out "$OUT/saltelli_fused.json" 2>&1 | q | tail -6
