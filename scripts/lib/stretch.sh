# A report that takes several sessions, made in stretches whose runs are committed: sourced by
# scripts/baselines_report_v3.sh and scripts/graspgraphnet_report_v3.sh (one home for the
# mechanism). The caller sets RUNS (the run folders, not committed), ARCHIVES (the committed
# archives, one <run_id>.run.parquet per run), WORKERS, OBJECTS and MINUTES (0: no limit), and
# may set SHARED_ARCHIVES: another report's archives whose rows this one shows too (the same
# method, objects, grasps and seed give the same run id); such a run is read from there and
# packed back there, so each run has one committed home. A row the other report makes too but
# has not made yet is run as `STRETCH_SHARED=1 stretch_run ...`: the run it writes is packed
# there from the start, so neither report simulates it again.
#
#   stretch_unpack PART...          restore every archive of PART into $RUNS/PART
#   stretch_run PART HANDS METHOD GRASPS [ggn-bench run options]
#                                   run until the stretch's end (then interrupted as by Ctrl-C,
#                                   which keeps every finished pair), then pack PART; returns 1
#                                   and sets TIME_OVER=1 once the time is over; with
#                                   STRETCH_SHARED=1, the run it wrote to belongs to SHARED_ARCHIVES
#   stretch_pack PART               pack every run of $RUNS/PART into its archive folder
#   stretch_report PART...          ggn-bench report of each part into $REPORT/PART.md (.png)
#   stretch_main PART...            run the caller's `stretch` function, then report PARTs and
#                                   exit: 0 when the time ran out (rerun to continue), else its status

STRETCH_END=$(( $(date +%s) + ${MINUTES:-0} * 60 ))
TIME_OVER=0
SHARED_NEW=" "  # ids of runs made by STRETCH_SHARED=1 rows in this stretch, space-separated

stretch_unpack() {
  local part dir
  for part in "$@"; do
    for dir in ${SHARED_ARCHIVES:+"$SHARED_ARCHIVES/$part"} "$ARCHIVES/$part"; do
      if compgen -G "$dir/*.run.parquet" > /dev/null; then
        ggn-bench unpack "$dir" --to "$RUNS/$part"
      fi
    done
  done
}

stretch_pack() {  # refused, not overwritten, where an archive holds pairs the run lacks
  local part="$1" meta run id home
  for meta in "$RUNS/$part"/*/meta.json; do
    [[ -f "$meta" ]] || continue
    run="$(dirname "$meta")" id="$(basename "$run")" home="$ARCHIVES/$part"
    if [[ -n "${SHARED_ARCHIVES:-}" ]] && [[ -f "$SHARED_ARCHIVES/$part/$id.run.parquet" || "$SHARED_NEW" == *" $id "* ]]; then
      home="$SHARED_ARCHIVES/$part"
    fi
    ggn-bench pack "$run" --to "$home"
  done
}

stretch_run() {
  local part="$1" hands="$2" method="$3" grasps="$4" limit=() rc=0
  shift 4
  if (( ${MINUTES:-0} > 0 )); then
    local left=$(( STRETCH_END - $(date +%s) ))
    (( left > 30 )) || { TIME_OVER=1; return 1; }
    limit=(timeout --signal=INT --kill-after=120 "$left")
  fi
  local stamp chunk
  stamp="$(mktemp)"
  "${limit[@]}" ggn-bench run --workers "$WORKERS" --objects "$OBJECTS" --out "$RUNS/$part" --hand "$hands" \
    --method "$method" --grasps "$grasps" "$@" || rc=$?
  if [[ "${STRETCH_SHARED:-0}" == 1 ]]; then  # the run this row wrote pairs to: one at a time
    while read -r chunk; do
      chunk="${chunk#"$RUNS/$part/"}" chunk="${chunk%%/*}"
      [[ "$SHARED_NEW" == *" $chunk "* ]] || SHARED_NEW+="$chunk "
    done < <(find "$RUNS/$part" -path '*/chunks/*' -type f -newer "$stamp" 2>/dev/null)
  fi
  rm -f "$stamp"
  stretch_pack "$part"
  (( rc == 124 )) && TIME_OVER=1  # timeout's status: interrupted at the stretch's end
  return "$rc"
}

stretch_report() {
  local part
  mkdir -p "$REPORT"
  for part in "$@"; do  # a part none of whose runs has begun has nothing to report yet
    if compgen -G "$RUNS/$part/*/meta.json" > /dev/null; then
      ggn-bench report "$RUNS/$part" --out "$REPORT/$part.md" --plots "$REPORT/$part"
    fi
  done
}

stretch_main() {
  local status=0 name
  name="$(basename "$0")"
  stretch || status=$?
  if (( TIME_OVER )); then
    echo "$name: the stretch's $MINUTES minutes are over; rerun to continue" >&2
    status=0
  fi
  stretch_report "$@"
  echo "reports: $REPORT/{$(IFS=,; echo "$*")}.md; runs packed in $ARCHIVES (commit it)"
  exit "$status"
}
