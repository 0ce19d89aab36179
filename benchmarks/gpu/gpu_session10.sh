#!/usr/bin/env bash
# Session 10 on one GPU (results: benchmarks/results/h200_session10/, h100_session10/). "new" is this
# working tree; a comparison runs another tree beside it, built here and carried to the machine:
#   .devbase  (v6b, the last stop):  mkdir .devbase && git archive 9b635ab warpnet kernels uq rl benchmarks pyproject.toml | tar -x -C .devbase
#   .devv9    (v9):                  the same with commit 9a0d5a6
#   .devv81   (v8.1, never committed): the tree of d635199 with kernels/fused.py replaced by
#             benchmarks/results/h100_session10/kernels/fused_v8.1.py.txt
# The ablations swap in the kernel copies with wp.static switches saved beside the results. One call
# per part on a warm machine:
#   a, b: v6b against the working tree (stepping, parity; 2,500-world rollouts)
#   c: ablation of v8.1 and 2 nodes per thread;  k, l: v8.1 against the working tree
#   e: the 2,500-run study and the PPO batch; f: the 20,000-run study; g: scaling (plot);
#   h: Newton at 2,500 and 20,000 worlds (carry .devwarp/p2); i: CPU against GPU; j: fast math
#      against the float64 reference; m: ablation of v9
#   n, o: v9 against the working tree (v9.1), the reference kernels, 10,000 captures
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu10}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
KT=benchmarks/results/h100_session10/kernels
new() { PYTHONPATH=/tmp/site:$PWD "$@"; }
tree() { local d=$1; shift; (cd "$d" && PYTHONPATH=/tmp/site:$PWD "$@"); }  # tree DIR command...
# steps NAME SIZES RUNNER...: free-flight stepping (IEEE and fast math unless FMS is set)
steps() { local n=$1 sz=$2; shift 2; for fm in ${FMS:-0 1}; do
  echo "$n fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=$sz "$@" timeout 60 $B -k steps_reference --repeats 3 \
    --out "$OUT/${n}_steps_fm$fm.json" 2>&1 | q | grep knot; done; }
# rollout NAME SIZES RUNNER...: whole captures (IEEE and fast math unless FMS is set)
rollout() { local n=$1 sz=$2; shift 2; for fm in ${FMS:-0}; do
  echo "$n fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=$sz "$@" timeout 200 $B -k rollout_reference --repeats 1 \
    --out "$OUT/${n}_rollout_fm$fm.json" 2>&1 | q | grep "wall\|diverged\|score"; done; }
parity() { new timeout 120 $B -k kernel_parity --out "$OUT/$1_parity.json" 2>&1 | q | grep "differing\|diverged"; }
# ablate KERNEL_TXT PARTS...: the kernel copy's WARPNET_ABLATE switches, 10,000 worlds, IEEE
ablate() { local k=$1; shift; cp kernels/fused.py /tmp/fused_lib.py; cp "$k" kernels/fused.py
  for a in "$@"; do
    r=$(WARPNET_ABLATE=$a BENCH_SIZES=10000 new timeout 60 $B -k steps_reference --repeats 3 --out /tmp/x.json 2>&1 | grep n=10000)
    echo "ablate=$a $r"
  done; cp /tmp/fused_lib.py kernels/fused.py; }
PART=${1:-a}
case "$PART" in
  a) steps base 10000 tree .devbase; steps v8 2500,10000 new; parity v8 ;;
  b) rollout base 2500 tree .devbase; rollout v8 2500 new ;;
  c) ablate $KT/fused_v8.1_ablation.py.txt none phase links local gather euler phase,links,local,gather,euler
     FMS=0 WARPNET_FUSED_NPT=2 steps v81_npt2 10000 new ;;
  e) new timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "wall"
     rm -rf "$OUT"/saltelli_fixed_M500
     new timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged" ;;
  f) new timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "wall"
     rm -rf "$OUT"/saltelli_all_M1000 ;;
  g) new timeout 280 $B -k scaling --repeats 2 --out "$OUT/scaling_gpu.json" 2>&1 | q | grep "knot\|plot" | tail -40 ;;
  h) python3 -m zipfile -e .devwarp/p2/newton-1.8.0-py3-none-any.whl /tmp/site >/dev/null 2>&1
     BENCH_SIZES=2500,20000 new timeout 200 $B -k newton_steps --repeats 3 --out "$OUT/newton.json" 2>&1 | q | grep "knot"
     FMS=0 steps v9_20k 2500,20000 new ;;
  i) new timeout 250 $B -k agreement --out "$OUT/agreement.json" 2>&1 | q | tail -8 ;;
  j) WARPNET_FAST_MATH=1 new timeout 280 $B -k fidelity --out "$OUT/fidelity_fast.json" 2>&1 | q | tail -8 ;;
  k) steps v81 10000 tree .devv81; steps v9 2500,10000 new; parity v9 ;;
  l) FMS=0 rollout v81 2500 tree .devv81; FMS="0 1" rollout v9 2500 new ;;
  m) ablate $KT/fused_v9_ablation.py.txt none world tether links local gather euler xvreg \
       world,tether,links,local,gather,euler ;;
  n) FMS=0 steps v9 10000 tree .devv9; FMS=0 steps v91 2500,10000 new
     FMS=0 WARPNET_KERNEL=reference steps reference 10000 new; parity v91 ;;
  o) rollout v9 2500 tree .devv9; rollout v91 2500,10000 new ;;
esac
