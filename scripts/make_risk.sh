#!/usr/bin/env bash
# Rebuild the shipped conditional-risk artifact checkpoints/risk/ (docs/risk.md) for the
# current predictor checkpoint: on-policy risk-label collections of train, calib and the three
# test suites, then `wavego calibrate` with its closed-loop δ / θ sweeps on calib episodes.
# Run from the repository root with the venv active. WORKERS=2 (default) uses both cores;
# about 23 minutes on 2 idle cores (SWEEP=200, THETA_SWEEP=40; on 2026-12-21 the collections
# took 5.5 min, `wavego calibrate` and its sweeps 17.4). Collections live under
# data/risk/<predictor hash>-cues<cue-list hash>/, so
# re-running after a crash resumes them, and a retrained predictor (or a changed cue list) gets
# fresh folders.
set -euo pipefail
export OMP_NUM_THREADS=1
W=${WORKERS:-2}
# calib episodes per value of the closed-loop δ sweep (10 and 40 left δ to noise) and of the
# θ sweeps of the two single-cue ablations
SWEEP=${SWEEP:-200}
THETA_SWEEP=${THETA_SWEEP:-40}
CKPT=${CHECKPOINT:-checkpoints/predictor}
OUT=${OUT:-checkpoints/risk}
ID=$(sha256sum "$CKPT/manifest.json" | cut -c1-12)
# the cue list is part of a collection: another list gets its own folders
CUES=$(python -c 'import hashlib; from wavego.risk.cues import SCALAR_CUES as C, STEP_CUES as S
print(hashlib.sha256(repr((S, C)).encode()).hexdigest()[:8])')
D=data/risk/$ID-cues$CUES
wavego risk collect --split train --episodes 100 --workers "$W" --checkpoint "$CKPT" --out "$D/train" --no-progress
wavego risk collect --split calib --episodes 100 --workers "$W" --checkpoint "$CKPT" --out "$D/calib" --no-progress
for s in id scene_ood dynamic_ood; do
  wavego risk collect --split "$s" --episodes 48 --workers "$W" --checkpoint "$CKPT" --out "$D/$s" --no-progress
done
wavego calibrate --train "$D/train" --calib "$D/calib" \
  --test "$D/id" --test "$D/scene_ood" --test "$D/dynamic_ood" \
  --sweep-episodes "$SWEEP" --theta-sweep-episodes "$THETA_SWEEP" --workers "$W" --out "$OUT" --no-progress
