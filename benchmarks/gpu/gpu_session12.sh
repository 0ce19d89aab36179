#!/usr/bin/env bash
# Session 12 on one GPU (results: benchmarks/results/<card>_session12/): the shared free-flight prefix
# (integrator.shared_prefix, warpnet/prefix.py) against every world stepped from t = 0, in the same
# call on the same card. One call per part on a warm machine:
#   a: parity (fused against reference kernels, and the shared prefix against none, bit for bit),
#      whole captures of 2,500 without the prefix, with it, and without it again (A-B-A)
#   d: the 2,500-run study with and without the prefix, the PPO batch and the 20,000-run study
#   ad: the figures of a and d in one call, the most wanted first
. "$(dirname "$0")/gpu_common.sh" 12
# rollout NAME PREFIX(0|1): whole captures of 2,500 worlds
rollout() { echo "$1 shared_prefix=$2"; WARPNET_SHARED_PREFIX=$2 BENCH_SIZES=2500 timeout 200 $B -k rollout_reference \
  --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|knot"; }
PART=${1:-a}
sfixed() { WARPNET_SHARED_PREFIX=$1 timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_p$1.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_fixed_M500; }
if [ "$PART" = ad ]; then  # the most wanted figures first (a call cut short keeps what it wrote)
  rollout noprefix 0; rollout prefix 1; sfixed 1
  timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000
  timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
  timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
  sfixed 0; rollout noprefix_b 0; exit
fi
case "$PART" in
  a) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout noprefix 0; rollout prefix 1; rollout noprefix_b 0 ;;
  d) sfixed 1; sfixed 0
     timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
     timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["
     rm -rf "$OUT"/saltelli_all_M1000 ;;
esac
