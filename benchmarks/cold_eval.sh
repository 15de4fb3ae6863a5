#!/bin/bash
# One cold `h2r-bench eval` as a whole process, for farm-bench to time: a fresh cache home (the compiled Panda of
# the pose estimator copied in, as benchmarks/bench_eval.py does) and a fresh output folder each run.
#   benchmarks/cold_eval.sh PRED_DIR [SPLIT] [CLIPS]     (default sim-h2r/test, 12)
# The kernel pins against the libraries' own choice (docs/metrics.md, "Reproducibility across machines"):
#   farm-bench -n 3 --timeout 590 --vs "env ATEN_CPU_CAPABILITY=avx512 NPY_DISABLE_CPU_FEATURES=' ' \
#       benchmarks/cold_eval.sh PRED" -- benchmarks/cold_eval.sh PRED
# PRED: e.g. the copy-human predictions bench_eval.py writes (--workdir W: W/n12/predictions).
set -euo pipefail
pred=$1 split=${2:-sim-h2r/test} clips=${3:-12}
here=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/home"
cp -r "${H2R_BENCH_CACHE:-$HOME/.cache/h2r-bench}/models" "$work/home/"
H2R_BENCH_CACHE="$work/home" HF_HUB_OFFLINE=1 "$here/.venv/bin/h2r-bench" eval --pred "$pred" --split "$split" \
    --limit "$clips" --out "$work/out" --no-progress > "$work/log" 2>&1 || { tail -5 "$work/log" >&2; exit 1; }
