#!/usr/bin/env bash
# The v3 report of issue 35, written to results/graspgraphnet-report/v3/:
#   bench40.md    bench40 at $GRASPS grasps per pair on the 3 base hands and the 7 finger-removal
#                 variants: GraspGraphNet v3 (as trained, and with refine=true), v2 (the checkpoint
#                 shipped before v3), `heuristic`, `dro_grasp` and `tro_grasp`, with the paired
#                 differences (`ggn-bench report` pairs every two methods by trial);
#   leap.md       LEAP, which v3 was not trained on: v3 zero-shot (allow_unseen_hands=true) beside
#                 `heuristic`, plus a LEAP fine-tune when LEAP_CHECKPOINT is given;
#   ablations.md  bench40 at $ABLATION_GRASPS grasps, the base hands: v3 at K = 1, 3, 10 Euler steps,
#                 static world edges, and the separately trained ablation checkpoints when given
#                 (NO_XATTN_CHECKPOINT, NO_WORLD_CHECKPOINT, DIRECT_CHECKPOINT; each trained on
#                 v3's data, ggn-bench train graspgraphnet --no-cross-attention / --no-world-edges /
#                 --direct-regression).
#
#   V3=runs/rung-b/model.pt scripts/graspgraphnet_report_v3.sh
#   V3=... V2=path/to/v2.pt GRASPS=20 WORKERS=2 RUNS=runs/report-v3 scripts/graspgraphnet_report_v3.sh
#
# Runs go to $RUNS/{bench40,leap,ablations}/ (not committed: about 10 MB a method). Every run
# resumes chunk by chunk: rerun the script after an interruption and finished pairs are kept.
# The rows come in the order the report needs them most, so a stretch that ends early leaves
# the comparison with `heuristic` done first. bench40 needs the reference objects (GGN_GSO_DIR /
# GGN_CMAP_DIR, or GGN_SHARED_DATA).
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED="${GGN_SHARED_DATA:-../shared/data}"
export GGN_GSO_DIR="${GGN_GSO_DIR:-$SHARED/objects/gso}" GGN_CMAP_DIR="${GGN_CMAP_DIR:-$SHARED/objects/cmap}"

V3="${V3:?give the v3 checkpoint: V3=runs/.../model.pt}"
V2="${V2:-}"  # empty: the shipped checkpoint (v2 until v3 ships; give v2's file once it has)
GRASPS="${GRASPS:-20}"
ABLATION_GRASPS="${ABLATION_GRASPS:-10}"
WORKERS="${WORKERS:-2}"
OBJECTS="${OBJECTS:-bench40}"  # another set only to try the script (OBJECTS=proc40:1 GRASPS=1)
RUNS="${RUNS:-runs/report-v3}"
REPORT="${REPORT:-results/graspgraphnet-report/v3}"
BASE="barrett,allegro,shadow"
ALL="$BASE,allegro_wo_f1,allegro_wo_f2,allegro_wo_f3,shadow_wo_f1,shadow_wo_f2,shadow_wo_f3,shadow_wo_f4"
for f in "$V3" ${V2:+"$V2"} ${LEAP_CHECKPOINT:+"$LEAP_CHECKPOINT"} ${NO_XATTN_CHECKPOINT:+"$NO_XATTN_CHECKPOINT"} \
         ${NO_WORLD_CHECKPOINT:+"$NO_WORLD_CHECKPOINT"} ${DIRECT_CHECKPOINT:+"$DIRECT_CHECKPOINT"}; do
  [[ -f "$f" ]] || { echo "graspgraphnet_report_v3.sh: $f: no such checkpoint" >&2; exit 2; }
done

run() { ggn-bench run --workers "$WORKERS" --objects "$OBJECTS" "$@"; }
v2_opts=(); [[ -n "$V2" ]] && v2_opts=(--opt checkpoint="$V2")

run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method graspgraphnet --opt checkpoint="$V3"
run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method heuristic
run --out "$RUNS/leap" --grasps "$GRASPS" --hand leap --method graspgraphnet --opt checkpoint="$V3" \
  --opt allow_unseen_hands=true
run --out "$RUNS/leap" --grasps "$GRASPS" --hand leap --method heuristic
if [[ -n "${LEAP_CHECKPOINT:-}" ]]; then
  run --out "$RUNS/leap" --grasps "$GRASPS" --hand leap --method graspgraphnet --opt checkpoint="$LEAP_CHECKPOINT"
fi
run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method graspgraphnet "${v2_opts[@]}"
run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method dro_grasp
run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method tro_grasp
run --out "$RUNS/bench40" --grasps "$GRASPS" --hand "$ALL" --method graspgraphnet --opt checkpoint="$V3" --opt refine=true

for k in 3 1 10; do  # K = 3 again at the ablations' grasp count: every row there is paired with it
  run --out "$RUNS/ablations" --grasps "$ABLATION_GRASPS" --hand "$BASE" --method graspgraphnet \
    --opt checkpoint="$V3" --opt steps="$k"
done
run --out "$RUNS/ablations" --grasps "$ABLATION_GRASPS" --hand "$BASE" --method graspgraphnet \
  --opt checkpoint="$V3" --opt static_world_edges=true
for pair in "no_cross_attention:${NO_XATTN_CHECKPOINT:-}" "no_world_edges:${NO_WORLD_CHECKPOINT:-}" \
            "direct_regression:${DIRECT_CHECKPOINT:-}"; do
  flag="${pair%%:*}" ckpt="${pair#*:}"
  if [[ -n "$ckpt" ]]; then
    run --out "$RUNS/ablations" --grasps "$ABLATION_GRASPS" --hand "$BASE" --method graspgraphnet \
      --opt checkpoint="$ckpt" --opt "$flag=true"
  fi
done

mkdir -p "$REPORT"
for part in bench40 leap ablations; do
  ggn-bench report "$RUNS/$part" --out "$REPORT/$part.md" --plots "$REPORT/$part"
done
echo "reports: $REPORT/{bench40,leap,ablations}.md"
