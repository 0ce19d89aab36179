#!/usr/bin/env bash
# Session 13 on one GPU (results: benchmarks/results/<card>_session13/): the shared trunk past
# thrust-on (integrator.shared_trunk, warpnet/prefix.py) in Fixed-Control runs, against the prefix
# alone and against every world stepped from t = 0, in the same call on the same card.
#   a: the most wanted first: whole captures of 2,500 (trunk, prefix only, none), the 2,500-run
#      study (trunk), parity (fused against reference kernels; trunk against none, bit for bit),
#      the 20,000-run study, the PPO batch, the 2,500-run study without the shared trajectory
#   x: two blocks per SM (launch bounds (608, 2): 48 registers) against one, packed-net stepping
#      at 10,000 worlds, in a scratch copy of the tree
#   b: after the plot workers (uq/plotjobs.py): the 2,500-run study twice, fast math (captures and
#      study), 10,000 captures, the 20,000-run study without and with the shared prefix, scaling;
#      everything in one archive, $OUT/../gpu13b.tgz (a call returns a limited number of files)
#   c: A-B-A-B on one machine: the 2,500-run study with plot workers against plots drawn inline
#      (uq.plotjobs.MIN_CORES), whole captures of 2,500 with the scoring thread's short switch
#      interval against Python's default 5 ms (warpnet.simulator.SWITCH_INTERVAL of commit 9efc3bd;
#      inconclusive, removed after: NOTES item 35)
. "$(dirname "$0")/gpu_common.sh" 13
# rollout NAME PREFIX(0|1) TRUNK(0|1): whole captures of 2,500 worlds
rollout() { echo "$1 shared_prefix=$2 shared_trunk=$3"; WARPNET_SHARED_PREFIX=$2 WARPNET_SHARED_TRUNK=$3 BENCH_SIZES=2500 \
  timeout 200 $B -k rollout_reference --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|knot\|success"; }
sfixed() { WARPNET_SHARED_PREFIX=$1 timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_p$1${2:-}.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_fixed_M500; }
sall() { echo "saltelli_all shared_prefix=$1"; WARPNET_SHARED_PREFIX=$1 timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all_p$1.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_all_M1000; }
PART=${1:-a}
case "$PART" in
  a) rollout trunk 1 1; rollout prefix 1 0; rollout none 0 0; sfixed 1
     timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged"
     timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000
     timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged"
     sfixed 0; rollout trunk_b 1 1 ;;
  x) S="BENCH_SIZES=10000"
     env $S timeout 120 $B -k steps_reference --out "$OUT/steps_1block.json" 2>&1 | q | grep knot
     rm -rf /tmp/exp && mkdir /tmp/exp && cp -r benchmarks kernels warpnet uq pyproject.toml /tmp/exp/
     sed -i 's/launch_bounds=(threads, 1)/launch_bounds=(threads, 2)/' /tmp/exp/kernels/fused.py
     grep -c "launch_bounds=(threads, 2)" /tmp/exp/kernels/fused.py
     (cd /tmp/exp && PYTHONPATH=/tmp/site:/tmp/exp env $S timeout 200 $B -k steps_reference \
        --out "$OUT/steps_2blocks.json" 2>&1 | q | grep knot)
     env $S timeout 120 $B -k steps_reference --out "$OUT/steps_1block_b.json" 2>&1 | q | grep knot ;;
  b) sfixed 1 _a; sfixed 1 _b
     export WARPNET_FAST_MATH=1; rollout fast 1 1; sfixed 1 _fast; unset WARPNET_FAST_MATH
     echo "10,000 captures"; BENCH_SIZES=10000 timeout 200 $B -k rollout_reference --repeats 1 \
       --out "$OUT/trunk_rollout_10k.json" 2>&1 | q | grep "wall\|diverged\|knot"
     sall 0; sall 1
     timeout 300 $B -k scaling --repeats 3 --out "$OUT/scaling.json" 2>&1 | q | tail -3
     (cd "$OUT" && tar czf ../gpu13b.tgz . ) ;;
  c) py() { python3 -c "import sys, runpy, uq.plotjobs as j, warpnet.simulator as s; $1; sys.argv = ['benchmarks', '--device', 'cuda:0'] + sys.argv[1:]; runpy.run_module('benchmarks', run_name='__main__')" "${@:2}" 2>&1 | q; }
     for i in 1 2; do
       echo "study, plot workers"; py "j.MIN_CORES = 6" -k saltelli_fixed --out "$OUT/sf_workers$i.json" | grep "_s\["
       echo "study, inline plots"; py "j.MIN_CORES = 10**6" -k saltelli_fixed --out "$OUT/sf_inline$i.json" | grep "_s\["
       rm -rf "$OUT"/saltelli_fixed_M500
       echo "captures, switch 2e-4 s"; BENCH_SIZES=2500 py "s.SWITCH_INTERVAL = 2e-4" -k rollout_reference --repeats 1 \
         --out "$OUT/switch_short$i.json" | grep "wall\|score"
       echo "captures, switch 5e-3 s"; BENCH_SIZES=2500 py "s.SWITCH_INTERVAL = 5e-3" -k rollout_reference --repeats 1 \
         --out "$OUT/switch_default$i.json" | grep "wall\|score"
     done
     (cd "$OUT" && tar czf ../gpu13c.tgz . ) ;;
esac
