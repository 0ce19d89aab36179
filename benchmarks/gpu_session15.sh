#!/usr/bin/env bash
# Session 15 on one GPU (results: benchmarks/results/<card>_session15/).
#   a: (run on an H200; the contact warp was removed after it, NOTES item 45: its kernel is commit
#      670473f) the contact warp (WARPNET_CONTACT_LANES=32) against none (0): parity, whole
#      captures of 2,500 A-B-A-B, one hull thread instead of the workers (WARPNET_HULL_WORKERS=0:
#      prefix_s), the 2,500-run study with and without; launch parts; $OUT/../gpu15a.tgz
#   (parts b, m and c timed commit 4d60ba9's host changes: the phases read one launch behind and the
#   attitude ahead on a second stream; no device could be had again this session, so they were not
#   run, and that code was taken out again: NOTES item 46)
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
PART=${1:-a}
case "$PART" in
  a) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout c32; WARPNET_CONTACT_LANES=0 rollout c0; rollout c32_b; WARPNET_CONTACT_LANES=0 rollout c0_b
     WARPNET_HULL_WORKERS=0 rollout thread
     study c32; WARPNET_CONTACT_LANES=0 study c0; study c32_b
     timeout 200 $B -k launch_parts --repeats 3 --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts
     (cd "$OUT" && tar czf ../gpu15a.tgz . ) ;;
esac
