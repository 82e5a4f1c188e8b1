#!/usr/bin/env python
"""Does a GraspGraphNet model land on the grasps it was trained on? (issue 35, rung A)

Two measurements, no simulation:

1. Its grasps against the nearest training grasp of the same pair (translation, rotation, joint
   error, mean surface-point distance: ``ggn_bench.generators.perturb``), for several step
   counts K: if more steps do not bring them closer, the path is decided early.
2. On training pairs themselves (x0 drawn as in training, x1 its target), the error of the
   velocity at t = 0 and of the K-step end point, palm and joint parts apart, beside the size of
   the displacement x1 - x0 (all in the model's state units).

    python scripts/ggn_fit_diagnosis.py --checkpoint runs/rung-a/model.pt --hand allegro \\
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
from ggn_bench.generators.perturb import grasp_errors, nearest_references  # noqa: E402
from ggn_bench.generators.registry import create_generator  # noqa: E402
from ggn_bench.geometry import pose_to_matrix  # noqa: E402
from ggn_bench.graspgraphnet.flow import integrate, make_pairs  # noqa: E402
from ggn_bench.graspgraphnet.model import PALM_DIM  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.objects import load_object  # noqa: E402


def stack(col: pd.Series) -> np.ndarray:
    return np.stack(col.map(np.asarray))


def error_medians(hand, palm, q, ref_palm, ref_q) -> dict[str, float]:
    idx, dist = nearest_references(hand, palm, q, ref_palm, ref_q)
    e = grasp_errors(palm, q, ref_palm[idx], ref_q[idx])
    angle = np.degrees(np.arccos(np.clip((np.trace(e.dR, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    return {"translation_mm": float(np.median(np.linalg.norm(e.dt, axis=1)) * 1000),
            "rotation_deg": float(np.median(angle)),
            "joint_rms_rad": float(np.median(np.sqrt((e.dq ** 2).mean(axis=1)))),
            "surface_mm": float(np.median(dist) * 1000)}


def rms(x: torch.Tensor) -> float:
    return float(x.pow(2).mean().sqrt())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--hand", required=True)
    ap.add_argument("--objects", required=True, help="comma-separated training objects")
    ap.add_argument("--set", type=Path, default=ROOT / "datasets" / "v3")
    ap.add_argument("--grasps", type=int, default=20)
    ap.add_argument("--steps", default="1,3,10,32")
    args = ap.parse_args()
    ds, hand = GraspDataset(args.set), load_hand(args.hand)
    objects = [load_object(o) for o in args.objects.split(",")]
    refs = {o.name: ds.load(hand.name, o.name) for o in objects}
    print("1. generated grasps against the nearest training grasp (medians)")
    for k in (int(s) for s in args.steps.split(",")):
        gen = create_generator("graspgraphnet", checkpoint=args.checkpoint, steps=k)
        rows = []
        for obj in objects:
            gen.prepare(hand, obj)
            b = gen.generate(hand, obj, args.grasps, seed=1)
            ref = refs[obj.name]
            rows.append(error_medians(hand, np.asarray(b.palm_pose), np.asarray(b.q),
                                      stack(ref["palm_pose"]), stack(ref["q"])))
        print(f"   K={k:<3d}", {key: round(float(np.mean([r[key] for r in rows])), 3) for key in rows[0]})
    print("2. on training pairs (state units): t = 0 velocity error, K = 3 end-point error, |x1 - x0|")
    gen = create_generator("graspgraphnet", checkpoint=args.checkpoint, steps=3)
    model, cfg = gen.model, gen.model.cfg
    for obj in objects:
        gen.prepare(hand, obj)
        hg, hctx = gen._graph(hand)
        ob, points = gen._object(obj)
        ref = refs[obj.name]
        T1 = pose_to_matrix(torch.as_tensor(stack(ref["palm_pose"]), dtype=torch.float64))
        q1 = torch.as_tensor(stack(ref["q"]), dtype=torch.float64)
        tc = gen.info.train_config  # the pairs as the run was trained on
        fp = make_pairs(hg, [points], [(T1, q1)], 64, torch.Generator().manual_seed(0), cfg.translation_scale,
                        tc.get("cone_deg", 30.0), tuple(tc.get("standoff", (0.02, 0.06))), tc.get("rotation_cost", 0.5),
                        tc.get("start_joint_spread", 0.0), tc.get("joint_cost", 0.0))
        n = fp.x0.shape[0]
        with torch.no_grad():
            octx = model.encode_objects(ob)
            v0 = model(hg, hctx, octx, torch.zeros(n, dtype=torch.long), fp.x0, torch.zeros(n))
            end = integrate(model, hg, hctx, octx, torch.zeros(n, dtype=torch.long), fp.x0, 3)
        want = fp.x1 - fp.x0
        p, j = slice(0, PALM_DIM), slice(PALM_DIM, None)
        print(f"   {obj.name}: palm {rms(v0[:, p] - want[:, p]):.3f} / {rms(end[:, p] - fp.x1[:, p]):.3f} / "
              f"{rms(want[:, p]):.3f}   joints {rms(v0[:, j] - want[:, j]):.3f} / {rms(end[:, j] - fp.x1[:, j]):.3f} / "
              f"{rms(want[:, j]):.3f}")


if __name__ == "__main__":
    main()
