#!/usr/bin/env bash
# Fifth GPU session: fused kernel v3 (attitude ahead, 1-4 nodes per thread) against the reference
# kernels in the same session; parity; then the end-to-end figures with the fastest variant.
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu5}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
B="python3 -m benchmarks --device cuda:0"
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
WARPNET_KERNEL=reference timeout 60 $B -k steps_reference --repeats 3 --out "$OUT/steps_reference.json" 2>&1 | q | tail -4
for P in 1 2 3 4; do
  WARPNET_KERNEL=fused WARPNET_FUSED_NPT=$P timeout 90 $B -k steps_reference --repeats 3 --out "$OUT/steps_fused_npt$P.json" 2>&1 | q | tail -4
done
BEST=$(python3 - <<'PY'
import json, os, glob
best, rate = "2", 0.0
for f in glob.glob(os.environ["OUT"] + "/steps_fused_npt*.json"):
    for r in json.load(open(f))["results"]:
        if r["metric"] == "knot_steps_per_s[n=10000]" and r["value"] > rate:
            best, rate = f.split("npt")[-1].split(".")[0], r["value"]
print(best)
PY
)
echo "fastest nodes per thread: $BEST" | tee "$OUT/best_npt.txt"
export WARPNET_KERNEL=fused WARPNET_FUSED_NPT=$BEST
timeout 90 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep -v "mu_max\|success" | tail -8
BENCH_SIZES=2500,10000 timeout 120 $B -k rollout_reference --repeats 1 --out "$OUT/rollout_fused.json" 2>&1 | q | grep "wall\|knot\|diverged" | tail -6
timeout 60 $B -k saltelli_fixed --out "$OUT/saltelli_fixed.json" 2>&1 | q | tail -5
timeout 150 $B -k saltelli_all --out "$OUT/saltelli_all.json" 2>&1 | q | grep -v "S_saltelli" | tail -4
timeout 60 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | tail -4
