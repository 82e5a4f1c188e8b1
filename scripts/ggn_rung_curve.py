#!/usr/bin/env python
"""A fitting rung's learning curve (issue 35): success on the rung's fixed pairs against the
training step, one line per hand, with Wilson intervals.

A rung's run is longer than a session, so its curve is built a point at a time: each call adds
the benchmark runs of one evaluated model (the step is read from the checkpoint), keeps one row
per (step, hand, seed) in a committed CSV and redraws the plot next to it.

    python scripts/ggn_rung_curve.py --csv results/graspgraphnet-ladder/rung-b.csv \\
        --checkpoint runs/rung-b/model.pt \\
        --runs runs/rung-b-eval-barrett-s0,runs/rung-b-eval-allegro-s0,runs/rung-b-eval-shadow-s0
    python scripts/ggn_rung_curve.py --csv results/graspgraphnet-ladder/rung-b.csv  # redraw only
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ggn_bench.errors import GGNError  # noqa: E402
from ggn_bench.figures import save_png  # noqa: E402
from ggn_bench.stats import wilson_interval  # noqa: E402
from ggn_bench.store import find_run, load_meta, read_chunks  # noqa: E402

COLUMNS = ["step", "hand", "seed", "successes", "trials", "objects", "run"]


def checkpoint_step(path: Path) -> int:
    from ggn_bench.training.checkpoint_io import torch_load  # weights only: runs no code from the file

    try:
        doc = torch_load(path, "GraspGraphNet")
    except GGNError as exc:
        raise SystemExit(str(exc)) from None
    if not isinstance(doc, dict) or "step" not in doc:
        raise SystemExit(f"{path}: not a GraspGraphNet checkpoint with a training step")
    return int(doc["step"])


def rows_of(run: str, step: int) -> list[dict]:
    run_dir = find_run(Path(run))
    df, seed = read_chunks(run_dir), load_meta(run_dir).seed  # the run's seed (rows hold each pair's)
    if df.empty:
        raise SystemExit(f"{run}: no trials")
    return [{"step": step, "hand": hand, "seed": seed, "successes": int(g["success"].sum()), "trials": len(g),
             "objects": g["object"].nunique(), "run": run} for hand, g in df.groupby("hand")]


def plot(curve: pd.DataFrame, out_png: Path, target: float | None) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.8))
    ax = fig.add_subplot()
    pooled = curve.groupby(["hand", "step"], as_index=False)[["successes", "trials"]].sum()
    for hand, g in pooled.groupby("hand"):
        g = g.sort_values("step")
        rate = 100 * g["successes"] / g["trials"]
        lo, hi = zip(*(wilson_interval(int(k), int(n)) for k, n in zip(g["successes"], g["trials"])))
        ax.errorbar(g["step"], rate, yerr=[rate - 100 * pd.Series(lo, index=g.index),
                                           100 * pd.Series(hi, index=g.index) - rate],
                    marker="o", capsize=3, label=hand)
    if target is not None:
        ax.axhline(100 * target, color="grey", linestyle="--", linewidth=1, label=f"target {100 * target:.0f} %")
    ax.set_xlabel("training step")
    ax.set_ylabel("success on the rung's pairs (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    save_png(fig, out_png, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", type=Path, required=True, help="the curve (created if missing); the plot goes beside it")
    ap.add_argument("--checkpoint", type=Path, help="the evaluated model (its step is the point's x)")
    ap.add_argument("--runs", default="", help="comma list of benchmark runs of that model")
    ap.add_argument("--target", type=float, default=0.8, help="the rung's target success, drawn as a line")
    args = ap.parse_args(argv)

    curve = pd.read_csv(args.csv) if args.csv.exists() else pd.DataFrame(columns=COLUMNS)
    runs = [r for r in args.runs.split(",") if r]
    if runs:
        if args.checkpoint is None:
            ap.error("--runs needs --checkpoint (the step of the evaluated model)")
        step = checkpoint_step(args.checkpoint)
        new = pd.DataFrame([row for run in runs for row in rows_of(run, step)], columns=COLUMNS)
        keys = ["step", "hand", "seed"]  # a point evaluated again replaces the old one
        curve = (pd.concat([curve, new]).drop_duplicates(keys, keep="last")
                 .sort_values(keys).reset_index(drop=True))
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.csv.with_suffix(".csv.tmp")
        curve.to_csv(tmp, index=False)
        tmp.replace(args.csv)
    if curve.empty:
        raise SystemExit(f"{args.csv}: no points yet (give --checkpoint and --runs)")
    plot(curve, args.csv.with_suffix(".png"), args.target)
    table = curve.groupby(["step", "hand"])[["successes", "trials"]].sum()
    table["success %"] = (100 * table["successes"] / table["trials"]).round(1)
    print(table.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
