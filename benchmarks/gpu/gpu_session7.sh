#!/usr/bin/env bash
# Seventh GPU session: fused v4 (branch-free links, one division per link, recordings checked once
# per step, contact data read only inside the bounding sphere, attitude row loaded late), with IEEE
# and with fast float32 math, against v3 (bench_v3/: a copy of commit 1a22a32, made with
# `mkdir bench_v3 && git archive 1a22a32 warpnet kernels benchmarks | tar -x -C bench_v3`) on the same
# machine. v4's kernel is results/h100_session7/kernels/fused_v4.py.txt (copy it to kernels/fused.py).
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu7}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
S="grep n=2500\|n=10000\|n=20000"
echo "== v3 (1a22a32)"
(cd bench_v3 && PYTHONPATH=/tmp/site:$PWD WARPNET_KERNEL=fused timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_v3.json" 2>&1 | q | $S)
export PYTHONPATH=/tmp/site:$PWD
echo "== v4 IEEE"
WARPNET_FAST_MATH=0 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_v4.json" 2>&1 | q | $S
echo "== v4 fast math"
WARPNET_FAST_MATH=1 timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_v4_fast.json" 2>&1 | q | $S
echo "== reference kernels"
WARPNET_KERNEL=reference timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_reference.json" 2>&1 | q | $S
echo "== parity v4 IEEE / fast"
WARPNET_FAST_MATH=0 timeout 120 $B -k kernel_parity --out "$OUT/parity_v4.json" 2>&1 | q | grep "differing\|diverged\|until"
WARPNET_FAST_MATH=1 timeout 120 $B -k kernel_parity --out "$OUT/parity_v4_fast.json" 2>&1 | q | grep "differing\|diverged\|until\|t_close"
echo "== rollouts 2,500"
WARPNET_FAST_MATH=0 BENCH_SIZES=2500 timeout 90 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_v4.json" 2>&1 | q | grep "wall\|diverged"
WARPNET_FAST_MATH=1 BENCH_SIZES=2500 timeout 90 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_v4_fast.json" 2>&1 | q | grep "wall\|diverged"
echo "== Sobol 2,500 fast"
WARPNET_FAST_MATH=1 timeout 90 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_fast.json" 2>&1 | q | grep -v "S_saltelli" | tail -3
rm -rf "$OUT"/saltelli_fixed_M500
