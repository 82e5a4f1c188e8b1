#!/usr/bin/env bash
# The GraspGraphNet evaluation, written to results/graspgraphnet-report/:
#   bench40.md  the shipped model (as published, and with --opt refine=true) beside `heuristic`
#               on bench40 for the 3 base hands and the 7 finger-removal variants (Tables I, II);
#   proc40.md   the same on proc40 (all 10 hands), plus the ablations of the
#               same checkpoint: K = 1, 2, 5, 10, 20 Euler steps, static world edges, contact refinement (and, when given,
#               the separately trained direct-regression / no-cross-attention checkpoints).
# Runs go to $RUNS/<set>/ (not committed); plots next to each report.
#
#   GRASPS=100 WORKERS=2 scripts/graspgraphnet_report.sh     # the paper's grid (many CPU-hours)
#   GRASPS=10 scripts/graspgraphnet_report.sh                # what results/ holds
#   DIRECT_CHECKPOINT=runs/ggn-v2-direct/best.pt NO_XATTN_CHECKPOINT=runs/ggn-v2-noxattn/best.pt ...
#
# bench40 needs the reference objects: GGN_GSO_DIR / GGN_CMAP_DIR (or GGN_SHARED_DATA).
# Every run resumes: rerun the script after an interruption and finished chunks are kept.
set -euo pipefail

GRASPS="${GRASPS:-100}"
WORKERS="${WORKERS:-2}"
RUNS="${RUNS:-results/eval}"
REPORT="${REPORT:-results/graspgraphnet-report}"
BASE="barrett,allegro,shadow"  # the hands the checkpoint was trained on (leap is not)
ABLATED="allegro_wo_f1,allegro_wo_f2,allegro_wo_f3,shadow_wo_f1,shadow_wo_f2,shadow_wo_f3,shadow_wo_f4"

run() { ggn-bench run --grasps "$GRASPS" --workers "$WORKERS" "$@"; }

# Ordered by what the tables need most, so an interrupted run leaves the most useful part done:
# the shipped model and `heuristic` on every hand of both sets, then the ablations of the same
# checkpoint (base hands, proc40), then the contact-refinement rows.
ALL="$BASE,$ABLATED"
run --out "$RUNS/bench40" --method graspgraphnet --hand "$ALL" --objects bench40
run --out "$RUNS/proc40" --method graspgraphnet --hand "$ALL" --objects proc40
run --out "$RUNS/proc40" --method heuristic --hand "$ALL" --objects proc40
for k in 1 10; do
  run --out "$RUNS/proc40" --method graspgraphnet --hand "$BASE" --objects proc40 --opt steps="$k"
done
run --out "$RUNS/proc40" --method graspgraphnet --hand "$BASE" --objects proc40 --opt static_world_edges=true
for ckpt in "${DIRECT_CHECKPOINT:-}" "${NO_XATTN_CHECKPOINT:-}"; do
  if [[ -n "$ckpt" ]]; then
    run --out "$RUNS/proc40" --method graspgraphnet --hand "$BASE" --objects proc40 --opt checkpoint="$ckpt"
  fi
done
run --out "$RUNS/bench40" --method heuristic --hand "$ALL" --objects bench40
for k in 2 5 20; do  # the rest of the K sweep
  run --out "$RUNS/proc40" --method graspgraphnet --hand "$BASE" --objects proc40 --opt steps="$k"
done
run --out "$RUNS/proc40" --method graspgraphnet --hand "$ALL" --objects proc40 --opt refine=true
run --out "$RUNS/bench40" --method graspgraphnet --hand "$ALL" --objects bench40 --opt refine=true

mkdir -p "$REPORT"
for set in bench40 proc40; do
  ggn-bench report "$RUNS/$set" --out "$REPORT/$set.md" --plots "$REPORT/$set"
done
echo "reports: $REPORT/bench40.md $REPORT/proc40.md"
