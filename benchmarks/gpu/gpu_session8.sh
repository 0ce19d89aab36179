#!/usr/bin/env bash
# Eighth GPU session (one H100): fused v7 (v4 + each closing segment evaluated once, by the anchor it
# starts from; recordings only at a launch's first step; MU heights read only while a trigger plane can
# fire) against v4 (bench_v4/) on the same machine, IEEE and fast math;
# parity; 2,500-world rollouts; the 2,500-run Sobol study (device time ran out for the rest).
# bench_v4/: a copy of warpnet/, kernels/, benchmarks/ with kernels/fused.py replaced by
# results/h100_session7/kernels/fused_v4.py.txt; v7 (the working tree then) is fused_v7.py.txt.
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu8}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
S="grep n=2500\|n=10000\|n=20000"
PART=${1:-all}  # a: stepping, parity; b: rollouts, 2,500-run study; c: 20,000-run study, PPO batch
# (separate calls on one warm machine)
if [ "$PART" = a ] || [ "$PART" = all ]; then
for v in v4; do
  echo "== $v fast math"
  (cd bench_$v && PYTHONPATH=/tmp/site:$PWD WARPNET_FAST_MATH=1 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_${v}_fast.json" 2>&1 | q | $S)
done
export PYTHONPATH=/tmp/site:$PWD
echo "== v7 fast math"
WARPNET_FAST_MATH=1 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_v7_fast.json" 2>&1 | q | $S
echo "== v7 IEEE"
WARPNET_FAST_MATH=0 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_v7.json" 2>&1 | q | $S
echo "== reference kernels"
WARPNET_KERNEL=reference timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_reference.json" 2>&1 | q | $S
echo "== parity v7 IEEE / fast"
WARPNET_FAST_MATH=0 timeout 120 $B -k kernel_parity --out "$OUT/parity_v7.json" 2>&1 | q | grep "differing\|diverged\|until"
fi
if [ "$PART" = b ] || [ "$PART" = all ]; then
export PYTHONPATH=/tmp/site:$PWD
echo "== rollouts"
WARPNET_FAST_MATH=0 BENCH_SIZES=2500 timeout 90 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_v7.json" 2>&1 | q | grep "wall\|diverged"
WARPNET_FAST_MATH=1 BENCH_SIZES=2500 timeout 90 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_v7_fast.json" 2>&1 | q | grep "wall\|diverged"
echo "== Sobol 2,500 IEEE"
WARPNET_FAST_MATH=0 timeout 90 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "wall\|took"
rm -rf "$OUT"/saltelli_fixed_M500
fi
if [ "$PART" = c ] || [ "$PART" = all ]; then
export PYTHONPATH=/tmp/site:$PWD
echo "== Sobol 20,000 (18 inputs), PPO batch"
timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "wall\|took"
rm -rf "$OUT"/saltelli_all_M1000
timeout 90 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged\|per_s"
fi
