#!/usr/bin/env bash
# The baselines report of issue 36 (point 4), written to results/baselines-report/v3/:
#   bench40.md  bench40 on the 3 base hands and the 7 finger-removal variants: `heuristic`,
#               `gendexgrasp` (at $GENDEX_GRASPS grasps per pair: its search costs about 2 CPU s
#               a grasp), `dro_grasp`, `tro_grasp` and `graspgraphnet` as shipped (at $GRASPS),
#               with the paired differences (`ggn-bench report` pairs every two methods by
#               object) and ms per grasp measured in the same runs;
#   leap.md     LEAP, which none of them trained on (GraspGraphNet with allow_unseen_hands=true).
#
#   MINUTES=50 nice -n 8 scripts/baselines_report_v3.sh           # a stretch of at most 50 minutes
#   METHODS="gendexgrasp" HANDS=barrett,allegro,shadow MINUTES=50 scripts/baselines_report_v3.sh
#
# The report takes several sessions (about 48k trials), so its runs are committed: each run is
# packed (`ggn-bench pack`, about 0.3 KB a trial) into $ARCHIVES/{bench40,leap}/ after every
# method and when the stretch ends, and unpacked into $RUNS at the start, where `ggn-bench run`
# resumes it pair by pair. Commit $ARCHIVES after each stretch. When a method's checkpoint
# changes (DRO-Grasp and TRO-Grasp retrained on v3), its run id changes: delete the old
# archive in the same commit. bench40 needs the reference objects (GGN_GSO_DIR / GGN_CMAP_DIR,
# or GGN_SHARED_DATA).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/data_env.sh

GRASPS="${GRASPS:-20}"
GENDEX_GRASPS="${GENDEX_GRASPS:-10}"
WORKERS="${WORKERS:-1}"
OBJECTS="${OBJECTS:-bench40}"  # another set only to try the script (OBJECTS=proc40:1 GRASPS=1)
MINUTES="${MINUTES:-0}"        # 0: no limit
METHODS="${METHODS:-heuristic gendexgrasp dro_grasp tro_grasp graspgraphnet}"
HANDS="${HANDS:-barrett,allegro,shadow,allegro_wo_f1,allegro_wo_f2,allegro_wo_f3,shadow_wo_f1,shadow_wo_f2,shadow_wo_f3,shadow_wo_f4}"
RUNS="${RUNS:-runs/baselines-report-v3}"
REPORT="${REPORT:-results/baselines-report/v3}"
ARCHIVES="${ARCHIVES:-$REPORT/archives}"
. scripts/lib/stretch.sh
stretch_unpack bench40 leap

stretch() {
  for method in $METHODS; do
    local grasps="$GRASPS" leap_opts=()
    [[ "$method" == gendexgrasp ]] && grasps="$GENDEX_GRASPS"
    [[ "$method" == graspgraphnet ]] && leap_opts=(--opt allow_unseen_hands=true)
    stretch_run bench40 "$HANDS" "$method" "$grasps" || return 1
    stretch_run leap leap "$method" "$grasps" "${leap_opts[@]}" || return 1
  done
}

stretch_main bench40 leap
