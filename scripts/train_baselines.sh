#!/usr/bin/env bash
# Retrain the three shipped baseline checkpoints (docs/baselines.md), one after another, on
# the same data and with the same budget (3,500 steps of 64) as checkpoints/predictor/.
# Run from the repository root with the venv active. Torch runs 1 thread (configs set
# num_threads 1); STEPS=N overrides the budget of all three (recorded in each manifest).
set -euo pipefail
export OMP_NUM_THREADS=1
# DATA: one or more collection folders (space-separated), the main predictor's data
read -r -a DATA <<< "${DATA:-data/train data/dagger1}"
extra=()
if [[ -n "${STEPS:-}" ]]; then extra=(--steps "$STEPS"); fi
for m in action_only nwm_cem futurenav; do
  wavego train --method "$m" --config "configs/$m.json" --data "${DATA[@]}" \
    --out "checkpoints/$m/" --no-progress "${extra[@]}"
done
