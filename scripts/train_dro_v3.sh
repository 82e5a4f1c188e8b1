#!/usr/bin/env bash
# DRO-Grasp retrained on the committed training set (issue 36, point 3): the CPU budget with
# upstream's stage-1 contrastive pretraining, continued from its committed state
# (scripts/train_pinned.sh says how). Rerun to continue; when the held-out loss stops falling:
#   ggn-bench train finish training-state/dro_grasp/v3-cpu
set -euo pipefail
cd "$(dirname "$0")/.."
exec scripts/train_pinned.sh dro_grasp training-state/dro_grasp/v3-cpu barrett,allegro,shadow \
  --out runs/dro-v3 --budget cpu --val-objects 8 --steps "${STEPS:-6000}" --pretrain-steps "${PRETRAIN:-1000}" \
  --checkpoint-every 250 --log-every 25
