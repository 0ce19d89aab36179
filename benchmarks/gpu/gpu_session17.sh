#!/usr/bin/env bash
# Session 17 on one GPU (results: benchmarks/results/<card>_session17/). The baseline .devs17 is
# `git archive 3c2a08f` (session 16's final code: v9.7 and the kernel-written samples), carried with
# the call; make it as gpu_session16.sh's header says, with benchmarks/profile_launch.py added.
#   (parts g, b, c of this session's first machine ran gpu_session16.sh g and the calls now in
#   parts b, c below, on commit 3c2a08f)
#   b: the 2,500-run study A-B-A-B against session 15's tree and v9.7 alone, the 20,000-run study,
#      the packed-net rate: $OUT/../g17b.tgz
#   c: the closing launch's warp stall reasons, the study with fast math, the PPO batch, the launch
#      parts: $OUT/../g17c.tgz
#   v: the tree (v9.8: 32-byte tile rows) against .devs17: parity, whole captures and the 2,500-run
#      study in rotation, the packed-net rate of both, the 20,000-run study: $OUT/../g17v.tgz
. "$(dirname "$0")/gpu_common.sh" 17
PART=${1:-v}
study_in() {  # study_in NAME TREE: the 2,500-run study with the tree's code
  (cd "$2" && PYTHONPATH=/tmp/site:$PWD timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$1.json" 2>&1 \
    | q | grep "_s\["; rm -rf "$OUT"/saltelli_fixed_M500) ; }
steps_in() {  # steps_in NAME TREE: the packed-net rate with the tree's code
  (cd "$2" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=10000 timeout 120 $B -k steps_reference \
    --out "$OUT/steps_$1.json" 2>&1 | q | grep knot) ; }
case "$PART" in
  v) parity; archive g17v
     rollout head1; rollout base1 .devs17; rollout head2; rollout base2 .devs17; archive g17v
     study_in head1 .; study_in base1 .devs17; study_in head2 .; study_in base2 .devs17; archive g17v
     steps_in head .; steps_in base .devs17; archive g17v
     study_all head; archive g17v ;;
esac
