#!/usr/bin/env bash
# Rebuild the shipped predictor checkpoints/predictor/ (docs/predictor.md) from nothing:
# expert data, the first model, one on-policy (DAgger) round with it, a fine-tune on both
# folders, then the chunk-level action mixture fine-tuned from that. Seeds are fixed in the
# configs and the collections; run from the repository root with the venv active.
# Measured on the shared 2-core machine: collections ~4 min, trainings 15 + 26 + 25 min.
set -euo pipefail
W=${WORKERS:-2}
wavego collect --split train --episodes 240 --workers "$W" --out data/train --no-progress
wavego collect --split calib --episodes 40 --workers "$W" --out data/calib --no-progress
wavego train --config configs/predictor_default.json --data data/train \
  --out runs/predictor/v1 --no-progress
# the learned model drives (fixed-K = 8 chunks, the executor's e-stop), the expert labels
wavego collect --split train --seed 1 --episodes 200 --workers "$W" --out data/dagger1 \
  --policy runs/predictor/v1 --max-steps 350 --no-progress
wavego train --config configs/predictor_dagger.json --data data/train data/dagger1 \
  --init runs/predictor/v1 --out runs/predictor/dagger1 --no-progress
# the action head becomes a 4-component chunk-level mixture (new head, trunk taken over)
wavego train --config configs/predictor_mix.json --data data/train data/dagger1 \
  --init runs/predictor/dagger1 --out runs/predictor/mix1 --no-progress
mkdir -p checkpoints/predictor
cp runs/predictor/mix1/{config.json,manifest.json,model.safetensors,curves.png} \
  checkpoints/predictor/
