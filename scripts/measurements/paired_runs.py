#!/usr/bin/env python
"""Two models on the same pairs: each hand's success and the paired difference, B minus A.

A lever of the fitting ladder (issue 35) is judged by evaluating the model before and after it
on the same objects, grasps per object and seeds. The report pairs a method's variants with its
default-options run; two checkpoints of one method are neither, so this script pairs them: the
difference of each hand's success with a bootstrap over objects resampled jointly for both sides
(``ggn_bench.stats.bootstrap_difference_interval``), and the mean over hands the same way.

    python scripts/measurements/paired_runs.py \\
        --a runs/rung-b-eval-barrett-s0,runs/rung-b-eval-allegro-s0,runs/rung-b-eval-shadow-s0 \\
        --b runs/rung-b-margin-eval-barrett-s0,runs/rung-b-margin-eval-allegro-s0,runs/rung-b-margin-eval-shadow-s0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ggn_bench.stats import bootstrap_difference_interval, wilson_interval  # noqa: E402
from ggn_bench.store import find_run, read_chunks  # noqa: E402


def trials(runs: str, grasps: int | None = None) -> pd.DataFrame:
    """Every trial of the comma-separated runs (a failure counts as one), one row each;
    ``grasps``: only the first that many of each pair (a run of 10 grasps a pair against one of 3:
    a method draws grasp i of a pair the same way whatever the count)."""
    frames = [read_chunks(find_run(Path(p)))[["hand", "object", "grasp_index", "success", "failure"]]
              .assign(seed=i) for i, p in enumerate(runs.split(","))]
    df = pd.concat(frames, ignore_index=True)
    if grasps is not None:
        df = df[df["grasp_index"] < grasps]
    df["ok"] = df["success"].fillna(False).astype(bool) & df["failure"].isna()
    return df


def counts(df: pd.DataFrame, objects: list[str], hands: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(successes, trials) as (objects, hands) arrays."""
    g = df.groupby(["object", "hand"])["ok"].agg(["sum", "count"])
    k = g["sum"].unstack("hand").reindex(index=objects, columns=hands).fillna(0).to_numpy(int)
    n = g["count"].unstack("hand").reindex(index=objects, columns=hands).fillna(0).to_numpy(int)
    return k, n


def compare(a: pd.DataFrame, b: pd.DataFrame, n_boot: int = 4000) -> pd.DataFrame:
    """One row per hand and one for the mean over hands: A's and B's success and B - A."""
    def pairs_of(df: pd.DataFrame) -> set[tuple[str, str]]:
        return set(map(tuple, df[["hand", "object"]].to_numpy()))

    pairs = sorted(pairs_of(a) & pairs_of(b))
    if not pairs:
        raise SystemExit("paired_runs.py: the two sides share no (hand, object) pair")
    hands = sorted({h for h, _ in pairs})
    objects = sorted({o for _, o in pairs})
    ka, na = counts(a[a.set_index(["hand", "object"]).index.isin(pairs)], objects, hands)
    kb, nb = counts(b[b.set_index(["hand", "object"]).index.isin(pairs)], objects, hands)
    rows = []
    for j, hand in enumerate([*hands, "mean"]):
        cols = slice(None) if hand == "mean" else slice(j, j + 1)
        est, (lo, hi) = bootstrap_difference_interval((ka[:, cols], na[:, cols]), (kb[:, cols], nb[:, cols]),
                                                      n_boot=n_boot)
        row = {"hand": hand, "difference": 100 * est, "lo": 100 * lo, "hi": 100 * hi}
        for side, k, n in (("a", ka, na), ("b", kb, nb)):
            if hand == "mean":
                row[side] = 100 * float(np.mean(k.sum(0) / np.maximum(n.sum(0), 1)))
                row[f"{side}_trials"] = int(n.sum())
            else:
                s, t = int(k[:, j].sum()), int(n[:, j].sum())
                w = wilson_interval(s, t)
                row[side] = 100 * s / t
                row[f"{side}_ci"] = f"[{100 * w[0]:.1f}, {100 * w[1]:.1f}]"
                row[f"{side}_trials"] = t
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--a", required=True, help="the reference's runs, comma-separated")
    ap.add_argument("--b", required=True, help="the variant's runs, comma-separated")
    ap.add_argument("--grasps", type=int, help="only the first GRASPS grasps of each pair, on both sides")
    ap.add_argument("--boot", type=int, default=4000)
    args = ap.parse_args(argv)
    table = compare(trials(args.a, args.grasps), trials(args.b, args.grasps), args.boot)
    print("| hand | A | B | B - A (paired, 95 %) |\n|---|---|---|---|")
    for r in table.itertuples():
        a = f"{r.a:.1f} %" + ("" if r.hand == "mean" else f" {r.a_ci}")
        b = f"{r.b:.1f} %" + ("" if r.hand == "mean" else f" {r.b_ci}")
        print(f"| {r.hand} | {a} | {b} | {r.difference:+.1f} [{r.lo:+.1f}, {r.hi:+.1f}] |")
    print(f"\n{table['a_trials'].iloc[-1]} and {table['b_trials'].iloc[-1]} trials; objects resampled jointly "
          f"(B = {args.boot})")


if __name__ == "__main__":
    main()
