#!/usr/bin/env python
"""Do the committed grasps still hold? A stratified replay of the training set (issue 32).

For every hand of the set, ``--objects-per-hand`` objects are drawn at random (seeded) among its
pairs with at least ``--grasps`` grasps, and the first ``--grasps`` grasps of each are replayed
from the committed bytes in the default protocol (method ``replay``, an ordinary resumable run
under --runs). The result is counted per hand and by where a pair was made: by this project's
synthesis sessions, or merged from ``shared/data/grasps/v3-part`` (made elsewhere, from commit
525ca90; docs/data.md says why those replay a few per cent lower). The table goes to the
terminal and, with every trial's outcome, to --out (a small JSON, committed beside stats.json).

    python scripts/replay_sample.py --objects-per-hand 25 --grasps 7
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.stats import wilson_interval  # noqa: E402
from ggn_bench.store import find_run, read_chunks  # noqa: E402


def merged_pairs(shared: Path) -> set[tuple[str, str]]:
    """(hand, object) of the pairs that came from v3-part (empty when the folder is absent)."""
    manifest = shared / "grasps" / "v3-part" / "manifest.json"
    if not manifest.is_file():
        return set()
    return {(p["hand"], p["object"]) for p in json.loads(manifest.read_text())["pairs"].values()}  # format 1


def sample(ds: GraspDataset, hand: str, count: int, grasps: int, seed: int) -> list[str]:
    """``count`` objects of ``hand`` with at least ``grasps`` grasps, drawn without replacement."""
    names = sorted(f["object"] for f in ds.manifest()["files"].values() if f["hand"] == hand and f["rows"] >= grasps)
    if len(names) < count:
        raise SystemExit(f"{hand}: only {len(names)} pairs have >= {grasps} grasps (asked for {count})")
    rng = np.random.default_rng([seed, sum(hand.encode())])
    return sorted(rng.choice(names, size=count, replace=False).tolist())


def replay(ds_dir: Path, hand: str, objects: list[str], args) -> pd.DataFrame:
    out = args.runs / hand
    cmd = ["ggn-bench", "run", "--method", "replay", "--opt", f"path={ds_dir / 'grasps' / hand}", "--hand", hand,
           "--objects", ",".join(objects), "--grasps", str(args.grasps), "--seed", "0",
           "--workers", str(args.workers), "--out", str(out)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return read_chunks(find_run(out))


def row(label: str, rows: pd.DataFrame) -> dict:
    k, n = int(rows["success"].sum()), len(rows)
    low, high = wilson_interval(k, n)
    return {"group": label, "held": k, "of": n, "rate": k / n if n else float("nan"), "low": low, "high": high,
            "objects": int(rows["object"].nunique())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "datasets" / "v3")
    ap.add_argument("--objects-per-hand", type=int, default=25)
    ap.add_argument("--grasps", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    shared = os.environ.get("GGN_SHARED_DATA", ROOT.parent / "shared" / "data")
    ap.add_argument("--shared", type=Path, default=Path(shared))
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "replay-sample")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "training-set" / "v3" / "replay.json")
    args = ap.parse_args()
    ds = GraspDataset(args.set)
    merged = merged_pairs(args.shared)
    frames = []
    for hand in sorted({f["hand"] for f in ds.manifest()["files"].values()}):
        rows = replay(args.set, hand, sample(ds, hand, args.objects_per_hand, args.grasps, args.seed), args)
        rows["hand"] = hand
        frames.append(rows)
    trials = pd.concat(frames, ignore_index=True)
    trials["made"] = ["elsewhere (v3-part)" if (h, o) in merged else "here (project sessions)"
                      for h, o in zip(trials["hand"], trials["object"])]
    table = [row(h, r) for h, r in trials.groupby("hand")]
    table += [row(m, r) for m, r in trials.groupby("made")]
    table.append(row("all", trials))
    print(f"\n{'group':26s} {'held':>9s} {'rate':>7s}  95 % Wilson       objects")
    for t in table:
        print(f"{t['group']:26s} {t['held']:4d}/{t['of']:<4d} {100 * t['rate']:6.1f}%  "
              f"[{100 * t['low']:.1f}, {100 * t['high']:.1f}]  {t['objects']:4d}")
    failed = trials.loc[~trials["success"], ["hand", "object", "grasp_index", "made"]]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"command": "python scripts/replay_sample.py " + " ".join(sys.argv[1:]), "set": str(args.set.name),
           "objects_per_hand": args.objects_per_hand, "grasps": args.grasps, "seed": args.seed,
           "table": table, "failed": failed.to_dict(orient="records"),
           "pairs": sorted({f"{h}:{o}" for h, o in zip(trials["hand"], trials["object"])})}
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(args.out)
    print(f"\nwritten {args.out}")


if __name__ == "__main__":
    main()
