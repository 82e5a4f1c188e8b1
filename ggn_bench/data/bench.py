"""Synthesis throughput: validated grasps per minute of wall time, per recipe and hand.

``ggn-bench data bench`` runs the synthesis grid (``run_synthesis``) on real training objects,
one hand at a time, and prints a table: wall time, candidates and validated grasps per minute,
the pass rate (validated share of the candidates judged: filtered or simulated), the CPU time
spent making and simulating candidates, and the DRO-style diversity of the kept grasps. Speeds
depend on the machine and what else runs on it; object processing (CoACD) and the SDF are
done before the clock starts.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from ggn_bench.contact.sdf import load_sdf
from ggn_bench.data.format import GraspDataset
from ggn_bench.data.runner import SynthJob, run_synthesis
from ggn_bench.data.synth import SynthConfig
from ggn_bench.data.synth import recipe as recipe_config
from ggn_bench.diversity import grasp_diversity
from ggn_bench.objects import load_object

# validated grasps per minute of wall time on 2 workers (issue 18); Barrett's pass rate >= 20 %
TARGETS = {"allegro": 300, "shadow": 200, "barrett": 150}


def prepare(objects: list[str]) -> None:
    """Process the objects and cache their SDFs, so that the clock measures synthesis only."""
    for name in objects:
        load_sdf(load_object(name))


def bench(recipe: str, hand: str, objects: list[str], per_object: int, workers: int, out: Path,
          config: SynthConfig | None = None) -> dict:
    """One (recipe, hand): synthesize ``per_object`` grasps on each object into ``out``; one row.
    ``config`` (default: the recipe's) lets a caller set a recipe's options, e.g. its start generator."""
    cfg = dataclasses.replace(config or recipe_config(recipe), per_object=per_object)
    job = SynthJob(hands=(hand,), objects=tuple(objects), out=out / recipe / hand, config=cfg, workers=workers)
    t0 = time.perf_counter()
    summary = run_synthesis(job)
    wall = time.perf_counter() - t0
    judged = sum(r.filtered + r.simulated for r in summary.reports)
    validated = sum(r.validated for r in summary.reports)
    df = GraspDataset(job.out).load_all([hand], ["palm_pose", "q"])
    div = grasp_diversity(df["palm_pose"].tolist(), df["q"].tolist())
    return {
        "recipe": recipe, "hand": hand, "objects": len(objects), "workers": workers, "kept": summary.kept,
        "wall_s": round(wall, 1), "validated_per_min": round(summary.kept / wall * 60, 1),
        "candidates_per_min": round(summary.candidates / wall * 60, 1),
        "pass_rate_pct": round(100 * validated / judged, 1) if judged else None,
        "optimise_s": round(sum(r.optimize_s for r in summary.reports), 1),
        "simulate_s": round(sum(r.simulate_s for r in summary.reports), 1),
        "diversity": [round(div.translation_cm, 2), round(div.rotation_rad, 3), round(div.joints_rad, 3)],
        "target_per_min": TARGETS.get(hand),
    }


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    lines = ["| recipe | hand | objects | kept | wall s | validated/min | target | candidates/min | pass rate "
             "| optimise s / simulate s (CPU) | std transl cm / rot rad / joints rad |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        target = "" if r["target_per_min"] is None else f">= {r['target_per_min']}"
        rate = "-" if r["pass_rate_pct"] is None else f"{r['pass_rate_pct']:.1f} %"
        d = r["diversity"]
        lines.append(f"| {r['recipe']} | {r['hand']} | {r['objects']} | {r['kept']} | {r['wall_s']:.0f} | "
                     f"**{r['validated_per_min']:.0f}** | {target} | {r['candidates_per_min']:.0f} | {rate} | "
                     f"{r['optimise_s']:.0f} / {r['simulate_s']:.0f} | {d[0]:.2f} / {d[1]:.3f} / {d[2]:.3f} |")
    return "\n".join(lines)
