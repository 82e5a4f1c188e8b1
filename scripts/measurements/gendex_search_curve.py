"""GenDexGrasp's particle search on a fixed set: success and energy against the iteration count,
the particle count and each CPU change, against upstream's exact search (issue 36, point 1).

The fixed set has no CVAE in it (no checkpoint is trained yet): each goal map is the contact map
of a committed training grasp (datasets/v3, the first ``--grasps`` rows of each pair) on 2048
fresh surface samples of the object, with the search's own contact-map function (hand points of
seed 0, as the training maps, gamma 2), then the sharp lift inference applies to a CVAE map.  For
every search configuration the grasps of a (hand, object) pair are searched in one batch for 100
iterations; the particles after 10, 25, 50 and 100 steps are kept (a k-step search is the first
k steps of a longer one), and the best of the first 8, 16 or 32 particles (a p-particle search
draws the same first p particles) is taken at each.  Every grasp found is simulated
(``GraspEvaluator``, the benchmark's protocol) and its exact upstream energy (2048 points, nearest
object sample penetration) is computed on the returned, clamped joints, so every configuration is
judged by the same yardstick.

    # one piece (a configuration on one hand), resumable; each piece is one JSON file
    nice -n 10 python scripts/gendex_search_curve.py run --configs exact --hands allegro
    # every piece that is missing, then the tables
    nice -n 10 python scripts/gendex_search_curve.py run
    python scripts/gendex_search_curve.py table
    # CPU s per grasp of each configuration's search on one hand (random goal maps: the cost
    # does not depend on the values), G grasps in one batch
    nice -n 10 python scripts/gendex_search_curve.py cost --hand allegro_wo_f2 --grasps 1 --configs exact,fast

CPU seconds (``time.process_time``, one torch thread) of each batched search are recorded per
grasp and iteration; on a shared machine they are inflated by the other jobs' cache traffic.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

import numpy as np
import torch

from baselines.gendexgrasp.config import SearchConfig, fast_search
from baselines.gendexgrasp.contact_map import HandPoints, contact_values, sample_object
from baselines.gendexgrasp.generator import sharp_lift
from baselines.gendexgrasp.search import energies, search_batch, search_hand_points
from ggn_bench.contact.sdf import SDFQuery, load_sdf
from ggn_bench.data.format import GraspDataset
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands import load_hand
from ggn_bench.objects import load_object
from ggn_bench.sim.sapien_eval import GraspEvaluator

ROOT = Path(__file__).resolve().parents[2]
DATASET = ROOT / "datasets" / "v3"
HANDS = ("allegro", "barrett", "shadow")
OBJECTS = ("cmap/contactdb+cube_medium", "cmap/contactdb+light_bulb", "cmap/contactdb+mouse", "cmap/ycb+mustard_bottle")
ITERATIONS = (10, 25, 50, 100)
PARTICLES = (8, 16, 32)
GOAL_POINTS = 2048
GOAL_HAND_SEED = 0  # the training maps' hand points (baselines/gendexgrasp/data.py HAND_SEED)

# the chain of changes, each on top of the one before (then two side branches); every one is
# searched for 100 iterations, the curve and the particle counts come from its snapshots
CONFIGS: dict[str, SearchConfig] = {"exact": SearchConfig()}
CONFIGS["n512"] = SearchConfig(name="n512", object_points=512)
for n, r in ((512, 1), (512, 2), (512, 4), (512, 8), (512, 16), (512, 32), (256, 1), (256, 2), (256, 4), (128, 2)):
    CONFIGS[f"n{n}_sdf" + (f"_r{r}" if r > 1 else "")] = SearchConfig(
        name=f"n{n}_sdf" + (f"_r{r}" if r > 1 else ""), object_points=n, penetration="sdf", contact_refresh=r)
CONFIGS["n512_sdf_r4_h64"] = SearchConfig(name="n512_sdf_r4_h64", object_points=512, penetration="sdf",
                                          contact_refresh=4, points_per_link=64, points_per_link_shadow=32)
CONFIGS["n1024"] = SearchConfig(name="n1024", object_points=1024)
# the default (fast_search()) is one of these at fewer iterations; the table marks it
DEFAULT = next((n for n, c in CONFIGS.items() if c.replace(name="", iterations=0) ==
                fast_search().replace(name="", iterations=0)), None)


def grasp_seed(hand: str, obj: str, row: int) -> int:
    return int.from_bytes(hashlib.sha256(f"gendex-curve:{hand}:{obj}:{row}".encode()).digest()[:4], "little")


def goal_problem(hand, obj, palm_pose: np.ndarray, q: np.ndarray, seed: int):
    """2048 object samples, normals and the lifted goal map of one training grasp."""
    pts, nrm = sample_object(obj.mesh, GOAL_POINTS, seed)
    hp = HandPoints.sample(hand, GOAL_HAND_SEED)
    batch = GraspBatch(hand.name, palm_pose[None], q[None])
    with torch.no_grad():
        h = hp.posed(torch.as_tensor(q[None]), torch.as_tensor(batch.root_poses(hand))).float()
        c = contact_values(h, pts, nrm, 2.0)[0]
    return pts, nrm, sharp_lift(c)


def run_piece(name: str, cfg: SearchConfig, hand_name: str, grasps: int, out: Path) -> Path:
    path = out / f"{name}__{hand_name}.json"
    if path.is_file():
        return path
    torch.set_num_threads(1)
    ds = GraspDataset(DATASET)
    hand = load_hand(hand_name)
    exact = SearchConfig()
    records, timing = [], []
    for obj_name in OBJECTS:
        obj = load_object(obj_name)
        rows = ds.load(hand_name, obj_name).iloc[:grasps]
        seeds = [grasp_seed(hand_name, obj_name, r) for r in range(len(rows))]
        probs = [goal_problem(hand, obj, np.asarray(rows.palm_pose.iloc[r]), np.asarray(rows.q.iloc[r]), seeds[r])
                 for r in range(len(rows))]
        sdf = SDFQuery(load_sdf(obj)) if cfg.penetration == "sdf" else None
        hps = [search_hand_points(hand, cfg, s) for s in seeds]
        k = cfg.object_points
        t0 = time.process_time()
        res = search_batch(hps, [p[0][:k] for p in probs], [p[1][:k] for p in probs], [p[2][:k] for p in probs],
                           seeds, cfg, sdf=sdf, record=ITERATIONS)
        cpu = time.process_time() - t0
        timing.append({"object": obj_name, "grasps": len(rows), "iterations": cfg.iterations, "cpu_s": cpu})
        lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
        found = []  # (row, k, p, result)
        for it in ITERATIONS:
            for p in PARTICLES:
                for r, sr in enumerate(res.select(it, p)):
                    found.append((r, it, p, sr))
        q = torch.stack([torch.minimum(torch.maximum(sr.q, lo), hi) for *_, sr in found])
        root_T = torch.stack([sr.root_T for *_, sr in found])
        # the exact upstream energy of each returned grasp (hand points of its own search seed)
        hp_exact = [search_hand_points(hand, exact, s) for s in seeds]
        exact_e = []
        for (r, _, _, _), qi, Ti in zip(found, q, root_T):
            x = torch.zeros(1, 9 + hand.dof)
            x[0, :3] = Ti[:3, 3].float()
            x[0, 3:9] = Ti[:3, :2].T.reshape(6).float()  # rot6d of R: its first two columns
            x[0, 9:] = qi.float()
            with torch.no_grad():
                e = energies(x, hp_exact[r], probs[r][0], probs[r][1], probs[r][2], exact.replace(particles=1))
            exact_e.append((float(e.total), float(e.contact), float(e.penetration)))
        trials = GraspEvaluator(hand, obj).run(q.numpy(), root_T.numpy())
        for (r, it, p, sr), tr, (et, ec, ep) in zip(found, trials, exact_e):
            records.append({"hand": hand_name, "object": obj_name, "row": r, "iterations": it, "particles": p,
                            "success": bool(tr.success), "final_displacement_m": float(tr.final_displacement_m),
                            "penetration_mm": float(tr.penetration_mm), "contact_links": int(tr.contact_links),
                            "energy": sr.energy, "exact_energy": et, "exact_contact": ec, "exact_penetration": ep})
        at_default = sum(x["success"] for x in records
                         if x["object"] == obj_name and x["iterations"] == 100 and x["particles"] == 32)
        print(f"{name} {hand_name} {obj_name}: {cpu:.1f} CPU s for {len(rows)} grasps x {cfg.iterations} iterations; "
              f"success at 100 its / 32 particles: "
              f"{at_default}"
              f"/{len(rows)}", flush=True)
    doc = {"config": name, "search": cfg.to_dict(), "deviations": list(cfg.deviations()), "hand": hand_name,
           "grasps_per_pair": grasps, "objects": list(OBJECTS), "timing": timing, "records": records}
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(path)
    return path


def load(out: Path) -> dict[str, list[dict]]:
    docs: dict[str, list[dict]] = {}
    for f in sorted(out.glob("*__*.json")):
        d = json.loads(f.read_text())
        docs.setdefault(d["config"], []).append(d)
    return docs


def _cpu_per_grasp_iteration(docs: list[dict]) -> float:
    t = [x for d in docs for x in d["timing"]]
    return sum(x["cpu_s"] for x in t) / sum(x["grasps"] * x["iterations"] for x in t)


def table(out: Path) -> str:
    docs = load(out)
    lines = []
    base = {(r["hand"], r["object"], r["row"], r["iterations"], r["particles"]): r
            for d in docs.get("exact", []) for r in d["records"]}
    lines.append("| search | hands | CPU s / grasp (100 its) | success @100 / 32 | mean exact energy | "
                 "E_contact | E_pen | energy - exact (paired) | max depth (sim), median | vs exact: won / lost | "
                 "success @50 | @25 | @10 |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    order = [c for c in CONFIGS if c in docs] + [c for c in docs if c not in CONFIGS]
    for name in order:
        ds = docs[name]
        rec = [r for d in ds for r in d["records"]]
        sel = [r for r in rec if r["iterations"] == 100 and r["particles"] == 32]
        n = len(sel)
        cpu = _cpu_per_grasp_iteration(ds) * 100
        paired = [r["exact_energy"] - base[k]["exact_energy"] for r in sel
                  if (k := (r["hand"], r["object"], r["row"], 100, 32)) in base]
        succ = {it: sum(r["success"] for r in rec if r["iterations"] == it and r["particles"] == 32)
                for it in ITERATIONS}
        both = [(r["success"], base[k]["success"]) for r in sel
                if (k := (r["hand"], r["object"], r["row"], 100, 32)) in base]
        won, lost = sum(a and not b for a, b in both), sum(b and not a for a, b in both)
        mark = f" (default at {fast_search().iterations} its)" if name == DEFAULT else ""
        lines.append(f"| {name}{mark} | {','.join(sorted(d['hand'] for d in ds))} | {cpu:.1f} | {succ[100]}/{n} | "
                     f"{np.mean([r['exact_energy'] for r in sel]):.3f} | "
                     f"{np.mean([r['exact_contact'] for r in sel]):.3f} | "
                     f"{np.mean([r['exact_penetration'] for r in sel]) * 1000:.2f} mm | "
                     f"{(f'{np.mean(paired):+.3f}' if paired else 'n/a')} | "
                     f"{np.median([r['penetration_mm'] for r in sel]):.1f} mm | {won} / {lost} | "
                     f"{succ[50]} | {succ[25]} | {succ[10]} |")
    lines.append("")
    lines.append("Per configuration: success / mean exact energy against iterations (rows) and particles (columns)")
    for name in order:
        rec = [r for d in docs[name] for r in d["records"]]
        lines.append(f"\n{name} (CPU s per grasp and iteration {_cpu_per_grasp_iteration(docs[name]):.3f})")
        lines.append("| iterations | " + " | ".join(f"{p} particles" for p in PARTICLES) + " |")
        lines.append("|---|" + "---|" * len(PARTICLES))
        for it in ITERATIONS:
            cells = []
            for p in PARTICLES:
                s = [r for r in rec if r["iterations"] == it and r["particles"] == p]
                cells.append(f"{sum(r['success'] for r in s)}/{len(s)}, "
                             f"E {np.mean([r['exact_energy'] for r in s]):.3f}")
            lines.append(f"| {it} | " + " | ".join(cells) + " |")
    per_hand = []
    for name in order:
        rec = [r for d in docs[name] for r in d["records"] if r["iterations"] == 100 and r["particles"] == 32]
        per_hand.append(f"| {name} | " + " | ".join(
            f"{sum(r['success'] for r in rec if r['hand'] == h)}/{sum(1 for r in rec if r['hand'] == h)}"
            for h in HANDS) + " |")
    lines += ["", "Success at 100 iterations, 32 particles, per hand", "| search | " + " | ".join(HANDS) + " |",
              "|---|" + "---|" * len(HANDS), *per_hand]
    return "\n".join(lines)


def cost(names: list[str], hand_name: str, grasps: int, obj_name: str = "proc40/cube_medium") -> list[str]:
    """CPU s per grasp of a ``grasps``-grasp batched search of each configuration (its iterations)."""
    torch.set_num_threads(1)
    hand, obj = load_hand(hand_name), load_object(obj_name)
    sdf = SDFQuery(load_sdf(obj))
    seeds = list(range(grasps))
    maps = [sample_object(obj.mesh, GOAL_POINTS, s) for s in seeds]
    goals = [torch.rand(GOAL_POINTS, generator=torch.Generator().manual_seed(s)) for s in seeds]
    out = []
    warm = SearchConfig(particles=2, iterations=2, penetration="sdf")  # one-time costs out of the first figure
    search_batch([search_hand_points(hand, warm, 0)], [maps[0][0]], [maps[0][1]], [goals[0]], [0], warm, sdf=sdf)
    for name in names:
        cfg = fast_search() if name == "fast" else CONFIGS[name]
        k = cfg.object_points
        hps = [search_hand_points(hand, cfg, s) for s in seeds]
        t0 = time.process_time()
        search_batch(hps, [m[0][:k] for m in maps], [m[1][:k] for m in maps], [g[:k] for g in goals], seeds, cfg,
                     sdf=sdf if cfg.penetration == "sdf" else None)
        cpu = (time.process_time() - t0) / grasps
        out.append(f"{name}: {cpu:.2f} CPU s per grasp ({hand_name}, {grasps} grasps per batch, "
                   f"{cfg.iterations} iterations)")
        print(out[-1], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="search, simulate and store the missing pieces")
    r.add_argument("--configs", default=",".join(CONFIGS), help=f"comma list of {', '.join(CONFIGS)}")
    r.add_argument("--hands", default=",".join(HANDS))
    r.add_argument("--grasps", type=int, default=3, help="committed grasps per (hand, object) pair")
    r.add_argument("--out", type=Path, default=ROOT / "runs" / "gendex-search-curve")
    t = sub.add_parser("table", help="print the tables of the stored pieces")
    t.add_argument("--out", type=Path, default=ROOT / "runs" / "gendex-search-curve")
    c = sub.add_parser("cost", help="CPU s per grasp of each configuration's search on one hand")
    c.add_argument("--configs", default="exact,n512,n512_sdf,n512_sdf_r2,n512_sdf_r4,fast")
    c.add_argument("--hand", default="allegro_wo_f2")
    c.add_argument("--grasps", type=int, default=1)
    args = ap.parse_args()
    if args.cmd == "cost":
        cost(args.configs.split(","), args.hand, args.grasps)
        return
    if args.cmd == "run":
        for name in args.configs.split(","):
            for hand in args.hands.split(","):
                run_piece(name, CONFIGS[name], hand, args.grasps, args.out)
    print(table(args.out))


if __name__ == "__main__":
    main()
