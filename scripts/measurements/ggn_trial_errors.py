#!/usr/bin/env python
"""Which of a model's trials fail: success against how far each grasp landed from its nearest
training grasp (issue 35, rung A).

``ggn_fit_diagnosis.py`` gives the medians; this script goes trial by trial. For every trial of
the given benchmark runs it finds the nearest committed grasp of the same pair (mean distance of
corresponding hand surface points, ``ggn_bench.generators.perturb``), and prints success per
quartile of each error (palm translation, palm rotation, joint RMS, surface distance), the
medians of held and failed trials, and (``--margin DIR``: a folder of grasps/<hand>/*.parquet,
as ``robust_subset.py`` writes) success by whether the nearest grasp is one with a margin.

    python scripts/measurements/ggn_trial_errors.py --hand allegro \\
        --runs runs/ft-10mm-more2-eval-s0,runs/ft-10mm-more2-eval-s1,runs/ft-10mm-more2-eval-s2 \\
        --margin runs/robust-10mm
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.generators.perturb import grasp_errors, nearest_references  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.stats import wilson_interval  # noqa: E402
from ggn_bench.store import find_run, read_chunks  # noqa: E402


def stack(col: pd.Series) -> np.ndarray:
    return np.stack(col.map(np.asarray))


def palm_keys(poses: np.ndarray) -> list[bytes]:
    """Exact identity of a stored grasp (the margin folder holds the committed rows' own bits)."""
    return [np.ascontiguousarray(p, dtype=np.float64).tobytes() for p in poses]


def trial_errors(hand_name: str, trials: pd.DataFrame, ds: GraspDataset, margin: pd.DataFrame | None) -> pd.DataFrame:
    hand = load_hand(hand_name)
    out = []
    for obj, g in trials.groupby("object"):
        ref = ds.load(hand_name, obj)
        ref_palm, ref_q = stack(ref.palm_pose), stack(ref.q)
        palm, q = stack(g.palm_pose), stack(g.q)
        idx, dist = nearest_references(hand, palm, q, ref_palm, ref_q)
        e = grasp_errors(palm, q, ref_palm[idx], ref_q[idx])
        angle = np.degrees(np.arccos(np.clip((np.trace(e.dR, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        row = {"object": obj, "success": g.success.to_numpy(), "translation_mm": np.linalg.norm(e.dt, axis=1) * 1000,
               "rotation_deg": angle, "joint_rms_rad": np.sqrt((e.dq ** 2).mean(axis=1)), "surface_mm": dist * 1000,
               "penetration_mm": g.penetration_mm.to_numpy()}
        if margin is not None:
            kept = set(palm_keys(stack(margin[margin.object == obj].palm_pose)))
            row["nearest_has_margin"] = np.array([k in kept for k in palm_keys(ref_palm)])[idx]
        out.append(pd.DataFrame(row))
    return pd.concat(out, ignore_index=True)


def held(s: pd.Series) -> str:
    k, n = int(s.sum()), len(s)
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:.1f} % ({k}/{n}) [{100 * lo:.1f}, {100 * hi:.1f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", required=True, help="comma list of benchmark run folders")
    ap.add_argument("--hand", required=True)
    ap.add_argument("--data", default="datasets/v3", help="the committed set the model was trained on")
    ap.add_argument("--margin", default=None, help="folder of grasps/<hand>/*.parquet with a margin")
    args = ap.parse_args()
    trials = pd.concat([read_chunks(find_run(Path(r))) for r in args.runs.split(",")], ignore_index=True)
    trials = trials[trials.hand == args.hand]
    margin = None
    if args.margin:
        files = sorted(Path(args.margin, "grasps", args.hand).glob("*.parquet"))
        margin = pd.concat([pd.read_parquet(f) for f in files])
    err = trial_errors(args.hand, trials, GraspDataset(Path(args.data)), margin)
    print(f"{len(err)} trials, held {held(err.success)}")
    for col in ("translation_mm", "rotation_deg", "joint_rms_rad", "surface_mm"):
        print(f"\n{col}, by quartile:")
        for q, g in err.groupby(pd.qcut(err[col], 4), observed=True):
            print(f"  {str(q):>22}  {held(g.success)}")
    if margin is not None:
        print("\nnearest training grasp has a margin:")
        for m, g in err.groupby("nearest_has_margin"):
            print(f"  {m!s:>5}  {held(g.success)}")
    print("\nmedians, held / failed:")
    print(err.groupby("success")[["translation_mm", "rotation_deg", "joint_rms_rad", "surface_mm",
                                  "penetration_mm"]].median().round(3).to_string())


if __name__ == "__main__":
    main()
