#!/usr/bin/env bash
# TRO-Grasp retrained on the committed training set (issue 36, point 3): the CPU budget, its
# VQ-VAE pretrained first with idle codes restarted (the shipped checkpoint's codebook collapsed
# to about 7 of 1,024 codes; docs/baselines.md), continued from its committed state
# (scripts/train_pinned.sh says how). Rerun to continue; when the held-out loss stops falling:
#   ggn-bench train finish training-state/tro_grasp/v3-cpu
set -euo pipefail
cd "$(dirname "$0")/.."
exec scripts/train_pinned.sh tro_grasp training-state/tro_grasp/v3-cpu barrett,allegro,shadow \
  --out runs/tro-v3 --budget cpu --val-objects 8 --steps "${STEPS:-20000}" --vqvae-steps "${VQVAE_STEPS:-2000}" \
  --vq-restart-after "${VQ_RESTART:-50}" --checkpoint-every 250 --log-every 25
