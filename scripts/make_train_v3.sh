#!/usr/bin/env bash
# Training set v3 (issue 32), made where it is committed: datasets/v3. Rerun the same script to
# continue: every stage skips the pairs already there (one Parquet shard per pair, written when
# the pair ends), so a stop loses only the pairs in flight.
#   1. 100 grasps per (base hand, object) on all of cmap-train and the first 54 of gso-train (100 objects);
#   3. LEAP, 30 per object on the same 100 objects (so a LEAP fine-tune has data);
#   2. 30 per (base hand, object) on the other 196 gso-train objects, Shadow's pairs first: stage 1
#      leaves Shadow near 6,500 (half its pairs run out of rounds short of 100) and the set's
#      target is >= 7,500 per base hand. Order only: every pair's seed is pair_seed(seed, hand,
#      object), so the pairs are the same whichever order they run in.
# Recipe 'fast', seed 0, object preset 'fast', default hand models: the set's identity
# (manifest.json "identity"); synth refuses to add pairs of another one.
# Needs GGN_GSO_DIR and GGN_CMAP_DIR (or ../shared/data/objects).
#
# COMMIT=1 (the project's own sessions): synthesis runs in stretches of COMMIT_EVERY_S seconds
# (default 3600); after each, the finished shards, the manifest and results/training-set/v3/stats.json
# are committed (only those paths), so a machine that is lost loses at most one stretch's pairs in flight.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-datasets/v3}"
WORKERS="${WORKERS:-2}"
COMMIT="${COMMIT:-0}"
COMMIT_EVERY_S="${COMMIT_EVERY_S:-3600}"
. scripts/lib/data_env.sh
STATS=results/training-set/v3/stats.json

snapshot() {  # stats of what is there now, and (COMMIT=1) a commit of exactly the set's paths
  mkdir -p "$(dirname "$STATS")"
  ggn-bench data stats "$OUT" --json > "$STATS.tmp" && mv "$STATS.tmp" "$STATS"
  ggn-bench data verify "$OUT"
  if [[ "$COMMIT" == "1" ]]; then
    git add -- "$OUT" "$STATS"
    if git diff --cached --quiet -- "$OUT" "$STATS"; then echo "make_train_v3: nothing new to commit"; return; fi
    local n
    n=$(python -c "import json,sys; m=json.load(open(sys.argv[1])); print(len(m['files']), sum(f['rows'] for f in m['files'].values()))" "$OUT/manifest.json")
    git commit -q -m "training set v3: ${n% *} pairs, ${n#* } grasps (scripts/make_train_v3.sh)" -- "$OUT" "$STATS"
  fi
}

stage() {  # one `data synth` line, in stretches when committing
  local args=(ggn-bench data synth --recipe fast --seed 0 --workers "$WORKERS" --out "$OUT" "$@")
  if [[ "$COMMIT" != "1" ]]; then "${args[@]}"; return; fi
  while true; do
    local rc=0
    timeout -s INT -k 120 "$COMMIT_EVERY_S" "${args[@]}" || rc=$?
    snapshot
    [[ $rc -eq 0 ]] && return
    # 124/130: the stretch ended; 137: it ended but the workers did not stop within 120 s and
    # were killed (a loaded machine): every finished pair is on disk either way (atomic writes)
    [[ $rc -eq 124 || $rc -eq 130 || $rc -eq 137 ]] || { echo "make_train_v3: synth failed ($rc)"; exit "$rc"; }
  done
}

stage --hands barrett,allegro,shadow --objects cmap-train,gso-train:54 --per-object 100
stage --hands leap --objects cmap-train,gso-train:54 --per-object 30
stage --hands shadow --objects gso-train --per-object 30
stage --hands barrett,allegro --objects gso-train --per-object 30
snapshot
