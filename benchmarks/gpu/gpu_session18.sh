#!/usr/bin/env bash
# Session 18 on one GPU (results: benchmarks/results/<card>_session18/). The baseline .devs18 is
# `git archive 0dab949` (session 17's final code: kernel v9.7) without benchmarks/results, docs, tests,
# rl; .dev18a is the same with kernels/fused.py of variant A (the state tile split, the force tile
# as before). The tree was variant B (v9.9: state and force tiles split into 16-byte and 8-byte rows);
# both kernels are kept in benchmarks/results/h200_session18/kernels/ (copy one into kernels/fused.py
# of the tree, and A into .dev18a, to run part a again).
#   a: parity with the tree, the launch parts and the 2,500-run study of B, A and the baseline in
#      rotation: $OUT/../g18a.tgz
#   b: the 20,000-run study with the baseline, then with the baseline in fast math: $OUT/../g18b.tgz
#      (run after part a on the same machine; variants A and B had lost, so neither was run here)
. "$(dirname "$0")/gpu_common.sh" 18
PART=${1:-a}
case "$PART" in
  a) parity; archive g18a
     for i in 1 2; do parts_in B$i .; parts_in A$i .dev18a; parts_in base$i .devs18; done; archive g18a
     for i in 1 2; do study_in B$i .; study_in A$i .dev18a; study_in base$i .devs18; done; archive g18a ;;
  b) all_in base .devs18; archive g18b
     WARPNET_FAST_MATH=1 all_in base_fast .devs18; archive g18b ;;
esac
