#!/usr/bin/env bash
# Session 10 on one GPU (results: benchmarks/results/h200_session10/, h100_session10/). "new" is this
# working tree; comparisons carry another tree: .devbase (the last stop's kernel, v6b), .devv81 (v8.1,
# kernels/fused.py = results/h100_session10/kernels/fused_v8.1.py.txt), .devablate/fused.py (the
# ablation copy, fused_v8.1_ablation.py.txt). One call per part on a warm machine:
#   a, b: v6b against the working tree (stepping, parity; 2,500-world rollouts)
#   c: ablation of v8.1 and 2 nodes per thread;  k, l: v8.1 against the working tree
#   e: the 2,500-run study and the PPO batch; f: the 20,000-run study; g: scaling (plot);
#   h: Newton at 2,500 and 20,000 worlds (carry .devwarp/p2); i: CPU against GPU; j: fast math
#      against the float64 reference; m: ablation of v9 (.devablate/fused.py, from the v9 kernel)
#   n, o: v9 (commit 9a0d5a6, its tree carried as .devv9) against the working tree (v9.1), the
#      reference kernels, 10,000 captures
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu10}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
base() { (cd .devbase && PYTHONPATH=/tmp/site:$PWD "$@"); }
new() { PYTHONPATH=/tmp/site:$PWD "$@"; }
PART=${1:-a}
if [ "$PART" = a ]; then
  for fm in 0 1; do
    echo "base fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=10000 base timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/base_steps_fm$fm.json" 2>&1 | q | grep knot
    echo "v8 fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=2500,10000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v8_steps_fm$fm.json" 2>&1 | q | grep knot
  done
  new timeout 120 $B -k kernel_parity --out "$OUT/v8_parity.json" 2>&1 | q | grep "differing\|diverged"
fi
if [ "$PART" = b ]; then
  echo base; BENCH_SIZES=2500 base timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/base_rollout.json" 2>&1 | q | grep "wall\|diverged"
  echo v8; BENCH_SIZES=2500 new timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/v8_rollout.json" 2>&1 | q | grep "wall\|diverged"
fi
if [ "$PART" = c ]; then
  # ablation of v8 (IEEE, 10,000 worlds of free flight): parts removed at compile time (WARPNET_ABLATE,
  # the physics is wrong by design, only the time counts) in a copy of the kernel (.devablate, carried)
  cp kernels/fused.py /tmp/fused_lib.py
  cp .devablate/fused.py kernels/fused.py
  for a in none phase links local gather euler phase,links,local,gather,euler; do
    r=$(WARPNET_ABLATE=$a BENCH_SIZES=10000 new timeout 60 $B -k steps_reference --repeats 3 --out /tmp/x.json 2>&1 | grep n=10000)
    echo "ablate=$a $r"
  done
  cp /tmp/fused_lib.py kernels/fused.py
  echo "npt=2"; WARPNET_FUSED_NPT=2 BENCH_SIZES=10000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v8_steps_npt2.json" 2>&1 | q | grep knot
fi
if [ "$PART" = d ]; then
  for fm in 0 1; do
    echo "v8.1 fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=2500 new timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/v81_rollout_fm$fm.json" 2>&1 | q | grep "wall\|diverged\|score\|knot"
  done
fi
if [ "$PART" = e ]; then
  new timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "wall"
  rm -rf "$OUT"/saltelli_fixed_M500
  new timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
fi
if [ "$PART" = f ]; then
  new timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "wall"
  rm -rf "$OUT"/saltelli_all_M1000
fi
if [ "$PART" = g ]; then
  new timeout 280 $B -k scaling --repeats 2 --out "$OUT/scaling_gpu.json" 2>&1 | q | grep "knot\|plot" | tail -40
fi
if [ "$PART" = h ]; then
  python3 -m zipfile -e .devwarp/p2/newton-1.8.0-py3-none-any.whl /tmp/site >/dev/null 2>&1
  BENCH_SIZES=2500,20000 new timeout 200 $B -k newton_steps --repeats 3 --out "$OUT/newton.json" 2>&1 | q | grep "knot"
  BENCH_SIZES=2500,20000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v8_steps_20k.json" 2>&1 | q | grep "knot"
fi
if [ "$PART" = i ]; then
  new timeout 250 $B -k agreement --out "$OUT/agreement.json" 2>&1 | q | tail -8
fi
if [ "$PART" = j ]; then
  WARPNET_FAST_MATH=1 new timeout 280 $B -k fidelity --out "$OUT/fidelity_fast.json" 2>&1 | q | tail -8
fi
if [ "$PART" = k ]; then
  # v9 (the world warp: phase machine, segments, tether and divergence flag on one warp; pose chunks)
  # against v8.1 (a copy of its tree in .devv81, carried) on the same machine
  v81() { (cd .devv81 && PYTHONPATH=/tmp/site:$PWD "$@"); }
  for fm in 0 1; do
    echo "v8.1 fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=10000 v81 timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v81_steps_fm$fm.json" 2>&1 | q | grep knot
    echo "v9 fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=2500,10000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v9_steps_fm$fm.json" 2>&1 | q | grep knot
  done
  new timeout 100 $B -k kernel_parity --out "$OUT/v9_parity.json" 2>&1 | q | grep "differing\|diverged"
fi
if [ "$PART" = l ]; then
  v81() { (cd .devv81 && PYTHONPATH=/tmp/site:$PWD "$@"); }
  echo "v8.1"; BENCH_SIZES=2500 v81 timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/v81_rollout.json" 2>&1 | q | grep "wall\|diverged\|score"
  for fm in 0 1; do
    echo "v9 fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=2500 new timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/v9_rollout_fm$fm.json" 2>&1 | q | grep "wall\|diverged\|score"
  done
fi
if [ "$PART" = m ]; then
  cp kernels/fused.py /tmp/fused_lib.py
  cp .devablate/fused.py kernels/fused.py
  for a in none world tether links local gather euler xvreg world,tether,links,local,gather,euler; do
    r=$(WARPNET_ABLATE=$a BENCH_SIZES=10000 new timeout 60 $B -k steps_reference --repeats 3 --out /tmp/x.json 2>&1 | grep n=10000)
    echo "ablate=$a $r"
  done
  cp /tmp/fused_lib.py kernels/fused.py
fi
if [ "$PART" = n ]; then
  v9() { (cd .devv9 && PYTHONPATH=/tmp/site:$PWD "$@"); }
  echo "v9"; BENCH_SIZES=10000 v9 timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v9_steps.json" 2>&1 | q | grep knot
  echo "v9.1"; BENCH_SIZES=2500,10000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/v91_steps.json" 2>&1 | q | grep knot
  echo "reference kernels"; WARPNET_KERNEL=reference BENCH_SIZES=10000 new timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/reference_steps.json" 2>&1 | q | grep knot
  new timeout 100 $B -k kernel_parity --out "$OUT/v91_parity.json" 2>&1 | q | grep "differing\|diverged"
fi
if [ "$PART" = o ]; then
  v9() { (cd .devv9 && PYTHONPATH=/tmp/site:$PWD "$@"); }
  echo "v9"; BENCH_SIZES=2500 v9 timeout 100 $B -k rollout_reference --repeats 1 --out "$OUT/v9_rollout.json" 2>&1 | q | grep "wall\|diverged"
  echo "v9.1"; BENCH_SIZES=2500,10000 new timeout 200 $B -k rollout_reference --repeats 1 --out "$OUT/v91_rollout.json" 2>&1 | q | grep "wall\|diverged\|score"
fi
