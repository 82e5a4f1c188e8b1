#!/usr/bin/env bash
# GraspGraphNet's fitting ladder, rung B (issue 35): the three base hands on every stage-1 pair
# of the committed v3 set (cmap-train and the first 54 gso-train objects, 100 grasps a pair where
# synthesis reached it); the target is >= 80 % success on 10 training objects per hand, K = 3, no
# refinement. The recipe is the one that met rung A (docs/graspgraphnet.md): start joints spread
# 0.3, pairing on the joints, half of each batch on the sampler's own states paired with the grasp
# nearest to their predicted end point, and training starts within 90 degrees of a target's
# approach (inference starts are uniform on the sphere). Not the margin subset: no margin is
# measured for the whole set yet.
#
# The run is longer than a session: it keeps its resumable state in
# training-state/graspgraphnet/rung-b (commit it between stretches) and each call trains
# MINUTES more, from a fresh clone too (scripts/train_pinned.sh). Its data are pinned to stage 1:
# pairs.txt there lists the non-empty stage-1 shards of the three hands, written once every one
# of them is committed. EVAL=1 then evaluates the latest model on the 10 objects, seed SEED, and
# adds the point to the committed learning curve results/graspgraphnet-ladder/rung-b.csv (.png);
# MINUTES=0 EVAL=1 evaluates runs/rung-b/model.pt without training.
#
# VARIANT=margin fine-tunes the finished 20,000-step model (peak lr LR_MARGIN, default 1e-4, a
# fresh cosine schedule of STEPS_MARGIN, default 2,000) on every Barrett and Allegro pair of the run and, for Shadow, only the
# grasps that hold in all three draws of a 5 mm / 5 degree / 0.05 rad error (the committed table
# results/precision-map/robust-rung-b-shadow; rung A's lever, docs/graspgraphnet.md). Its state is
# training-state/graspgraphnet/$NAME, its model runs/$NAME/model.pt, its curve
# results/graspgraphnet-ladder/$NAME.csv (NAME default rung-b-margin); the same call continues it.
#
# VARIANT=cycle fine-tunes the same model on the run's own pairs with more of the steps for one
# hand: HAND_CYCLE (default barrett,allegro,shadow,shadow: half the steps Shadow's, which has 22
# joints against 16 and 4 and is furthest from the target), peak lr LR_FT (default 2e-5, the rate
# at which the margin fine-tune did not cost Allegro), STEPS_FT (default 3,000). NAME default
# rung-b-cycle; state, model and curve as for margin.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/data_env.sh
STEPS="${STEPS:-20000}"
MINUTES="${MINUTES:-60}"
THREADS="${THREADS:-1}"
HANDS=barrett,allegro,shadow
STATE=training-state/graspgraphnet/rung-b
OUT=runs/rung-b
VARIANT="${VARIANT:-}"
# every 4th of the stage-1 objects that reached 100 grasps for all three hands (sorted as the set
# lists them), fixed here so that every stretch is judged on the same pairs
EVAL_OBJECTS=cmap/contactdb+cell_phone,cmap/contactdb+hammer,cmap/contactdb+pyramid_medium,cmap/contactdb+torus_medium,\
cmap/ycb+hammer,cmap/ycb+plum,cmap/ycb+strawberry,gso/Beetle_Adventure_Racing_Nintendo_64,\
gso/Canon_Pixma_Ink_Cartridge_251_M,gso/Chelsea_lo_fl_rdheel_nQ0LPNF1oMw

if [[ ! -f "$STATE/pairs.txt" ]]; then
  mkdir -p "$STATE"
  python - "$HANDS" > "$STATE/pairs.txt.tmp" <<'PY'
import sys
from pathlib import Path
from ggn_bench.data.format import GraspDataset
from ggn_bench.objects.sets import resolve_object_set
ds = GraspDataset(Path("datasets/v3"))
rows = {name: entry["rows"] for name, entry in ds.manifest()["files"].items()}
missing = []
for hand in sys.argv[1].split(","):
    for obj in resolve_object_set("cmap-train,gso-train:54"):
        if not ds.has(hand, obj):
            missing.append(f"{hand} {obj}")
        elif rows[ds.relative(hand, obj)] > 0:
            print(ds.path(hand, obj))
