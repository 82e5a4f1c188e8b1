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
#   V2=runs/v2/graspgraphnet.pt MINUTES=60 nice -n 8 scripts/graspgraphnet_report_v3.sh
#   V2=... [V3=path/to/v3.pt] GRASPS=20 WORKERS=2 scripts/graspgraphnet_report_v3.sh
#
# v3 is the shipped checkpoint (V3 empty), so its rows are the method's default-options runs:
# the report pairs them with every other method, and the other graspgraphnet rows (v2, refine,
# K, the ablations) are its variants. v2's file: git show 33bdc44:ggn_bench/graspgraphnet/checkpoints/graspgraphnet.pt
#
# The report takes several sessions, so it is made in stretches of at most MINUTES (0: no limit)
# whose runs are committed (scripts/lib/stretch.sh): each run is packed into $ARCHIVES/PART/ after
# every row and when the stretch ends, and unpacked into $RUNS/PART/ at the start, where `ggn-bench
# run` resumes it pair by pair; commit $ARCHIVES after each stretch. The rows it shares with the
# baselines report (`heuristic`, `dro_grasp`, `tro_grasp`, and v3 as the shipped checkpoint, on
# bench40 and LEAP: the same objects, grasps and seed) live in that report's archives
# (SHARED_ARCHIVES, default results/baselines-report/v3/archives) and are read from and packed
# back there, never simulated twice (those not made there yet are run STRETCH_SHARED=1, which
# packs them there from the start). The rows come in the order the report needs them most, so a
# stretch that ends early leaves the comparison with `heuristic` done first. When V3 changes,
# its run ids change: delete its old archives. bench40 needs the reference objects
# (GGN_GSO_DIR / GGN_CMAP_DIR, or GGN_SHARED_DATA).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/data_env.sh

V3="${V3:-}"  # empty: the shipped checkpoint (v3 since 2026-12-24)
V2="${V2:?give the v2 checkpoint file (the shipped one is v3): V2=runs/v2/graspgraphnet.pt}"
GRASPS="${GRASPS:-20}"
ABLATION_GRASPS="${ABLATION_GRASPS:-10}"
WORKERS="${WORKERS:-2}"
OBJECTS="${OBJECTS:-bench40}"  # another set only to try the script (OBJECTS=proc40:1 GRASPS=1)
RUNS="${RUNS:-runs/report-v3}"
REPORT="${REPORT:-results/graspgraphnet-report/v3}"
BASE="barrett,allegro,shadow"
ALL="$BASE,allegro_wo_f1,allegro_wo_f2,allegro_wo_f3,shadow_wo_f1,shadow_wo_f2,shadow_wo_f3,shadow_wo_f4"
for f in ${V3:+"$V3"} "$V2" ${LEAP_CHECKPOINT:+"$LEAP_CHECKPOINT"} ${NO_XATTN_CHECKPOINT:+"$NO_XATTN_CHECKPOINT"} \
         ${NO_WORLD_CHECKPOINT:+"$NO_WORLD_CHECKPOINT"} ${DIRECT_CHECKPOINT:+"$DIRECT_CHECKPOINT"}; do
  [[ -f "$f" ]] || { echo "graspgraphnet_report_v3.sh: $f: no such checkpoint" >&2; exit 2; }
done

MINUTES="${MINUTES:-0}"
ARCHIVES="${ARCHIVES:-$REPORT/archives}"
SHARED_ARCHIVES="${SHARED_ARCHIVES-results/baselines-report/v3/archives}"
. scripts/lib/stretch.sh
stretch_unpack bench40 leap ablations
v2_opts=(--opt checkpoint="$V2")
# v3's rows are the baselines report's `graspgraphnet` rows when v3 is the shipped checkpoint
V3_SHARED=0; [[ -z "$V3" ]] && V3_SHARED=1

stretch() {
  local v3=() k pair flag ckpt
  [[ -n "$V3" ]] && v3=(--opt checkpoint="$V3")
  STRETCH_SHARED=$V3_SHARED stretch_run bench40 "$ALL" graspgraphnet "$GRASPS" ${v3[@]+"${v3[@]}"} || return 1
  STRETCH_SHARED=1 stretch_run bench40 "$ALL" heuristic "$GRASPS" || return 1
  STRETCH_SHARED=$V3_SHARED stretch_run leap leap graspgraphnet "$GRASPS" ${v3[@]+"${v3[@]}"} \
    --opt allow_unseen_hands=true || return 1
  STRETCH_SHARED=1 stretch_run leap leap heuristic "$GRASPS" || return 1
  if [[ -n "${LEAP_CHECKPOINT:-}" ]]; then
    stretch_run leap leap graspgraphnet "$GRASPS" --opt checkpoint="$LEAP_CHECKPOINT" || return 1
  fi
  stretch_run bench40 "$ALL" graspgraphnet "$GRASPS" "${v2_opts[@]}" || return 1
  STRETCH_SHARED=1 stretch_run bench40 "$ALL" dro_grasp "$GRASPS" || return 1
  STRETCH_SHARED=1 stretch_run bench40 "$ALL" tro_grasp "$GRASPS" || return 1
  stretch_run bench40 "$ALL" graspgraphnet "$GRASPS" ${v3[@]+"${v3[@]}"} --opt refine=true || return 1
  for k in 3 1 10; do  # K = 3 again at the ablations' grasp count: every row there is paired with it
    stretch_run ablations "$BASE" graspgraphnet "$ABLATION_GRASPS" ${v3[@]+"${v3[@]}"} --opt steps="$k" || return 1
  done
  stretch_run ablations "$BASE" graspgraphnet "$ABLATION_GRASPS" ${v3[@]+"${v3[@]}"} \
    --opt static_world_edges=true || return 1
  for pair in "no_cross_attention:${NO_XATTN_CHECKPOINT:-}" "no_world_edges:${NO_WORLD_CHECKPOINT:-}" \
              "direct_regression:${DIRECT_CHECKPOINT:-}"; do
    flag="${pair%%:*}" ckpt="${pair#*:}"
    if [[ -n "$ckpt" ]]; then
      stretch_run ablations "$BASE" graspgraphnet "$ABLATION_GRASPS" --opt checkpoint="$ckpt" --opt "$flag=true" || return 1
    fi
  done
}

stretch_main bench40 leap ablations
