#!/usr/bin/env python
"""Where a GraspGraphNet model lands, by how far its start was from the training approaches
(issue 35, rung A; no simulation).

Training draws each start palm within ``--cone-deg`` of a random target's approach; inference
draws it uniformly on the sphere (``ggn_bench/graspgraphnet/flow.py``, ``start_palms``). This
script generates ``--grasps`` grasps per object with the model's own inference starts (the same
seed re-draws the same starts), and prints the landing distance to the nearest committed grasp
(mean hand surface-point distance, ``ggn_bench.generators.perturb``) by the start's angle to the
nearest training approach (object -> palm, opposite the palm normal).

    python scripts/measurements/ggn_start_angle.py --checkpoint runs/ft-cone90/model.pt --hand allegro \\
        --objects cmap/contactdb+flashlight,cmap/contactdb+hammer
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.generators.perturb import nearest_references  # noqa: E402
from ggn_bench.generators.registry import create_generator  # noqa: E402
from ggn_bench.geometry import pose_to_matrix  # noqa: E402
from ggn_bench.graspgraphnet.flow import start_palms  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.objects import load_object  # noqa: E402


def approaches(poses: np.ndarray) -> np.ndarray:
    """(n, 3) unit approach directions of palm poses: object -> palm, opposite the palm normal."""
    return -pose_to_matrix(torch.as_tensor(poses, dtype=torch.float64)).numpy()[:, :3, 2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--hand", required=True)
    ap.add_argument("--objects", required=True, help="comma list of training objects")
    ap.add_argument("--data", default="datasets/v3")
    ap.add_argument("--grasps", type=int, default=100)
    ap.add_argument("--seed", type=int, default=123)
    args = ap.parse_args()
    torch.set_num_threads(1)
    gen = create_generator("graspgraphnet", checkpoint=args.checkpoint)
    hand, ds = load_hand(args.hand), GraspDataset(Path(args.data))
    rows = []
    for name in args.objects.split(","):
        obj = load_object(name)
        gen.prepare(hand, obj)
        batch = gen.generate(hand, obj, args.grasps, args.seed)
        points = torch.as_tensor(np.asarray(obj.points), dtype=torch.float64)
        starts = start_palms(points, args.grasps, torch.Generator().manual_seed(args.seed), gen.standoff)
        ref = ds.load(args.hand, name)
        ref_palm, ref_q = np.stack(ref.palm_pose.map(np.asarray)), np.stack(ref.q.map(np.asarray))
        cos = np.clip(-starts[:, :3, 2].numpy() @ approaches(ref_palm).T, -1, 1)
        _, dist = nearest_references(hand, batch.palm_pose, batch.q, ref_palm, ref_q)
        rows.append(pd.DataFrame({"object": name, "start_angle_deg": np.degrees(np.arccos(cos)).min(axis=1),
                                  "landing_mm": dist * 1000}))
    out = pd.concat(rows, ignore_index=True)
    bins = pd.cut(out.start_angle_deg, [0, 15, 30, 45, 60, 90, 180])
    table = out.groupby(bins, observed=True).landing_mm.agg(
        starts="count", median_mm="median", farther_than_20mm=lambda s: float((s > 20).mean()))
    print(f"{len(out)} starts, {args.checkpoint}")
    print(table.round(2).to_string())


if __name__ == "__main__":
    main()
