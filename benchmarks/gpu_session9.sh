#!/usr/bin/env bash
# Next GPU session (prepared in session 7, not run yet): re-time the shipped fused kernel (v6 + the two
# loop-work removals) and the figures session 7 had no device time for. Parts, one call each on a warm
# machine: a: stepping, parity, 2,500-world rollouts, the 2,500-run study; b: the 20,000-run study, the
# PPO batch, 10,000-world rollouts; c: Newton at 20,000 worlds, CPU-against-GPU agreement, fast math
# against the float64 reference (carry [".devwarp/p2"] for part c: it unpacks the Newton wheel there).
set -u
export PYTHONUNBUFFERED=1 PYTHONPATH=/tmp/site:$PWD
OUT=${OUT:-runs/gpu9}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
PART=${1:-a}
if [ "$PART" = a ]; then
  for fm in 0 1; do
    WARPNET_FAST_MATH=$fm BENCH_SIZES=2500,10000 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_fm$fm.json" 2>&1 | q | grep knot
  done
  WARPNET_KERNEL=reference BENCH_SIZES=10000 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_reference.json" 2>&1 | q | grep knot
  timeout 120 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
  for fm in 0 1; do
    WARPNET_FAST_MATH=$fm BENCH_SIZES=2500 timeout 90 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_fm$fm.json" 2>&1 | q | grep "wall\|diverged"
  done
  timeout 90 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "wall"
  rm -rf "$OUT"/saltelli_fixed_M500
fi
if [ "$PART" = b ]; then
  timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "wall"
  rm -rf "$OUT"/saltelli_all_M1000
  timeout 90 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
  BENCH_SIZES=10000 timeout 150 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_10k.json" 2>&1 | q | grep "wall\|diverged"
fi
if [ "$PART" = c ]; then
  python3 -m zipfile -e .devwarp/p2/newton-1.8.0-py3-none-any.whl /tmp/site >/dev/null 2>&1
  BENCH_SIZES=20000 timeout 200 $B -k newton_steps --repeats 3 --out "$OUT/newton_20k.json" 2>&1 | q | grep "knot"
  timeout 200 $B -k agreement --out "$OUT/agreement.json" 2>&1 | q | tail -8
  WARPNET_FAST_MATH=1 timeout 200 $B -k fidelity --out "$OUT/fidelity_fast.json" 2>&1 | q | tail -8
fi
