#!/usr/bin/env python
"""How precise must a grasp be to hold? The precision map of issue 35 (docs/graspgraphnet.md).

Committed training grasps (datasets/v3) are replayed in the default protocol with errors of a
fixed size in random directions, one kind at a time: the palm moved by 1-10 mm, turned by
1-10 degrees about its own origin, every joint moved by 0.02-0.2 rad. Then GraspGraphNet's own
errors are measured against the nearest training grasp of the same pair (mean distance of the
hand's surface points) on those same objects and drawn onto the training grasps, whole and part
by part, to say which error costs the most. Success is counted among the grasps whose exact
replay holds, so a grasp that does not replay on this machine is not charged to the error.

Every condition is an ordinary resumable run (method ``replay`` with its perturbation options,
under --runs). What each trial gave is kept in --out/trials.parquet (committed: a few bytes per
trial, where a run folder takes 19 KB per pair), and a condition found there is not run again:
rerun the same command to continue, on a fresh clone too. The tables, the error table and the plot go
to --out (results/precision-map/ by default).

    python scripts/precision_map.py --hands barrett,allegro,shadow,leap --objects-per-hand 30 --grasps 10 \
        --ggn-opt allow_unseen_hands=true   # the shipped model has not seen LEAP: its errors there are zero-shot
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ggn_bench.data.format import GraspDataset  # noqa: E402
from ggn_bench.generators.perturb import grasp_errors, nearest_references  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.stats import wilson_interval  # noqa: E402
from ggn_bench.store import find_runs, load_meta, read_chunks  # noqa: E402

SWEEPS = {  # kind -> (option, sizes, unit)
    "translation": ("translate_mm", (1, 2, 5, 10), "mm"),
    "rotation": ("rotate_deg", (1, 2, 5, 10), "deg"),
    "joints": ("joint_rad", (0.02, 0.05, 0.1, 0.2), "rad"),
}
GGN_PARTS = {"all": "trq", "translation": "t", "rotation": "r", "joints": "q"}


def choose_objects(ds: GraspDataset, hand: str, count: int, grasps: int) -> list[str]:
    """The first ``count`` objects (sorted) with at least ``grasps`` committed grasps of ``hand``."""
    files = [f for f in ds.manifest()["files"].values() if f["hand"] == hand and f["rows"] >= grasps]
    return sorted(f["object"] for f in files)[:count]


KEPT = ["object", "grasp_index", "success", "final_displacement_m", "penetration_mm", "stopped_at_step"]
GRASPS = ["palm_pose", "q"]  # kept for the model's own grasps only: their errors are measured


class Trials:
    """The trials of every (hand, condition) so far, in one small committed table."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.table = pd.read_parquet(path) if path.is_file() else pd.DataFrame(columns=["hand", "condition", *KEPT])

    def get(self, hand: str, condition: str, expected: int) -> pd.DataFrame | None:
        rows = self.table[(self.table["hand"] == hand) & (self.table["condition"] == condition)]
        if len(rows) != expected:
            return None
        return rows.drop(columns=["hand", "condition"]).dropna(axis=1, how="all").reset_index(drop=True)

    def put(self, hand: str, condition: str, rows: pd.DataFrame, with_grasps: bool) -> None:
        keep = ~((self.table["hand"] == hand) & (self.table["condition"] == condition))
        new = rows[KEPT + GRASPS if with_grasps else KEPT].assign(hand=hand, condition=condition)
        self.table = pd.concat([self.table[keep], new], ignore_index=True) if keep.any() else new
        tmp = self.path.with_suffix(".tmp")
        self.table.to_parquet(tmp, index=False, compression="zstd")
        tmp.replace(self.path)


def condition_run(out: Path, method: str, seed: int, grasps: int, options: dict[str, object]) -> Path | None:
    """The run under a condition's folder made with these options, or None. A folder can also
    keep runs of an earlier call under other options (a model since retrained, a typo fixed);
    those are left alone, not read. Options compare as text, since ``--opt`` parses its values
    (``true`` is read back as True)."""
    def text(opts: dict[str, object]) -> dict[str, str]:
        return {k: str(v).lower() for k, v in opts.items()}

    if not out.is_dir():
        return None
    for path in find_runs([out]):
        meta = load_meta(path)
        if (meta.method, meta.seed, meta.grasps) == (method, seed, grasps) and text(meta.options) == text(options):
            return path
    return None


