#!/usr/bin/env bash
# Rebuild the route-setting predictor (docs/predictor.md, "The retrain chain") from nothing:
# expert data in the route setting (c_t as the runner makes it: route memory, the executor's
# task tracker, the terminal-event head's goal cue), the first model (next-node input,
# target-displacement head, variance hinge), one on-policy (DAgger) round with it, and a
# fine-tune on both folders; then the offline figures of each model on the calib split.
# Seeds are fixed in the configs and the collections; run from the repository root with the
# venv active. Nothing is copied into checkpoints/predictor/ unless SHIP=1 (the shipped
# checkpoint is chosen after a closed-loop check).
#
# Sized for 90 minutes on 2 cores (measured on the shared 2-core machine, 1 worker / 1
# thread: expert collection 0.73 episodes/s incl. recording the routes, training
# 0.31 s/step at batch 64; see docs/predictor.md for the figures and the estimate).
set -euo pipefail
W=${WORKERS:-2}
T=${THREADS:-2}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
wavego collect --split train --episodes 240 --workers "$W" --out data/route_train --no-progress
wavego collect --split calib --episodes 40 --workers "$W" --out data/route_calib --no-progress
wavego train --config configs/predictor_route.json --data data/route_train \
  --out runs/predictor/route_v1 --threads "$T" --no-progress
python -m wavego.predictor.offline --ckpt runs/predictor/route_v1 --data data/route_calib \
  --all --json runs/predictor/route_v1/offline.json
# the learned model drives (fixed-K = 8 chunks, the executor's e-stop), the expert labels
wavego collect --split train --seed 1 --episodes 200 --workers "$W" --out data/route_dagger1 \
  --policy runs/predictor/route_v1 --max-steps 350 --no-progress
wavego train --config configs/predictor_route_dagger.json \
  --data data/route_train data/route_dagger1 --init runs/predictor/route_v1 \
  --out runs/predictor/route_dagger1 --threads "$T" --no-progress
python -m wavego.predictor.offline --ckpt runs/predictor/route_dagger1 \
  --data data/route_calib --all --json runs/predictor/route_dagger1/offline.json
# the shipped stage is chosen in closed loop on the calib split (docs/predictor.md): on the
# chain run at 015ad52 route_dagger1 beat route_v1 there (23 against 20 of the first 30 calib
# episodes; the previously shipped model 21); on an earlier chain route_v1 had won (4 vs 2 of 20)
if [ "${SHIP:-0}" = "1" ]; then
  S=${SHIP_STAGE:-route_dagger1}
  mkdir -p checkpoints/predictor
  cp runs/predictor/"$S"/{config.json,manifest.json,model.safetensors,curves.png} \
    checkpoints/predictor/
fi
