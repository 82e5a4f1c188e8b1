#!/usr/bin/env python
"""The grasps of a pair that hold with a margin: replayed with small errors, kept if they hold in all.

The precision map (docs/graspgraphnet.md) says a synthesized grasp is often a knife edge: a 1 mm
palm shift already loses 12-18 % of those that hold exactly, because synthesis keeps a grasp
that holds once, at its exact bits. A model that lands within millimetres of its training grasps
then inherits that fragility. This script replays every committed grasp of the given pairs
``--draws`` times with an error of the given sizes at once (palm translation, palm rotation,
every joint; a new random direction per draw: the run's seed), in the default protocol, and
writes the pairs again with only the grasps that held in every draw (Parquet, the columns of
the committed shards, under --runs/grasps, for training), plus what each grasp did in each draw
(``robust.parquet``, a few bytes a grasp) and the counts (``robust.json``) to --out, which is
meant to be committed. Each draw is an ordinary resumable run under --runs.

    python scripts/measurements/robust_subset.py --hand allegro --objects cmap/contactdb+flashlight,... \\
        --translate-mm 3 --rotate-deg 3 --joint-rad 0.03 --draws 3 \\
        --runs runs/robust-rung-a --out results/precision-map/robust-rung-a

With ``--from-table DIR`` (a committed --out) no replay runs: the kept grasps are written again
under --runs/grasps from that table and the committed set, so a fine-tune on them can be
repeated on any machine (PhysX outcomes differ between machines; the table is what was measured).

    python scripts/measurements/robust_subset.py --hand allegro --objects ... \\
        --from-table results/precision-map/robust-rung-a-10mm --runs runs/robust-10mm
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.store import find_run, read_chunks  # noqa: E402


def write_kept(shards: dict, robust: pd.Series, runs: Path, hand: str, table: pd.DataFrame) -> dict:
    """Write each pair's grasps that held in every draw under ``runs/grasps`` and count them."""
    counts = {}
    for obj, shard in shards.items():
        keep = robust.loc[obj].reindex(range(len(shard)), fill_value=False).to_numpy()  # beyond `grasps`: dropped
        dest = runs / "grasps" / hand / f"{obj.replace('/', '~')}.parquet"
        dest.parent.mkdir(parents=True, exist_ok=True)
        shard[keep].reset_index(drop=True).to_parquet(dest, index=False, compression="zstd")
        counts[obj] = {"grasps": len(shard), "robust": int(keep.sum()),
                       "held_per_draw": [int(table.loc[obj][c].sum()) for c in table.columns]}
        print(f"{obj:40s} {int(keep.sum()):4d} of {len(shard)} hold in all {len(table.columns)} draws")
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "datasets" / "v3")
    ap.add_argument("--hand", required=True)
    ap.add_argument("--objects", required=True, help="comma-separated object names")
    ap.add_argument("--translate-mm", type=float, default=2.0)
    ap.add_argument("--rotate-deg", type=float, default=2.0)
    ap.add_argument("--joint-rad", type=float, default=0.03)
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--runs", type=Path, required=True, help="the replay runs and the kept grasps")
    ap.add_argument("--out", type=Path, help="robust.json and robust.parquet (required unless --from-table)")
    ap.add_argument("--from-table", type=Path, help="a committed --out: write its kept grasps, replay nothing")
    args = ap.parse_args()
    if (args.out is None) == (args.from_table is None):
        ap.error("give exactly one of --out and --from-table")
    ds = GraspDataset(args.set)
    objects = args.objects.split(",")
    shards = {o: ds.load(args.hand, o) for o in objects}
    grasps = min(len(s) for s in shards.values())
    if args.from_table is not None:
        table = pd.read_parquet(args.from_table / "robust.parquet")
        table = table[table["hand"] == args.hand].drop(columns="hand").set_index(["object", "grasp_index"])
        missing = sorted(set(objects) - set(table.index.get_level_values("object")))
        if missing:
            sys.exit(f"{args.from_table / 'robust.parquet'}: no {args.hand} rows for {', '.join(missing)}")
        counts = write_kept(shards, table.all(axis=1), args.runs, args.hand, table)
        print(f"kept {sum(c['robust'] for c in counts.values())} of "
              f"{sum(c['grasps'] for c in counts.values())} (from {args.from_table})")
        return
    path = args.set / "grasps" / args.hand
    held = []
    for draw in range(1, args.draws + 1):
        out = args.runs / "runs" / f"draw{draw}"
        cmd = ["ggn-bench", "run", "--method", "replay", "--opt", f"path={path}",
               "--opt", f"translate_mm={args.translate_mm}", "--opt", f"rotate_deg={args.rotate_deg}",
               "--opt", f"joint_rad={args.joint_rad}", "--hand", args.hand, "--objects", args.objects,
               "--grasps", str(grasps), "--seed", str(draw), "--workers", str(args.workers), "--out", str(out)]
        print("+", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        rows = read_chunks(find_run(out))[["object", "grasp_index", "success"]]
        held.append(rows.set_index(["object", "grasp_index"])["success"].rename(f"draw{draw}"))
    table = pd.concat(held, axis=1)
    counts = write_kept(shards, table.all(axis=1), args.runs, args.hand, table)
    doc = {"command": "python scripts/measurements/robust_subset.py " + " ".join(sys.argv[1:]),
           "hand": args.hand, "translate_mm": args.translate_mm, "rotate_deg": args.rotate_deg,
           "joint_rad": args.joint_rad, "draws": args.draws, "pairs": counts}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "robust.json").write_text(json.dumps(doc, indent=1) + "\n")
    table.reset_index().assign(hand=args.hand).to_parquet(args.out / "robust.parquet", index=False,
                                                          compression="zstd")
    total = sum(c["robust"] for c in counts.values())
    print(f"kept {total} of {sum(c['grasps'] for c in counts.values())}; {args.out / 'robust.json'}")


if __name__ == "__main__":
    main()
