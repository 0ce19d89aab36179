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
#   (part v ran commit c344ee5: v9.8 and the trunk groups; then, v9.8 reverted in the tree, the
#   calls now in parts w and x: $OUT/../g17w.tgz, g17x.tgz)
#   w: the 20,000-run and 2,500-run studies with the tree (v9.7, trunk groups)
#   x: the 20,000-run study with .devs17, then with the tree
#   v: the tree (v9.8: 32-byte tile rows; a trunk per set of shared controls, stepped together)
#      against .devs17: parity (with the new trunk-groups case), the launch parts, the 2,500-run study
#      in rotation, the 20,000-run study (its A and AB_i rows share controls) with both trees, the
#      packed-net rate of both: $OUT/../g17v.tgz
. "$(dirname "$0")/gpu_common.sh" 17
PART=${1:-v}
case "$PART" in
  v) parity; archive g17v
     parts_in head1 .; parts_in base1 .devs17; parts_in head2 .; parts_in base2 .devs17; archive g17v
     study_in head1 .; study_in base1 .devs17; study_in head2 .; study_in base2 .devs17; archive g17v
     study_all head; archive g17v
     (cd .devs17 && PYTHONPATH=/tmp/site:$PWD timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all_base.json" 2>&1 \
       | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000); archive g17v
     steps_in head .; steps_in base .devs17; archive g17v ;;
  w) study_all groups; archive g17w; study groups; archive g17w ;;
  x) (cd .devs17 && PYTHONPATH=/tmp/site:$PWD timeout 60 $B -k saltelli_all --out "$OUT/saltelli_all_base2.json" 2>&1 \
       | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000); archive g17x
     timeout 55 $B -k saltelli_all --out "$OUT/saltelli_all_groups2.json" 2>&1 | q | grep "_s\["
     rm -rf "$OUT"/saltelli_all_M1000; archive g17x ;;
esac
