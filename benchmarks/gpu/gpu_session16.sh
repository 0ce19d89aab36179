#!/usr/bin/env bash
# Session 16 on one GPU (results: benchmarks/results/<card>_session16/). The tree's host loop reads
# the phases one launch behind and runs the attitude ahead on a second stream (NOTES item 47); the
# baseline .devs16 is `git archive 19b4f6d` (session 15's code), carried with the call.
#   a: parity; Nsight Compute on one fused launch of 2,500 worlds, packed net and closing phase
#      (benchmarks/profile_launch.py): $OUT/../gpu16a.tgz
#   b: whole captures of 2,500 A-B-A-B against the baseline; the 2,500-run study twice, and once with
#      the baseline: $OUT/../gpu16b.tgz
#   c: the 20,000-run study, the packed-net stepping rate, the launch parts: $OUT/../gpu16c.tgz
#   (a-c ran the tree of commit 123886a; the study A-B was repeated twice more: gpu16d)
#   e: the tree (v9.7: tile reads without the index wrap; the shared world's samples written by its
#      fused launches) against .devs97 (`git archive 8588031`: v9.7 alone) and .devs16: parity, the
#      warp stall reasons of the packed-net launch, whole captures and the 2,500-run study in
#      rotation, the study with fast math, launch parts, the packed-net rate: $OUT/../gpu16e.tgz
#   f: part e shortened to what the device time left allowed: $OUT/../gpu16f.tgz
#   g: f shortened again: $OUT/../gpu16g.tgz
# The baseline trees (ignored by git; carried with the call): for C, D in (19b4f6d, .devs16),
# (8588031, .devs97): mkdir D && git archive C kernels warpnet uq pyproject.toml benchmarks/__init__.py \
#   benchmarks/__main__.py benchmarks/registry.py benchmarks/cases*.py benchmarks/phases.py \
#   benchmarks/prefix_parts.py benchmarks/baselines | tar -x -C D
. "$(dirname "$0")/gpu_common.sh" 16
PART=${1:-a}
NCU=$(command -v ncu || ls /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
prof() {  # prof PHASE: one launch under Nsight Compute (text and raw CSV pages)
  timeout 280 "$NCU" --profile-from-start off --clock-control none -k regex:rollout_fused -c 1 --set full \
    --import-source no python3 -m benchmarks.profile_launch --phase "$1" > "$OUT/ncu_$1.txt" 2>&1
  tail -3 "$OUT/ncu_$1.txt"
  grep -i "Duration\|Issue Slots Busy\|Executed Ipc Active\|Shared.*Wavefronts\|Bank\|Stall\|Warp Cycles Per Issued\|No Eligible\|Registers Per\|Achieved Occupancy" "$OUT/ncu_$1.txt" | head -40
}
stalls() {  # the warp stall reasons of one packed-net launch
  timeout 200 "$NCU" --profile-from-start off --clock-control none -k regex:rollout_fused -c 1 \
    --section WarpStateStats --section SchedulerStats --metrics \
    regex:smsp__average_warps_issue_stalled_.*_per_issue_active.ratio \
    python3 -m benchmarks.profile_launch --phase packed > "$OUT/ncu_stalls_packed.txt" 2>&1
  grep "stalled" "$OUT/ncu_stalls_packed.txt" | sort -k3 -g -r | head -12 ; }
study_in() {  # study_in NAME TREE: the 2,500-run study with the tree's code
  (cd "$2" && PYTHONPATH=/tmp/site:$PWD timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$1.json" 2>&1 \
    | q | grep "_s\["; rm -rf "$OUT"/saltelli_fixed_M500) ; }
case "$PART" in
  a) parity
     echo "ncu: $NCU"; prof packed; prof closing
     archive gpu16a ;;
  b) rollout new; rollout base .devs16; rollout new_b; rollout base_b .devs16
     study_in new_1 .; study_in base .devs16; study_in new_2 .
     archive gpu16b ;;
  c) study_all new
     BENCH_SIZES=10000 timeout 120 $B -k steps_reference --out "$OUT/steps.json" 2>&1 | q | grep knot
     launch_parts 3
     archive gpu16c ;;
  e) parity; archive gpu16e
     for i in 1 2; do rollout head$i; rollout v97_$i .devs97; rollout base$i .devs16; done; archive gpu16e
     for i in 1 2; do study_in head$i .; study_in v97_$i .devs97; study_in base$i .devs16; done
     WARPNET_FAST_MATH=1 study_in fast .; archive gpu16e
     stalls; archive gpu16e
     launch_parts 3
     BENCH_SIZES=10000 timeout 120 $B -k steps_reference --out "$OUT/steps.json" 2>&1 | q | grep knot
     archive gpu16e ;;
  f) parity; archive gpu16f  # part e shortened (the device budget left)
     rollout head1; rollout v97_1 .devs97; rollout base1 .devs16; rollout head2; archive gpu16f
     study_in head1 .; study_in base1 .devs16; study_in v97_1 .devs97; study_in head2 .; archive gpu16f
     stalls; archive gpu16f ;;
  g) parity; archive gpu16g  # part f shortened again
     rollout head1; rollout base1 .devs16; rollout v97_1 .devs97; archive gpu16g
     study_in head1 .; study_in base1 .devs16; archive gpu16g ;;
esac
