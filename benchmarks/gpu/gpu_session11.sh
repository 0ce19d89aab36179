#!/usr/bin/env bash
# Session 11 on one GPU (results: benchmarks/results/h100_session11/ or h200_session11/). "new" is this
# working tree (fused v10: worlds_per_block); the comparison tree, built here and carried:
#   .devv91 (v9.1, the last stop): mkdir .devv91 && git archive 50aab0d warpnet kernels uq rl benchmarks pyproject.toml | tar -x -C .devv91
#           (benchmarks/results removed: it need not travel)
# v10 (2 worlds per block, integrator.worlds_per_block; not kept) ran from the working tree of part a's
# call; its kernel is saved in benchmarks/results/h100_session11/kernels/fused_v10_wpb.py.txt. One call
# per part on a warm machine:
#   a: stepping of v9.1, v10 at 1 and 2 worlds per block (IEEE), parity of v10 at 2
#   e: stepping of v9.1 and the working tree (v9.2), IEEE and fast math; parity of v9.2
#   c: whole captures of 2,500 (v9.1 against the working tree)
#   d: the 2,500-run study, the PPO batch and the 20,000-run study (the working tree)
#   f: time by phase and whole captures of 2,500: v9.2 (.devv92: git archive f65f072 ..., as .devv91)
#      against the working tree
#   g: time by phase with each 1,000-step chunk recorded, and free-flight stepping at 2,500 and 10,000
#      worlds (the working tree)
#   h: v9.3 (.devv93: git archive af4d711 ..., as .devv91) against the working tree (v9.4): whole
#      captures of 2,500, time by phase, parity (v9.4: the segment split over two lanes of the world
#      warp; its kernel is saved in benchmarks/results/h100_session11/kernels/fused_v9.4.py.txt)
#   i: v9.3 against the working tree (v9.5): whole captures of 2,500 (A-B-A), parity
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu11}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
new() { PYTHONPATH=/tmp/site:$PWD "$@"; }
tree() { local d=$1; shift; (cd "$d" && PYTHONPATH=/tmp/site:$PWD "$@"); }  # tree DIR command...
# steps NAME SIZES RUNNER...: free-flight stepping (IEEE unless FMS is set)
steps() { local n=$1 sz=$2; shift 2; for fm in ${FMS:-0}; do
  echo "$n fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=$sz "$@" timeout 90 $B -k steps_reference --repeats 3 \
    --out "$OUT/${n}_steps_fm$fm.json" 2>&1 | q | grep knot; done; }
# rollout NAME SIZES RUNNER...: whole captures (IEEE unless FMS is set)
rollout() { local n=$1 sz=$2; shift 2; for fm in ${FMS:-0}; do
  echo "$n fm=$fm"; WARPNET_FAST_MATH=$fm BENCH_SIZES=$sz "$@" timeout 200 $B -k rollout_reference --repeats 1 \
    --out "$OUT/${n}_rollout_fm$fm.json" 2>&1 | q | grep "wall\|diverged\|score"; done; }
parity() { local n=$1; shift; "$@" timeout 120 $B -k kernel_parity --out "$OUT/${n}_parity.json" 2>&1 | q | grep "differing\|diverged"; }
PART=${1:-a}
case "$PART" in
  a) steps v91 10000 tree .devv91; WARPNET_FUSED_WPB=1 steps v10w1 10000 new
     WARPNET_FUSED_WPB=2 steps v10w2 10000 new; WARPNET_FUSED_WPB=2 parity v10w2 new ;;
  e) FMS="0 1" steps v91 10000 tree .devv91; FMS="0 1" steps v92 10000 new; parity v92 new ;;
  c) rollout v91 2500 tree .devv91; rollout v92 2500 new ;;
  f) for t in v92 v93; do
       if [ $t = v93 ]; then r=new; else r="tree .devv92"; fi
       echo "$t phases"; BENCH_SIZES=2500 $r timeout 200 $B -k rollout_phases --out "$OUT/${t}_phases.json" 2>&1 | q | grep phases
       rollout $t 2500 $r
     done ;;
  g) BENCH_SIZES=2500 new timeout 200 $B -k rollout_phases --out "$OUT/v93_phases_chunks.json" 2>&1 | q | grep phases
     steps v93 2500,10000 new ;;
  h) rollout v93 2500 tree .devv93; rollout v94 2500 new; parity v94 new
     BENCH_SIZES=2500 new timeout 200 $B -k rollout_phases --out "$OUT/v94_phases.json" 2>&1 | q | grep "wall\|knot"
     rollout v93b 2500 tree .devv93 ;;
  i) rollout v93 2500 tree .devv93; rollout v95 2500 new; parity v95 new; rollout v93b 2500 tree .devv93 ;;
  d) new timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "wall"
     rm -rf "$OUT"/saltelli_fixed_M500
     new timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
     new timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "wall"
     rm -rf "$OUT"/saltelli_all_M1000 ;;
esac