def run(method: str, hand: str, objects: list[str], condition: str, args, options: dict[str, object],
        trials: Trials) -> pd.DataFrame:
    """One condition's trial rows: from the committed table, else from a resumable ``ggn-bench run``."""
    if (done := trials.get(hand, condition, len(objects) * args.grasps)) is not None:  # committed
        return done
    out = args.runs / hand / condition
    expected = len(objects) * args.grasps
    if (earlier := condition_run(out, method, args.seed, args.grasps, options)) is not None:  # an earlier call's
        rows = read_chunks(earlier)
        if len(rows) == expected:
            trials.put(hand, condition, rows, with_grasps=method != "replay")
            return rows
    cmd = ["ggn-bench", "run", "--method", method, "--hand", hand, "--objects", ",".join(objects),
           "--grasps", str(args.grasps), "--seed", str(args.seed), "--workers", str(args.workers), "--out", str(out)]
    for key, value in options.items():
        cmd += ["--opt", f"{key}={value}"]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    if (made := condition_run(out, method, args.seed, args.grasps, options)) is None:
        raise SystemExit(f"precision_map.py: {out}: ggn-bench run left no run of {method} with {options}")
    rows = read_chunks(made)
    trials.put(hand, condition, rows, with_grasps=method != "replay")
    return rows


def measured_errors(ds: GraspDataset, hand_name: str, generated: pd.DataFrame) -> pd.DataFrame:
    """Each generated grasp's error against the nearest committed grasp of its pair."""
    hand = load_hand(hand_name)
    frames = []
    for obj, rows in generated.groupby("object"):
        ref = ds.load(hand_name, obj)
        ref_pose, ref_q = np.stack(ref["palm_pose"].map(np.asarray)), np.stack(ref["q"].map(np.asarray))
        pose, q = np.stack(rows["palm_pose"].map(np.asarray)), np.stack(rows["q"].map(np.asarray))
        keep = np.isfinite(pose).all(axis=1) & np.isfinite(q).all(axis=1)
        pose, q = pose[keep], q[keep]
        idx, dist = nearest_references(hand, pose, q, ref_pose, ref_q)
        err = grasp_errors(pose, q, ref_pose[idx], ref_q[idx]).to_frame(hand_name)
        err["object"], err["surface_mm"] = obj, dist * 1000
        err["success"] = rows["success"].to_numpy()[keep]
        frames.append(err)
    return pd.concat(frames, ignore_index=True)


