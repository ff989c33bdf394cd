#!/usr/bin/env bash
# Retrain the shipped baseline checkpoints (docs/baselines.md) on the same data and with
# the same budget as checkpoints/predictor/: 7,500 steps of 64 samples, the length of the main
# predictor's chain (3,500 + 2,000 + 2,000 steps, scripts/train_predictor.sh). Run from the
# repository root with the venv active. Torch runs 1 thread (configs set num_threads 1);
# JOBS=N trains N of them at a time (default 1; 2 on a 2-core machine); STEPS=N overrides the
# budget of all of them (recorded in each manifest). An interrupted run continues where it
# stopped when the script is started again with RESUME=1.
set -euo pipefail
export OMP_NUM_THREADS=1
# DATA: one or more collection folders (space-separated), the main predictor's data
# (scripts/train_predictor.sh's route-setting folders)
read -r -a DATA <<< "${DATA:-data/route_train data/route_dagger1}"
JOBS="${JOBS:-1}"
extra=()
if [[ -n "${STEPS:-}" ]]; then extra=(--steps "$STEPS"); fi
running=0
# every registered baseline (one folder of src/wavego/baselines each), trained from configs/<name>.json
read -r -a METHODS <<< "$(python -c 'from wavego.baselines import baseline_names; print(*baseline_names())')"
for m in "${METHODS[@]}"; do
  if (( running >= JOBS )); then wait -n; running=$((running - 1)); fi
  wavego train --method "$m" --config "configs/$m.json" --data "${DATA[@]}" \
    --out "checkpoints/$m/" --no-progress ${RESUME:+--resume} "${extra[@]}" &
  running=$((running + 1))
done
wait
