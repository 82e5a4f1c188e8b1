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
meant to be committed. Each draw is an ordinary resumable run under --runs, and the table is
written again after every --batch pairs: a later call (a fresh clone, the next session) skips the
pairs the committed table already has, so a set too large for one sitting is measured in
stretches (one table holds one margin; another margin needs another --out).

    python scripts/robust_subset.py --hand allegro --objects cmap/contactdb+flashlight,... \\
        --translate-mm 3 --rotate-deg 3 --joint-rad 0.03 --draws 3 \\
        --runs runs/robust-rung-a --out results/precision-map/robust-rung-a

With ``--from-table DIR`` (a committed --out) no replay runs: the kept grasps are written again
under --runs/grasps from that table and the committed set, so a fine-tune on them can be
repeated on any machine (PhysX outcomes differ between machines; the table is what was measured).

    python scripts/robust_subset.py --hand allegro --objects ... \\
        --from-table results/precision-map/robust-rung-a-10mm --runs runs/robust-10mm
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.objects.sets import resolve_object_set  # noqa: E402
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


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "datasets" / "v3")
    ap.add_argument("--hand", required=True)
    ap.add_argument("--objects", required=True, help="object names or sets, comma-separated (cmap-train,gso-train:54)")
    ap.add_argument("--translate-mm", type=float, default=2.0)
    ap.add_argument("--rotate-deg", type=float, default=2.0)
    ap.add_argument("--joint-rad", type=float, default=0.03)
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=10, help="pairs replayed before the table is written again")
    ap.add_argument("--runs", type=Path, required=True, help="the replay runs and the kept grasps")
    ap.add_argument("--out", type=Path, help="robust.json and robust.parquet (required unless --from-table)")
    ap.add_argument("--from-table", type=Path, help="a committed --out: write its kept grasps, replay nothing")
    args = ap.parse_args(argv)
    command = "python scripts/robust_subset.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if (args.out is None) == (args.from_table is None):
        ap.error("give exactly one of --out and --from-table")
    ds = GraspDataset(args.set)
    objects = resolve_object_set(args.objects)
    shards = {o: shard for o in objects if len(shard := ds.load(args.hand, o))}  # an empty pair has nothing to keep
    if args.from_table is not None:
        table = pd.read_parquet(args.from_table / "robust.parquet")
        table = table[table["hand"] == args.hand].drop(columns="hand").set_index(["object", "grasp_index"])
        missing = sorted(set(shards) - set(table.index.get_level_values("object")))
        if missing:
            sys.exit(f"{args.from_table / 'robust.parquet'}: no {args.hand} rows for {', '.join(missing)}")
        counts = write_kept(shards, table.all(axis=1), args.runs, args.hand, table)
        print(f"kept {sum(c['robust'] for c in counts.values())} of "
              f"{sum(c['grasps'] for c in counts.values())} (from {args.from_table})")
        return
    margin = {"translate_mm": args.translate_mm, "rotate_deg": args.rotate_deg, "joint_rad": args.joint_rad,
              "draws": args.draws}
    table, doc = committed_table(args.out, args.hand, margin)
    todo = [o for o in shards if o not in set(table.index.get_level_values("object"))]
    if skipped := len(objects) - len(todo):
        print(f"{skipped} of {len(objects)} pairs are in {args.out / 'robust.parquet'} already (or empty)")
    # pairs of one grasp count replay as one run per draw (a run asks every pair for as many grasps;
    # replay refuses a pair with fewer), --batch pairs at a time, and the table is rewritten after
    # each batch: an interrupted call loses at most one batch, and the committed table resumes it
    for n, batch in batches(todo, {o: len(shards[o]) for o in todo}, args.batch):
        held = [replay_draw(args, batch, n, draw) for draw in range(1, args.draws + 1)]
        measured = pd.concat(held, axis=1)
        table = (pd.concat([table, measured]) if len(table) else measured).sort_index()
        write_table(args.out, args.hand, table, {**doc, **margin, "hand": args.hand,
                    "command": command})
    done = [o for o in shards if o in set(table.index.get_level_values("object"))]
    counts = write_kept({o: shards[o] for o in done}, table.all(axis=1), args.runs, args.hand, table)
    write_table(args.out, args.hand, table, {**doc, **margin, "hand": args.hand, "pairs": counts,
                "command": command})
    total = sum(c["robust"] for c in counts.values())
    print(f"kept {total} of {sum(c['grasps'] for c in counts.values())}; {args.out / 'robust.json'}")


def replay_draw(args, batch: list[str], n: int, draw: int) -> pd.Series:
    """One draw of the margin over ``batch`` (n grasps a pair): did each grasp hold? A resumable
    run under --runs, seeded by the draw (a new random direction per grasp and draw)."""
    out = args.runs / "runs" / f"draw{draw}-n{n}"
    cmd = ["ggn-bench", "run", "--method", "replay", "--opt", f"path={args.set / 'grasps' / args.hand}",
           "--opt", f"translate_mm={args.translate_mm}", "--opt", f"rotate_deg={args.rotate_deg}",
           "--opt", f"joint_rad={args.joint_rad}", "--hand", args.hand, "--objects", ",".join(batch),
           "--grasps", str(n), "--seed", str(draw), "--workers", str(args.workers), "--out", str(out)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    rows = read_chunks(find_run(out))[["object", "grasp_index", "success"]]
    rows = rows[rows["object"].isin(batch)]
    return rows.set_index(["object", "grasp_index"])["success"].rename(f"draw{draw}")


def batches(objects: list[str], sizes: dict[str, int], batch: int) -> list[tuple[int, list[str]]]:
    """The pairs to replay, grouped by their grasp count (most first) and cut into ``batch``es."""
    out = []
    for n in sorted(set(sizes.values()), reverse=True):
        same = [o for o in objects if sizes[o] == n]
        out += [(n, same[i:i + batch]) for i in range(0, len(same), batch)]
    return out


def committed_table(out: Path, hand: str, margin: dict) -> tuple[pd.DataFrame, dict]:
    """The draws measured so far for ``hand`` (an empty table for a new --out), refusing a table
    measured with another margin: one table holds one margin."""
    file, meta = out / "robust.parquet", out / "robust.json"
    if not file.is_file():
        return pd.DataFrame(columns=[f"draw{d}" for d in range(1, margin["draws"] + 1)],
                            index=pd.MultiIndex.from_tuples([], names=["object", "grasp_index"]), dtype=bool), {}
    doc = json.loads(meta.read_text()) if meta.is_file() else {}
    if (other := {k: doc.get(k) for k in margin}) != margin or doc.get("hand", hand) != hand:
        sys.exit(f"{meta}: measured with {other} for {doc.get('hand')}, not {margin} for {hand}: "
                 "give another --out")
    table = pd.read_parquet(file)
    table = table[table["hand"] == hand].drop(columns="hand").set_index(["object", "grasp_index"])
    return table, {k: v for k, v in doc.items() if k not in ("pairs", "command")}


def write_table(out: Path, hand: str, table: pd.DataFrame, doc: dict) -> None:
    """robust.parquet and robust.json, each replaced whole (never left half written)."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "robust.parquet.tmp"
    table.reset_index().assign(hand=hand).to_parquet(tmp, index=False, compression="zstd")
    tmp.replace(out / "robust.parquet")
    (out / "robust.json.tmp").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "robust.json.tmp").replace(out / "robust.json")

if __name__ == "__main__":
    main()
