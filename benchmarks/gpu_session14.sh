#!/usr/bin/env bash
# Session 14 on one GPU (results: benchmarks/results/<card>_session14/).
#   p: where a launch's time goes (launch_parts: attitude ahead, fused kernel, host loop; prefix, trunk)
#   a: A-B-A-B on one machine: whole captures of 2,500 with this tree, with session 13's tree
#      (.devs13: git archive of 1e90e7f), with this tree without early contact
#      (WARPNET_EARLY_CONTACT=0); then this tree's launch parts, 2,500-run study and parity
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu14}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
export PYTHONPATH=/tmp/site:$PWD
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
# rollout NAME [TREE]: whole captures of 2,500 worlds (default options) with the tree's code
rollout() { echo "$1"; (cd "${2:-.}" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=2500 timeout 200 $B -k rollout_reference \
  --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|knot_steps_per\|success") ; }
PART=${1:-p}
case "$PART" in
  a) rollout new; rollout s13 .devs13; WARPNET_EARLY_CONTACT=0 rollout noearly; rollout new_b; rollout s13_b .devs13
     WARPNET_EARLY_CONTACT=0 rollout noearly_b
     timeout 300 $B -k launch_parts --repeats 5 --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts
     timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_fixed_M500
     timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged" ;;
  p) timeout 300 $B -k launch_parts --repeats 5 --out "$OUT/launch_parts.json" 2>&1 | q | tail -8 ;;
esac
