#!/usr/bin/env bash
# GenDexGrasp's CMap-CVAE on the committed training set (issue 36, point 2), continued from its
# committed state (scripts/train_pinned.sh says how). Rerun to continue; when the epochs are done,
# ship the result:
#   cp training-state/gendexgrasp/cvae/best.pt baselines/gendexgrasp/checkpoints/gendexgrasp_cpu.pt
set -euo pipefail
cd "$(dirname "$0")/.."
exec scripts/train_pinned.sh gendexgrasp training-state/gendexgrasp/cvae barrett,allegro,shadow \
  --out runs/gendexgrasp-cvae --budget cpu --val-objects 8 --cache-dir runs/gendexgrasp-cvae/cmap_cache
