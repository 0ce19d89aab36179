# Sourced by benchmarks/gpu/gpu_sessionNN.sh: `. "$(dirname "$0")/gpu_common.sh" NN`. The set-up every
# GPU session script shares (results in $OUT, default runs/gpuNN; the card in $OUT/card.txt; Warp from
# /tmp/site, unpacked there by .devwarp/p2/unpack.sh) and the benchmark calls they repeat.
set -u
export PYTHONUNBUFFERED=1
OUT=${OUT:-runs/gpu$1}; mkdir -p "$OUT"; export OUT
nvidia-smi -L | tee "$OUT/card.txt"
export PYTHONPATH=/tmp/site:$PWD
q() { grep -v -i "warn" | grep -v "^Module\|^Warp" ; }
B="python3 -m benchmarks --device cuda:0"
# rollout NAME [TREE]: whole captures of 2,500 worlds (default options) with the tree's code, and the
# time its shared prefix and trunk took inside the run
rollout() { echo "$1"; (cd "${2:-.}" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=2500 timeout 200 $B -k rollout_reference \
  --repeats 1 --out "$OUT/$1_rollout.json" 2>&1 | q | grep "wall\|diverged\|knot_steps_per\|success\|score_s")
  python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['results'][0]['config']; print('prefix_s', r['prefix_s'])" \
    "$OUT/$1_rollout.json" ; }
# study [NAME]: the 2,500-run study ($OUT/saltelli_fixed[_NAME].json); study_all [NAME]: the 20,000-run one
study() { timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed${1:+_$1}.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_fixed_M500 ; }
study_all() { timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all${1:+_$1}.json" 2>&1 | q | grep "_s\["
  rm -rf "$OUT"/saltelli_all_M1000 ; }
parity() { timeout 200 $B -k kernel_parity --out "$OUT/parity.json" 2>&1 | q | grep "differing\|diverged" ; }
ppo() { timeout 100 $B -k ppo_batch --out "$OUT/ppo_batch.json" 2>&1 | q | grep "wall\|diverged" ; }
launch_parts() { timeout 300 $B -k launch_parts --repeats "${1:-5}" --out "$OUT/launch_parts.json" 2>&1 | q | grep launch_parts ; }
# study_in NAME TREE, parts_in NAME TREE, steps_in NAME TREE, all_in NAME TREE: the 2,500-run study,
# launch_parts (one fused launch of 2,500 worlds, timed apart), the packed-net rate and the 20,000-run
# study with that tree's code (a baseline tree, e.g. `git archive REV`, in the same call)
study_in() { (cd "$2" && PYTHONPATH=/tmp/site:$PWD timeout 100 $B -k saltelli_fixed --out "$OUT/saltelli_fixed_$1.json" 2>&1 \
  | q | grep "_s\["; rm -rf "$OUT"/saltelli_fixed_M500) ; }
parts_in() { (cd "$2" && PYTHONPATH=/tmp/site:$PWD timeout 120 $B -k launch_parts --repeats 3 \
  --out "$OUT/launch_parts_$1.json" 2>&1 | q | grep "fused_ms\|prefix_s\|trunk_s") ; }
steps_in() { (cd "$2" && PYTHONPATH=/tmp/site:$PWD BENCH_SIZES=10000 timeout 120 $B -k steps_reference \
  --out "$OUT/steps_$1.json" 2>&1 | q | grep knot) ; }
all_in() { (cd "$2" && PYTHONPATH=/tmp/site:$PWD timeout 300 $B -k saltelli_all --out "$OUT/saltelli_all_$1.json" 2>&1 \
  | q | grep "_s\["; rm -rf "$OUT"/saltelli_all_M1000) ; }
# archive NAME: everything in $OUT as $OUT/../NAME.tgz (a call returns a limited number of files)
archive() { (cd "$OUT" && tar czf "../$1.tgz" . ) ; }
