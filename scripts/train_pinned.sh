#!/usr/bin/env bash
# Train a method on the committed training set in stretches that continue from committed state.
#
#   scripts/train_pinned.sh METHOD STATE_DIR HANDS [more `ggn-bench train METHOD` options]
#
# The run keeps its resumable state in STATE_DIR (commit it between stretches) and trains on a
# fixed list of pairs, written there by the first stretch (pairs.txt: HANDS' shards of
# datasets/v3 committed then, in a stable order), so that the set growing under synthesis does not
# change the data a resumed run was started on (a resume refuses other data). Rerun the same
# command to continue, from a fresh clone too. MINUTES (default 50) bounds each stretch.
set -euo pipefail
cd "$(dirname "$0")/.."
METHOD="$1" STATE="$2" HANDS="$3"; shift 3
MINUTES="${MINUTES:-50}"
. scripts/lib/data_env.sh
mkdir -p "$STATE"
if [[ ! -f "$STATE/pairs.txt" ]]; then
  for h in ${HANDS//,/ }; do ls datasets/v3/grasps/"$h"/*.parquet; done | LC_ALL=C sort > "$STATE/pairs.txt"
fi
DATA=()
while read -r f; do DATA+=(--data "$f"); done < "$STATE/pairs.txt"
RESUME=(); [[ -f "$STATE/last.pt" ]] && RESUME=(--resume)
ggn-bench train "$METHOD" "${DATA[@]}" --hands "$HANDS" --state-dir "$STATE" --threads 1 \
  --max-minutes "$MINUTES" "${RESUME[@]}" "$@"
