#!/usr/bin/env bash
# A small training shard that one session can make (about 35 min on 2 cores): 30 grasps per
# (hand, object) for Barrett and Allegro, 20 for Shadow, on cmap-train and the first 34 gso-train
# objects (80). Generated data does not outlive a session's machine, so the baselines' shipped
# checkpoints are trained on what this script remakes. Resumable: rerun to continue.
set -euo pipefail
OUT="${1:-data/train-s30}"
WORKERS="${WORKERS:-2}"
ggn-bench data synth --hands barrett,allegro --objects cmap-train,gso-train:34 --per-object 30 \
  --workers "$WORKERS" --out "$OUT"
ggn-bench data synth --hands shadow --objects cmap-train,gso-train:34 --per-object 20 \
  --workers "$WORKERS" --out "$OUT-shadow"
ggn-bench data stats "$OUT"
ggn-bench data stats "$OUT-shadow"
