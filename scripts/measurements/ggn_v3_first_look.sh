#!/usr/bin/env bash
# Issue 20, first look at a v3 checkpoint against the shipped v2 one, at 10 grasps per pair:
#   1. fitting: 10 cmap-train objects the v3 run trained on (none of its 8 held-out objects);
#   2. bench40 on the three base hands, with heuristic beside them.
# Usage: scripts/measurements/ggn_v3_first_look.sh CHECKPOINT [RUNS] [REPORTS]   (needs GGN_GSO_DIR and GGN_CMAP_DIR)
# The runs go to RUNS (not committed), the Markdown reports to REPORTS.
set -euo pipefail
CKPT="$1"; OUT="${2:-runs/v3-first-look}"; REPORTS="${3:-results/graspgraphnet-report/v3-first-look}"
mkdir -p "$REPORTS"
FIT="cmap/contactdb+alarm_clock,cmap/contactdb+flashlight,cmap/contactdb+mouse,cmap/contactdb+elephant,\
cmap/contactdb+hammer,cmap/contactdb+torus_large,cmap/ycb+lemon,cmap/ycb+mustard_bottle,cmap/ycb+power_drill,\
cmap/ycb+strawberry"
for set in fit bench40; do
  objects=$([[ $set == fit ]] && echo "$FIT" || echo bench40)
  ggn-bench run --method graspgraphnet --hand barrett,allegro,shadow --objects "$objects" --grasps 10 --workers 2 --out "$OUT/$set"
  ggn-bench run --method graspgraphnet --opt checkpoint="$CKPT" --hand barrett,allegro,shadow --objects "$objects" --grasps 10 \
    --workers 2 --out "$OUT/$set"
  if [[ $set == bench40 ]]; then
    ggn-bench run --method heuristic --hand barrett,allegro,shadow --objects bench40 --grasps 10 --workers 2 --out "$OUT/$set"
  fi
  ggn-bench report "$OUT/$set" --format md > "$REPORTS/$set.md"
done
