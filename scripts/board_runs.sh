#!/usr/bin/env bash
# Regenerate every committed leaderboard submission from `h2r-bench run`, verify each one against its
# prediction videos (the board's record leaderboard/verified/<name>.json: tier "verified"; exec SR executed
# again in the simulator), register the split manifests with their reference features, and rebuild the
# board.  Usage:  scripts/board_runs.sh            (or: make board)
#                             scripts/board_runs.sh REGEX      (only the entries whose name matches, e.g. 'mitty|sim-h2r__test')
#
# Each board entry is one line of RUNS below: "<model> <split> <mode> [--model-arg k=v ...] [--no-rerun]".
# verify reruns the model to prove its mode unless the line says --no-rerun (the 50-clip entries of a model whose
# tiny entries were rerun: the same code, and a second full run would double the board's hours on 2 cores).
# Add yours there (the lead merges them); the submission lands in
# leaderboard/submissions/<model>__<task>__<split>__<mode>.json.
# Work happens under $BOARD_RUNS (default runs/board), a scratch folder this script owns and replaces.
set -euo pipefail
cd "$(dirname "$0")/.."
H2R=${H2R:-.venv/bin/h2r-bench}
OUT=${BOARD_RUNS:-runs/board}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}

RUNS=(
  "ground-truth sim-h2r/tiny h2r --execute"
  "copy-human sim-h2r/tiny h2r --execute"
  "first-frame sim-h2r/tiny hi2r --execute"
  "masquerade sim-h2r/tiny h2r --execute"
  "masquerade sim-h2r/tiny hi2r"
  "masquerade-gt-pose sim-h2r/tiny h2r --execute"
  "masquerade-gt-pose sim-h2r/tiny hi2r"
  "mitty sim-h2r/tiny h2r --execute"
  "mitty sim-h2r/tiny hi2r --execute"
  "masquerade sim-epic/tiny h2r --execute"
  "masquerade sim-epic/tiny hi2r"
  "masquerade-gt-pose sim-epic/tiny h2r --execute"
  "masquerade-gt-pose sim-epic/tiny hi2r"
  "ground-truth sim-epic/tiny h2r --execute"
  "copy-human sim-epic/tiny h2r --execute"
  "first-frame sim-epic/tiny hi2r --execute"
  "ground-truth sim-h2r/test h2r --execute"
  "copy-human sim-h2r/test h2r --execute"
  "first-frame sim-h2r/test hi2r --execute"
  "masquerade sim-h2r/test h2r --execute --no-rerun"
  "masquerade-gt-pose sim-h2r/test h2r --execute --no-rerun"
  "mitty sim-h2r/test h2r --execute --no-rerun"
  "mitty sim-h2r/test hi2r --execute --no-rerun"
)

ONLY=${1:-}
if [[ -n "$ONLY" ]]; then
  selected=()
  for line in "${RUNS[@]}"; do
    read -r model split mode extra <<<"$line"
    name="${model}__${split/\//__}__${mode}"
    [[ "$name" =~ $ONLY ]] && selected+=("$line")
  done
  (( ${#selected[@]} )) || { echo "no entry of RUNS matches '$ONLY'" >&2; exit 2; }
  RUNS=("${selected[@]}")
else
  rm -rf "$OUT" leaderboard/verified   # every record is written again below; none may outlive its entry
fi
mkdir -p "$OUT"
splits=()
for line in "${RUNS[@]}"; do
  read -r model split mode extra <<<"$line"
  name="${model}__${split/\//__}__${mode}"
  echo "== $name"
  rm -rf "${OUT:?}/$name"
  # shellcheck disable=SC2086
  "$H2R" run --model "$model" --split "$split" --mode "$mode" --out "$OUT/$name" --no-progress ${extra//--no-rerun/} \
    >"$OUT/$name.log"
  [[ " ${splits[*]} " == *" $split "* ]] || splits+=("$split")
done
for split in "${splits[@]}"; do
  "$H2R" leaderboard add-manifest --split "$split"          # clip ids + reference I3D features
done
for line in "${RUNS[@]}"; do
  read -r model split mode extra <<<"$line"
  name="${model}__${split/\//__}__${mode}"
  rm -f "leaderboard/verified/$name.json"
  # recomputes every number from the videos, reruns the model in its mode, executes exec SR again; writes the
  # submission and the board's record of it (leaderboard/verified/$name.json)
  rerun=--rerun; [[ " ${extra:-} " == *" --no-rerun "* ]] && rerun=
  # shellcheck disable=SC2086
  "$H2R" leaderboard verify $rerun --execute --pred "$OUT/$name/predictions" "$OUT/$name/submission.json" \
    --out "leaderboard/submissions/$name.json"
done
"$H2R" leaderboard build
