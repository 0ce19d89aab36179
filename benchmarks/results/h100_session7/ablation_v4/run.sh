#!/usr/bin/env bash
# Reproduces console.txt: run on a GPU machine in a tree whose kernels/fused.py is
# ../kernels/fused_v4_ablation.py.txt and whose host loop is v4's (one launch per steps_per_launch:
# in warpnet/simulator.py Batch.advance, `for lo in range(0, n_steps, K)` with
# `min(K, n_steps - lo)` steps, instead of launch_spans). WARPNET_ABLATE names the parts removed at
# compile time (wp.static); the physics is wrong by design, only the time counts.
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
for a in none phase links local euler flag att rec phase,links,local,euler,flag,rec phase,local,euler,flag,rec; do
  r=$(WARPNET_FAST_MATH=1 WARPNET_ABLATE=$a BENCH_SIZES=10000 timeout 60 python3 -m benchmarks --device cuda:0 \
      -k steps_reference --repeats 3 --out /tmp/x.json 2>&1 | grep n=10000)
  echo "fm=1 ablate=$a $r"
done
