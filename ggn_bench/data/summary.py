"""Dataset statistics: per (hand, object) and per hand, from the files and the manifest."""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Any

from ggn_bench.data.format import GraspDataset
from ggn_bench.diversity import grasp_diversity
from ggn_bench.errors import GGNError


def _clean(v: Any) -> Any:
    """NaN -> None, numpy scalars -> Python (JSON-ready)."""
    if hasattr(v, "item"):
        v = v.item()
    return None if isinstance(v, float) and math.isnan(v) else v


def pair_status(report: dict[str, Any], grasps: int) -> str | None:
    """``complete`` (reached its target), ``hopeless`` (gave up with no grasp: its hand cannot hold
    it under the recipe), ``exhausted`` (ran out of rounds short of the target) or None (no report)."""
    if not report:
        return None
    if grasps >= report.get("wanted", 0):
        return "complete"
    return "hopeless" if grasps == 0 else "exhausted"


def dataset_stats(root: Path) -> dict[str, Any]:
    """``{"grasps", "hands": [...], "pairs": [...]}``; pass rates come from a synthesis manifest."""
    ds = GraspDataset(root)
    if not (Path(root) / "grasps").is_dir():
        raise GGNError(f"{root}: not a grasp dataset (no grasps/ folder)")
    reports = ds.manifest().get("pairs", {})
    pairs = ds.stats()
    rows = []
    for r in pairs.to_dict("records"):
        rep = reports.get(f"{r['hand']}/{r['object']}", {})
        judged = rep.get("filtered", 0) + rep.get("simulated", 0)
        r["pass_rate_pct"] = 100.0 * rep["validated"] / judged if judged else None
        r["candidates"] = rep.get("candidates")
        r["wanted"] = rep.get("wanted")
        r["status"] = pair_status(rep, r["grasps"])
        rows.append({k: _clean(v) for k, v in r.items()})
    # pairs that ran out of rounds with no grasp have an empty file: list them from the manifest
    seen = {f"{r['hand']}/{r['object']}" for r in rows}
    for key, rep in sorted(reports.items()):
        if key not in seen and rep.get("kept") == 0:
            judged = rep.get("filtered", 0) + rep.get("simulated", 0)
            rows.append({"hand": rep["hand"], "object": rep["object"], "grasps": 0, "source": "synth",
                         "sim_success_pct": None, "penetration_mm_mean": None, "penetration_mm_max": None,
                         "pass_rate_pct": 100.0 * rep["validated"] / judged if judged else None,
                         "candidates": rep.get("candidates"), "wanted": rep.get("wanted"),
                         "status": "hopeless"})
    hands = []
    for hand in sorted({r["hand"] for r in rows}):
        sel = [r for r in rows if r["hand"] == hand]
        n = sorted(r["grasps"] for r in sel)
        total = sum(n)
        df = ds.load_all([hand], ["sim_success", "penetration_mm", "source", "palm_pose", "q"])
        div = grasp_diversity(df["palm_pose"].tolist(), df["q"].tolist())
        reps = [reports.get(f"{hand}/{r['object']}", {}) for r in sel]
        judged = sum(p.get("filtered", 0) + p.get("simulated", 0) for p in reps)
        hands.append({
            "hand": hand, "objects": len(sel), "grasps": total,
            **{f"pairs_{s}": sum(r["status"] == s for r in sel) for s in ("complete", "exhausted", "hopeless")},
            "per_object_min": n[0], "per_object_median": float(statistics.median(n)),
            "per_object_max": n[-1],
            # of the stored grasps: 100 for a synthesized set, null for unvalidated imports
            "sim_success_pct": _clean(100.0 * df["sim_success"].astype("float").mean()) if total else None,
            "penetration_mm_mean": _clean(df["penetration_mm"].mean()),
            "penetration_mm_max": _clean(df["penetration_mm"].max()),
            "pass_rate_pct": 100.0 * sum(p.get("validated", 0) for p in reps) / judged if judged else None,
            "candidates": sum(p.get("candidates", 0) for p in reps) or None,
            "source": ",".join(sorted(set(df["source"]))),
            # DRO-Grasp-style spread of the stored grasps, pooled over objects (ggn_bench/diversity.py)
            "diversity_translation_cm": _clean(div.translation_cm),
            "diversity_rotation_rad": _clean(div.rotation_rad),
            "diversity_joints_rad": _clean(div.joints_rad),
        })
    return {"root": str(root), "grasps": sum(h["grasps"] for h in hands), "hands": hands, "pairs": rows}
