#!/usr/bin/env bash
# Sixth GPU session: the final fused kernel (v3 with in-place node registers and folded attitude
# lanes) against the reference kernels on the same machine; parity; the 2,500-run figures.
# Ran at commit ddc2c2c (fused v3b); WARPNET_FUSED_THREADS existed only there.
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu6}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
B="python3 -m benchmarks --device cuda:0"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
timeout 60 $B -k bandwidth --out "$OUT/bandwidth.json" 2>&1 | q | grep copy
WARPNET_KERNEL=reference timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/steps_reference.json" 2>&1 | q | grep "n=2500\|n=10000"
WARPNET_KERNEL=fused timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/steps_fused.json" 2>&1 | q | grep "n=2500\|n=10000"
WARPNET_KERNEL=fused WARPNET_FUSED_NPT=2 WARPNET_FUSED_THREADS=512 timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/steps_fused_npt2_t512.json" 2>&1 | q | grep "n=2500\|n=10000"
timeout 90 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
BENCH_SIZES=2500 timeout 60 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_auto.json" 2>&1 | q | grep "wall\|diverged"
timeout 60 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep -v "S_saltelli" | tail -3
rm -rf "$OUT"/saltelli_fixed_M500
timeout 90 $B -k scaling --repeats 3 --out "$OUT/scaling_fused.json" 2>&1 | q | grep "n=16384\|n=1\]"
