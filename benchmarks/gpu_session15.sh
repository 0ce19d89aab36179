#!/usr/bin/env bash
# Session 15 on one GPU (results: benchmarks/results/<card>_session15/).
#   a: (run on an H200; the contact warp was removed after it, NOTES item 45: the kernel of that run
#      is not in the tree) the contact warp (WARPNET_CONTACT_LANES=32) against none (0): parity, whole
#      captures of 2,500 A-B-A-B, one hull thread instead of the workers (WARPNET_HULL_WORKERS=0:
#      prefix_s), the 2,500-run study with and without; launch parts; $OUT/../gpu15a.tgz
#   b: the phases read one launch behind and the attitude ahead on a second stream (this tree) against
#      session 14's tree (.devs14: git archive of 12189cd): parity, A-B-A-B on whole captures of
#      2,500; with fast math; the 2,500-run study twice, and twice with fast math; $OUT/../gpu15b.tgz
#   c: the 20,000-run study, and with fast math; the PPO batch; packed-net stepping at 10,000 worlds;
#      $OUT/../gpu15c.tgz
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu15}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
export PYTHONPATH=/tmp/site:$PWD
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
# rollout NAME [TREE]: whole captures of 2,500 worlds (default options) with the tree's code
rollout() { echo "$1"; (cd "${2:-.}" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=2500 timeout 200 $B -k rollout_reference \
  --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|success\|score_s")
  python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['results'][0]['config']; print('prefix_s', r['prefix_s'])" \
    "$OUT/$1_rollout.json" ; }
study() { timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$1.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_fixed_M500 ; }
study_all() { timeout 200 $B -k saltelli_all --out "$OUT/saltelli_all_$1.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_all_M1000 ; }
PART=${1:-a}
case "$PART" in
  a) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout c32; WARPNET_CONTACT_LANES=0 rollout c0; rollout c32_b; WARPNET_CONTACT_LANES=0 rollout c0_b
     WARPNET_HULL_WORKERS=0 rollout thread
     study c32; WARPNET_CONTACT_LANES=0 study c0; study c32_b
     timeout 200 $B -k launch_parts --repeats 3 --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts
     (cd "$OUT" && tar czf ../gpu15a.tgz . ) ;;
  b) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout new; rollout s14 .devs14; rollout new_b; rollout s14_b .devs14
     WARPNET_FAST_MATH=1 rollout fast
     study 1; study 2; WARPNET_FAST_MATH=1 study fast_1; WARPNET_FAST_MATH=1 study fast_2
     (cd "$OUT" && tar czf ../gpu15b.tgz . ) ;;
  c) study_all ieee; WARPNET_FAST_MATH=1 study_all fast
     timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
     BENCH_SIZES=10000 timeout 120 $B -k steps_reference --out "$OUT/steps.json" 2>&1 | q | grep knot
     (cd "$OUT" && tar czf ../gpu15c.tgz . ) ;;
esac
