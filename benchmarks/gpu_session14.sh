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
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu14}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
export PYTHONPATH=/tmp/site:$PWD
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
# rollout NAME [TREE]: whole captures of 2,500 worlds (default options) with the tree's code
rollout() { echo "$1"; (cd "${2:-.}" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=2500 timeout 200 $B -k rollout_reference \
  --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|knot_steps_per\|success\|score_s") ; }
# phases NAME [SED]: rollout_phases at 2,500 worlds, in a scratch copy of the tree edited by SED
phases() { rm -rf /tmp/exp && mkdir /tmp/exp && cp -r benchmarks kernels warpnet uq pyproject.toml /tmp/exp/
  [ -n "${2:-}" ] && sed -i "$2" /tmp/exp/kernels/fused.py && grep -c "m.n_nodes < 0" /tmp/exp/kernels/fused.py
  echo "phases $1"; (cd /tmp/exp && PYTHONPATH=/tmp/site:/tmp/exp timeout 200 $B -k rollout_phases \
    --out "$OUT/phases_$1.json" 2>&1 | q | grep "wall_s") ; }
PART=${1:-p}
case "$PART" in
  a) rollout new; rollout s13 .devs13; WARPNET_EARLY_CONTACT=0 rollout noearly; rollout new_b; rollout s13_b .devs13
     WARPNET_EARLY_CONTACT=0 rollout noearly_b
     timeout 300 $B -k launch_parts --repeats 5 --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts
     timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_fixed_M500
     timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged" ;;
  b) rollout new; rollout s13 .devs13
     timeout 300 $B -k launch_parts --repeats 5 --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts
     phases full; phases nocontact 's/if near_target(m, xj, center):/if near_target(m, xj, center) and m.n_nodes < 0:/'
     phases noseg 's/if lane < N_ANCHORS and phase == PHASE_CLOSING:/if lane < N_ANCHORS and phase == PHASE_CLOSING and m.n_nodes < 0:/'
     rollout new_b
     (cd "$OUT" && tar czf ../gpu14b.tgz . ) ;;
  c) rollout pool; WARPNET_HULL_WORKERS=0 rollout thread; rollout pool_b; WARPNET_HULL_WORKERS=0 rollout thread_b
     for i in 1 2; do timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$i.json" 2>&1 | q | grep "_s\["
       rm -rf "$OUT"/saltelli_fixed_M500; done
     (cd "$OUT" && tar czf ../gpu14c.tgz . ) ;;
  d) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     BENCH_SIZES=10000 timeout 120 $B -k steps_reference --out "$OUT/steps.json" 2>&1 | q | grep knot
     timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000
     (cd "$OUT" && tar czf ../gpu14d.tgz . ) ;;
  e) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout new; rollout s13 .devs13; rollout new_b
     for i in 1 2; do timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$i.json" 2>&1 | q | grep "_s\["
       rm -rf "$OUT"/saltelli_fixed_M500; done
     timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
     timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000
     (cd "$OUT" && tar czf ../gpu14e.tgz . ) ;;
  f) timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     rollout new; rollout s13 .devs13; rollout new_b
     for i in 1 2; do timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$i.json" 2>&1 | q | grep "_s\["
       rm -rf "$OUT"/saltelli_fixed_M500; done
     timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000
     (cd "$OUT" && tar czf ../gpu14f.tgz . ) ;;
  g) timeout 200 python3 -m benchmarks.prefix_parts cuda:0 2>&1 | q | tee "$OUT/prefix_parts.txt" ;;
  p) timeout 300 $B -k launch_parts --repeats 5 --out "$OUT/launch_parts.json" 2>&1 | q | tail -8 ;;
esac
