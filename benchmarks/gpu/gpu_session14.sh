#!/usr/bin/env bash
# Session 14 on one GPU (results: benchmarks/results/<card>_session14/).
#   p: where a launch's time goes (launch_parts: attitude ahead, fused kernel, host loop; prefix, trunk)
#   a: A-B-A-B on one machine: whole captures of 2,500 with this tree, with session 13's tree
#      (.devs13: git archive of 1e90e7f), with this tree without early contact
#      (WARPNET_EARLY_CONTACT=0); then this tree's launch parts, 2,500-run study and parity
#   b: whole captures (this tree, session 13's), launch parts, and an ablation by phase
#      (rollout_phases from t = 0): the kernel as is, without contact, without closing segments
#      (physics changed: only to see what each costs per step); one archive, $OUT/../gpu14b.tgz
#   c: hull workers (warpnet/hullpool.py) against one hull thread (WARPNET_HULL_WORKERS=0), A-B-A-B
#      on whole captures of 2,500; the 2,500-run study twice; one archive, $OUT/../gpu14c.tgz
#   d: parity, packed-net stepping at 10,000 worlds, the 20,000-run study; $OUT/../gpu14d.tgz
#   e: after the prefix checkpoints (worlds the target reaches before thrust-on leave the shared
#      world at the end of the last stretch before): parity, whole captures of 2,500 (this tree,
#      session 13's, this tree), the 2,500-run study twice, the PPO batch, the 20,000-run study;
#      $OUT/../gpu14e.tgz
#   f: after the prefix's device-resident stretches and the trunk's node-level contact test: parity,
#      whole captures of 2,500 (this tree, session 13's, this tree), the 2,500-run study twice, the
#      20,000-run study; $OUT/../gpu14f.tgz
#   g: the prefix and the trunk timed apart (benchmarks/prefix_parts.py), the trunk with and without
#      its samples kept
. "$(dirname "$0")/gpu_common.sh" 14
# phases NAME [SED]: rollout_phases at 2,500 worlds, in a scratch copy of the tree edited by SED
phases() { rm -rf /tmp/exp && mkdir /tmp/exp && cp -r benchmarks kernels warpnet uq pyproject.toml /tmp/exp/
  [ -n "${2:-}" ] && sed -i "$2" /tmp/exp/kernels/fused.py && grep -c "m.n_nodes < 0" /tmp/exp/kernels/fused.py
  echo "phases $1"; (cd /tmp/exp && PYTHONPATH=/tmp/site:/tmp/exp timeout 200 $B -k rollout_phases \
    --out "$OUT/phases_$1.json" 2>&1 | q | grep "wall_s") ; }
PART=${1:-p}
case "$PART" in
  a) rollout new; rollout s13 .devs13; WARPNET_EARLY_CONTACT=0 rollout noearly; rollout new_b; rollout s13_b .devs13
     WARPNET_EARLY_CONTACT=0 rollout noearly_b
     launch_parts
     study
     parity ;;
  b) rollout new; rollout s13 .devs13
     launch_parts
     phases full; phases nocontact 's/if near_target(m, xj, center):/if near_target(m, xj, center) and m.n_nodes < 0:/'
     phases noseg 's/if lane < N_ANCHORS and phase == PHASE_CLOSING:/if lane < N_ANCHORS and phase == PHASE_CLOSING and m.n_nodes < 0:/'
     rollout new_b
     archive gpu14b ;;
  c) rollout pool; WARPNET_HULL_WORKERS=0 rollout thread; rollout pool_b; WARPNET_HULL_WORKERS=0 rollout thread_b
     study 1; study 2
     archive gpu14c ;;
  d) parity
     BENCH_SIZES=10000 timeout 120 $B -k steps_reference --out "$OUT/steps.json" 2>&1 | q | grep knot
     study_all
     archive gpu14d ;;
  e|f) parity
     rollout new; rollout s13 .devs13; rollout new_b
     study 1; study 2
     [ "$PART" = e ] && ppo
     study_all
     archive "gpu14$PART" ;;
  g) timeout 200 python3 -m benchmarks.prefix_parts cuda:0 2>&1 | q | tee "$OUT/prefix_parts.txt" ;;
  p) launch_parts ;;
esac
