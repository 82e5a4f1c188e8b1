#!/usr/bin/env bash
# The GraspGraphNet evaluation: the shipped model beside `heuristic` on bench40 and proc40 for the
# 3 base hands and the 7 finger-removal variants, the K sweep and the static-world-edge ablation
# on the base hands, then one report (markdown + plots) under results/graspgraphnet-report/.
#
#   GRASPS=100 WORKERS=2 scripts/graspgraphnet_report.sh          # the paper's grid (hours on a CPU)
#   GRASPS=10 scripts/graspgraphnet_report.sh                     # what results/ holds
#
# bench40 needs the reference objects: GGN_GSO_DIR / GGN_CMAP_DIR (or GGN_SHARED_DATA).
# Every run is resumable: rerun the script after an interruption and finished chunks are kept.
set -euo pipefail

GRASPS="${GRASPS:-100}"
WORKERS="${WORKERS:-2}"
OUT="${OUT:-results}"
REPORT="${REPORT:-$OUT/graspgraphnet-report}"
OBJECTS="${OBJECTS:-proc40,bench40}"
BASE="barrett,allegro,shadow"  # the hands the checkpoint was trained on (leap is not)
HANDS="$BASE,allegro_wo_f1,allegro_wo_f2,allegro_wo_f3,shadow_wo_f1,shadow_wo_f2,shadow_wo_f3,shadow_wo_f4"

run() { ggn-bench run --grasps "$GRASPS" --workers "$WORKERS" --out "$OUT" "$@"; }

# Main table and finger-removal table: every hand, both object sets, both methods.
run --method graspgraphnet --hand "$HANDS" --objects "$OBJECTS"
run --method heuristic --hand "$HANDS" --objects "$OBJECTS"

# Ablations of the same checkpoint on the base hands (proc40): K and static world edges.
for k in 1 10; do
  run --method graspgraphnet --hand "$BASE" --objects proc40 --opt steps="$k"
done
run --method graspgraphnet --hand "$BASE" --objects proc40 --opt static_world_edges=true

mkdir -p "$REPORT"
ggn-bench report "$OUT"/graspgraphnet-s0-n"$GRASPS"-* "$OUT"/heuristic-s0-n"$GRASPS"-* \
  --out "$REPORT/report.md" --plots "$REPORT"
echo "report: $REPORT/report.md"
