#!/usr/bin/env bash
# GenDexGrasp's CMap-CVAE on the committed training set (issue 36, point 2), in stretches that
# continue from committed state: the run keeps its resumable state in
# training-state/gendexgrasp/cvae/ (commit it between stretches) and trains on a fixed list of
# pairs, written there by the first stretch (pairs.txt), so that the set growing under synthesis
# does not change the data a resumed run was started on. Rerun this script to continue, from a
# fresh clone too; when the epochs are done, ship the result:
#   cp training-state/gendexgrasp/cvae/best.pt baselines/gendexgrasp/weights/cvae.pt
set -euo pipefail
cd "$(dirname "$0")/.."
STATE=training-state/gendexgrasp/cvae
MINUTES="${MINUTES:-50}"
SHARED="${GGN_SHARED_DATA:-../shared/data}"
export GGN_GSO_DIR="${GGN_GSO_DIR:-$SHARED/objects/gso}" GGN_CMAP_DIR="${GGN_CMAP_DIR:-$SHARED/objects/cmap}"
mkdir -p "$STATE"
if [[ ! -f "$STATE/pairs.txt" ]]; then  # the base hands' pairs committed now, in a stable order
  ls datasets/v3/grasps/{barrett,allegro,shadow}/*.parquet | LC_ALL=C sort > "$STATE/pairs.txt"
fi
DATA=()
while read -r f; do DATA+=(--data "$f"); done < "$STATE/pairs.txt"
RESUME=(); [[ -f "$STATE/last.pt" ]] && RESUME=(--resume)
ggn-bench train gendexgrasp "${DATA[@]}" --hands barrett,allegro,shadow --out runs/gendexgrasp-cvae \
  --state-dir "$STATE" --budget cpu --val-objects 8 --threads 1 --max-minutes "$MINUTES" \
  --cache-dir runs/gendexgrasp-cvae/cmap_cache "${RESUME[@]}"
