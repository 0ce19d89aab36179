#!/usr/bin/env bash
# Newton baseline on the GPU machine: knot-steps/s of the same net in Newton 1.8 (benchmarks/cases_newton.py).
# Needs warp-lang 1.19 and newton 1.8.0 importable from /tmp/site. newton is one pure-Python wheel
# (newton-1.8.0-py3-none-any.whl, 8.6 MB, sha256 f17435c1a8bc6451acd5306ce00e296e7c6931eb8b9d9d61e44e876b2cd9caa2;
# installed with --no-deps, it needs nothing beyond warp-lang and numpy), unpacked into /tmp/site beforehand, e.g.
#   python3 -m zipfile -e newton-1.8.0-py3-none-any.whl /tmp/site
# Sizes: 256, 2,500, 10,000, 20,000 worlds (BENCH_SIZES=256,2500 to trim).
set -u
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
OUT=${OUT:-runs/newton_gpu}; mkdir -p "$OUT"
python3 -m benchmarks --device cuda:0 -k newton_steps --repeats 3 --out "$OUT/newton.json"