def error_sizes(err: pd.DataFrame) -> pd.DataFrame:
    dt = np.stack(err["dt"].map(np.asarray))
    dR = np.stack(err["dR"].map(np.asarray)).reshape(-1, 3, 3)
    dq = np.stack(err["dq"].map(np.asarray))
    angle = np.degrees(np.arccos(np.clip((np.trace(dR, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    return pd.DataFrame({"translation_mm": np.linalg.norm(dt, axis=1) * 1000, "rotation_deg": angle,
                         "joint_rms_rad": np.sqrt((dq ** 2).mean(axis=1)), "joint_max_rad": np.abs(dq).max(axis=1),
                         "surface_mm": err["surface_mm"].to_numpy()})


def held_among(rows: pd.DataFrame, base: pd.DataFrame) -> dict[str, float]:
    """Success of a condition among the grasps whose exact replay holds."""
    ok = base.loc[base["success"], ["object", "grasp_index"]]
    sel = rows.merge(ok, on=["object", "grasp_index"])
    k, n = int(sel["success"].sum()), len(sel)
    low, high = wilson_interval(k, n)
    return {"held": k, "of": n, "rate": k / n if n else float("nan"), "low": low, "high": high}


def plot(table: pd.DataFrame, ggn: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, (kind, (_, sizes, unit)) in zip(axes, SWEEPS.items()):
        right = 1.3 * sizes[-1]
        for hand, rows in table[table["kind"] == kind].groupby("hand"):
            rows = pd.concat([table[(table["hand"] == hand) & (table["kind"] == "exact")], rows])
            x = [0.0, *sizes]
            line, = ax.plot(x, rows["rate"] * 100, marker="o", label=hand)
            ax.fill_between(x, rows["low"] * 100, rows["high"] * 100, color=line.get_color(), alpha=0.15)
            col = {"translation": "translation_mm", "rotation": "rotation_deg", "joints": "joint_rms_rad"}[kind]
            if len(g := ggn[ggn["hand"] == hand]):
                ax.axvline(float(g[col].median()), color=line.get_color(), ls=":", lw=1)
                right = max(right, 1.3 * float(g[col].median()))
        ax.set_xlabel(f"{kind} error ({unit})")
        ax.set_xscale("symlog", linthresh=sizes[0])
        ax.set_xlim(0, right)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("still held (% of grasps whose replay holds)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Precision a grasp needs (dotted: GraspGraphNet's median error)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "datasets" / "v3")
    ap.add_argument("--hands", default="barrett,allegro,shadow")
    ap.add_argument("--objects-per-hand", type=int, default=30)
    ap.add_argument("--grasps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--checkpoint", default=None,
                    help="GraspGraphNet checkpoint whose errors are measured (default: shipped)")
    ap.add_argument("--ggn-objects", default=None,
                    help="measure the model's errors on these objects only (its training objects), comma-separated")
    ap.add_argument("--label", default="shipped", help="name of that model in the tables")
    ap.add_argument("--ggn-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="a GraspGraphNet option for its generation run (repeatable), e.g. "
                         "allow_unseen_hands=true for a hand the model was not trained on (LEAP, zero-shot)")
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "precision")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "precision-map")
    args = ap.parse_args()
    ds = GraspDataset(args.set)
    args.out.mkdir(parents=True, exist_ok=True)
    trials = Trials(args.out / "trials.parquet")
    table, errs, sizes_rows = [], [], []
    for hand in args.hands.split(","):
        objects = choose_objects(ds, hand, args.objects_per_hand, args.grasps)
        replay = {"path": str(args.set / "grasps" / hand)}
        base = run("replay", hand, objects, "exact", args, replay, trials)
        table.append({"hand": hand, "kind": "exact", "size": 0.0, **held_among(base, base),
                      "replayed": float(base["success"].mean())})
        for kind, (option, sizes, _) in SWEEPS.items():
            for size in sizes:
                rows = run("replay", hand, objects, f"{option}-{size}", args, {**replay, option: size}, trials)
                table.append({"hand": hand, "kind": kind, "size": float(size), **held_among(rows, base)})
        ggn_opts = {"checkpoint": args.checkpoint} if args.checkpoint else {}
        ggn_opts.update(opt.split("=", 1) for opt in args.ggn_opt)
        ggn_objects = args.ggn_objects.split(",") if args.ggn_objects else objects
        generated = run("graspgraphnet", hand, ggn_objects, f"ggn-{args.label}", args, ggn_opts, trials)
        err = measured_errors(ds, hand, generated)
        err_file = args.out / f"errors-{args.label}-{hand}.parquet"
        err.to_parquet(err_file, index=False, compression="zstd")
        sizes = error_sizes(err).assign(hand=hand, success=err["success"].to_numpy())
        sizes_rows.append(sizes)
        table.append({"hand": hand, "kind": f"ggn-{args.label}-generated", "size": float("nan"),
                      **held_among(generated, generated.assign(success=True))})
        for part, letters in GGN_PARTS.items():
            rows = run("replay", hand, objects, f"ggn-{args.label}-errors-{part}", args,
                       {**replay, "errors": str(err_file), "parts": letters}, trials)
            table.append({"hand": hand, "kind": f"ggn-{args.label}-{part}", "size": float("nan"),
                          **held_among(rows, base)})
        errs.append(err)
    table = pd.DataFrame(table)
    sizes = pd.concat(sizes_rows, ignore_index=True)
    summary = sizes.drop(columns="success").groupby("hand").agg(["median", lambda s: s.quantile(0.9)])
    summary.columns = [f"{c}_{'p90' if f != 'median' else 'median'}" for c, f in summary.columns]
    (args.out / f"precision-{args.label}.json").write_text(json.dumps({
        "command": " ".join(sys.argv), "grasps_per_object": args.grasps, "objects_per_hand": args.objects_per_hand,
        "table": table.to_dict(orient="records"),
        f"ggn_{args.label}_errors": summary.reset_index().to_dict(orient="records"),
    }, indent=1, default=float))
    plot(table, sizes, args.out / f"precision-{args.label}.png")
    print(table.to_string(index=False))
    print(summary.to_string())


if __name__ == "__main__":
    main()
