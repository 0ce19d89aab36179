#!/usr/bin/env bash
# Session 15 on one GPU (results: benchmarks/results/<card>_session15/).
#   a: (run on an H200; the contact warp was removed after it, NOTES item 45: its kernel is commit
#      670473f) the contact warp (WARPNET_CONTACT_LANES=32) against none (0): parity, whole
#      captures of 2,500 A-B-A-B, one hull thread instead of the workers (WARPNET_HULL_WORKERS=0:
#      prefix_s), the 2,500-run study with and without; launch parts; $OUT/../gpu15a.tgz
#   (parts b, m and c timed commit 4d60ba9's host changes: the phases read one launch behind and the
#   attitude ahead on a second stream; no device could be had again this session, so they were not
#   run, and that code was taken out again: NOTES item 46)
. "$(dirname "$0")/gpu_common.sh" 15
PART=${1:-a}
case "$PART" in
  a) parity
     rollout c32; WARPNET_CONTACT_LANES=0 rollout c0; rollout c32_b; WARPNET_CONTACT_LANES=0 rollout c0_b
     WARPNET_HULL_WORKERS=0 rollout thread
     study c32; WARPNET_CONTACT_LANES=0 study c0; study c32_b
     launch_parts 3
     archive gpu15a ;;
esac
