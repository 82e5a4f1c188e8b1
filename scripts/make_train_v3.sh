#!/usr/bin/env bash
# Training set v3 (issue 18): resumable; rerun the same script to continue where it stopped.
#   1. 100 grasps per (base hand, object) on all of cmap-train and the first 54 of gso-train (100 objects);
#   2. 30 per pair on the other 196 gso-train objects;
#   3. LEAP, 30 per object on all 296.
# Each stage skips the pairs already written (one Parquet file per pair, written when the pair ends),
# so a killed run loses only the pairs in flight. Needs GGN_GSO_DIR and GGN_CMAP_DIR.
set -euo pipefail
OUT="${1:-data/train-v3}"
WORKERS="${WORKERS:-2}"
ggn-bench data synth --hands barrett,allegro,shadow --objects cmap-train,gso-train:54 --per-object 100 \
  --workers "$WORKERS" --out "$OUT"
ggn-bench data synth --hands barrett,allegro,shadow --objects gso-train --per-object 30 --workers "$WORKERS" --out "$OUT"
ggn-bench data synth --hands leap --objects cmap-train,gso-train --per-object 30 --workers "$WORKERS" --out "$OUT"
ggn-bench data stats "$OUT"
