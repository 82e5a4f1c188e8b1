#!/usr/bin/env bash
# GraspGraphNet's fitting ladder, rung A (issue 35): Allegro alone, 5 training objects of the
# committed v3 set (pairs made on the machine kind of this project, 100 grasps each); the target
# is >= 90 % success on those same objects, K = 3, no refinement. The run keeps its resumable
# state in training-state/graspgraphnet/rung-a-endpoint (commit it between stretches): rerun this
# script to continue it, from a fresh clone too. Then it evaluates the latest model on the 5
# objects. The 6,000-step run is finished and its state is in the history (git checkout 8df84c5 --
# training-state/graspgraphnet/rung-a-endpoint); the fine-tunes that met the rung from it are in
# docs/graspgraphnet.md, their model in training-state/graspgraphnet/rung-a-best. The recipe is the paper's plus the levers that moved rung A (docs/graspgraphnet.md,
# "The levers, measured"): start joints spread 0.3 around the open hand, pairing on the joints,
# half of each batch on the sampler's own states, each paired again with the grasp nearest to the
# end point its own velocity predicts. The paper's recipe alone (6,000 steps, 26 %) is in the
# history as training-state/graspgraphnet/rung-a, the state-nearest repair (6,000 steps, 48 %) as
# training-state/graspgraphnet/rung-a-repair.
set -euo pipefail
cd "$(dirname "$0")/.."
OBJS=(cmap/contactdb+flashlight cmap/contactdb+hammer cmap/contactdb+light_bulb cmap/contactdb+mouse cmap/contactdb+ps_controller)
DATA=()
for o in "${OBJS[@]}"; do DATA+=(--data "datasets/v3/grasps/allegro/${o//\//\~}.parquet"); done
STEPS="${STEPS:-6000}"
MINUTES="${MINUTES:-25}"
# bf16 pays only on a CPU with bf16 units (steps 0-4,871 ran with it); an AVX2-only CPU emulates
# it about 6x slower than fp32, so it is opt-in: BF16=1
PRECISION=(); [[ "${BF16:-0}" == 1 ]] && PRECISION=(--bf16)
. scripts/lib/data_env.sh
ggn-bench train graspgraphnet "${DATA[@]}" --hands allegro --out runs/rung-a-endpoint \
  --state-dir training-state/graspgraphnet/rung-a-endpoint --steps "$STEPS" --val-objects 0 "${PRECISION[@]}" \
  --objects-per-batch 5 --grasps-per-object 32 --log-every 50 --threads 1 --max-minutes "$MINUTES" \
  --start-joint-spread 0.3 --joint-cost 1.0 --rollout-fraction 0.5 --repair-at-endpoint
rm -rf runs/rung-a-endpoint-eval
ggn-bench run --method graspgraphnet --opt checkpoint=runs/rung-a-endpoint/model.pt --hand allegro \
  --objects "$(IFS=,; echo "${OBJS[*]}")" --grasps 20 --workers 2 --out runs/rung-a-endpoint-eval
ggn-bench report runs/rung-a-endpoint-eval --format md
