#!/usr/bin/env bash
# Regenerate every committed leaderboard submission from `h2r-bench run`, verify each one against its
# prediction videos (the board's record leaderboard/verified/<name>.json: tier "verified"; exec SR executed
# again in the simulator), register the split manifests with their reference features, and rebuild the
# board.  Usage:  scripts/board_runs.sh            (or: make board)
#                             scripts/board_runs.sh REGEX      (only the entries whose name matches, e.g. 'mitty|sim-h2r__test')
#
# Each board entry is one line of RUNS below: "<model> <split> <mode> [--model-arg k=v ...] [--no-rerun] [--no-reexecute]".
# verify reruns the model to prove its mode unless the line says --no-rerun, and executes the videos again in the
# simulator unless it says --no-reexecute (then the board shows exec SR "self-reported": the run's own --execute).
# The 50-clip entries say --no-rerun: their tiny entries are rerun by the same code, and a second full run would
# double the board's hours on 2 cores; Masquerade's 50-clip entries are executed again (issue 19 asks exec SR
# verified for them), the others say --no-reexecute.
# STAGE=verify scripts/board_runs.sh [REGEX] verifies the runs already under $BOARD_RUNS without making them again.
# verify signs each record with the maintainers' private key, named by $H2R_BOARD_SIGNING_KEY (kept outside the
# repository; its public half is leaderboard/signing-key.pub): the script refuses to start without it.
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
  "ground-truth sim-h2r/test h2r --execute --no-reexecute"
  "copy-human sim-h2r/test h2r --execute --no-reexecute"
  "first-frame sim-h2r/test hi2r --execute --no-reexecute"
  "masquerade sim-h2r/test h2r --execute --no-rerun"
  "masquerade-gt-pose sim-h2r/test h2r --execute --no-rerun"
  "ground-truth sim-epic/seen h2r --execute --no-reexecute"
  "copy-human sim-epic/seen h2r --execute --no-reexecute"
  "masquerade sim-epic/seen h2r --execute --no-rerun"
  "masquerade-gt-pose sim-epic/seen h2r --execute --no-rerun"
  "mitty sim-h2r/test h2r --execute --no-rerun --no-reexecute"
  "mitty sim-h2r/test hi2r --execute --no-rerun --no-reexecute"
)

: "${H2R_BOARD_SIGNING_KEY:?set H2R_BOARD_SIGNING_KEY to the private key of leaderboard/signing-key.pub (PEM): verify signs the records}"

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
elif [[ "${STAGE:-}" != verify ]]; then
  rm -rf "$OUT" leaderboard/verified   # every record is written again below; none may outlive its entry
fi
mkdir -p "$OUT"
splits=()
for line in "${RUNS[@]}"; do
  read -r model split mode extra <<<"$line"
  name="${model}__${split/\//__}__${mode}"
  [[ " ${splits[*]} " == *" $split "* ]] || splits+=("$split")
  [[ "${STAGE:-}" == verify ]] && continue
  echo "== $name"
  rm -rf "${OUT:?}/$name"
  args=${extra//--no-rerun/}
  # shellcheck disable=SC2086
  "$H2R" run --model "$model" --split "$split" --mode "$mode" --out "$OUT/$name" --no-progress ${args//--no-reexecute/} \
    >"$OUT/$name.log"
done
for split in "${splits[@]}"; do
  "$H2R" leaderboard add-manifest --split "$split"          # clip ids + reference I3D features
done
for line in "${RUNS[@]}"; do
  read -r model split mode extra <<<"$line"
  name="${model}__${split/\//__}__${mode}"
  rm -f "leaderboard/verified/$name.json"
  # recomputes every number from the videos, reruns the model in its mode, executes exec SR again (unless the line
  # says otherwise); writes the
  # submission and the board's record of it (leaderboard/verified/$name.json)
  rerun=--rerun; [[ " ${extra:-} " == *" --no-rerun "* ]] && rerun=
  execute=--execute; [[ " ${extra:-} " == *" --no-reexecute "* ]] && execute=--no-execute
  echo "== verify $name"
  # shellcheck disable=SC2086
  "$H2R" leaderboard verify $rerun $execute --pred "$OUT/$name/predictions" "$OUT/$name/submission.json" \
    --out "leaderboard/submissions/$name.json"
done
"$H2R" leaderboard build