if missing:
    sys.exit(f"ggn_rung_b.sh: stage 1 is not complete in datasets/v3 ({len(missing)} pairs missing, "
             f"e.g. {missing[0]}): run scripts/make_train_v3.sh first")
PY
  mv "$STATE/pairs.txt.tmp" "$STATE/pairs.txt"
fi

TRAIN=(--steps "$STEPS")
case "$VARIANT" in
  "") ;;
  margin|cycle)  # fine-tunes of the finished 20,000-step model, each in its own state
    BASE_STATE="$STATE" BASE="$OUT"
    NAME="${NAME:-rung-b-$VARIANT}"  # another name for other settings (a resume refuses them)
    STATE="training-state/graspgraphnet/$NAME" OUT="runs/$NAME"
    if [[ ! -f "$STATE/last.pt" && ! -f "$BASE/model.pt" ]]; then
      ggn-bench train finish "$BASE_STATE" --to "$BASE/model.pt" --keep
    fi ;;
  *) echo "ggn_rung_b.sh: VARIANT=$VARIANT: choose margin or cycle (or leave it unset)" >&2; exit 2 ;;
esac
if [[ "$VARIANT" == margin ]]; then
  STEPS="${STEPS_MARGIN:-2000}"
  KEPT=runs/robust-rung-b-shadow
  if [[ ! -f "$STATE/pairs.txt" ]]; then
    if [[ ! -d "$KEPT/grasps/shadow" ]]; then  # the kept grasps, from the committed table (no replay)
      python scripts/robust_subset.py --hand shadow --objects cmap-train,gso-train:54 \
        --from-table results/precision-map/robust-rung-b-shadow --runs "$KEPT" > /dev/null
    fi
    mkdir -p "$STATE"
    { grep -v '/grasps/shadow/' "$BASE_STATE/pairs.txt"; ls "$KEPT"/grasps/shadow/*.parquet; } > "$STATE/pairs.txt"
  fi
  TRAIN=(--steps "$STEPS" --lr "${LR_MARGIN:-1e-4}" --init-from "$BASE/model.pt")
elif [[ "$VARIANT" == cycle ]]; then
  STEPS="${STEPS_FT:-3000}"
  [[ -f "$STATE/pairs.txt" ]] || { mkdir -p "$STATE"; cp "$BASE_STATE/pairs.txt" "$STATE/pairs.txt"; }
  TRAIN=(--steps "$STEPS" --lr "${LR_FT:-2e-5}" --init-from "$BASE/model.pt"
         --hand-cycle "${HAND_CYCLE:-barrett,allegro,shadow,shadow}")
fi

if [[ "$MINUTES" != 0 ]]; then  # MINUTES=0 EVAL=1: evaluate the latest stretch's model, train nothing
  MINUTES="$MINUTES" scripts/train_pinned.sh graspgraphnet "$STATE" "$HANDS" --out "$OUT" \
    "${TRAIN[@]}" --val-objects 0 --objects-per-batch 8 --grasps-per-object 32 --log-every 50 --threads "$THREADS" \
    --start-joint-spread 0.3 --joint-cost 1.0 --rollout-fraction 0.5 --repair-at-endpoint --cone-deg 90
fi

if [[ "${EVAL:-0}" == 1 ]]; then
  SEED="${SEED:-0}"
  RUNS=()
  for hand in ${HANDS//,/ }; do
    rm -rf "$OUT-eval-$hand-s$SEED"
    ggn-bench run --method graspgraphnet --opt checkpoint="$OUT/model.pt" --hand "$hand" \
      --objects "$EVAL_OBJECTS" --grasps 20 --seed "$SEED" --workers "${WORKERS:-2}" --out "$OUT-eval-$hand-s$SEED"
    RUNS+=("$OUT-eval-$hand-s$SEED")
  done
  python scripts/ggn_rung_curve.py --csv "results/graspgraphnet-ladder/${OUT#runs/}.csv" \
    --checkpoint "$OUT/model.pt" --runs "$(IFS=,; echo "${RUNS[*]}")"
fi
