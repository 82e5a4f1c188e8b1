"""What decides a trial's outcome besides the grasp: the hand's physics, one factor at a time.

A fixed grasp set per hand: the ``heuristic`` generator's grasps closed onto the shipped hand's
collision geometry, and its grasps closed onto the reference model's (`--hand-source`), on
ten objects (proc40 and CMapDataset). Each configuration re-simulates the same grasps:

    shipped                 the shipped hand, default protocol
    reference               the reference URDF and meshes (one convex hull per mesh), default
    ref: effort 10 all      drive force limit 10 N m on every joint (not the URDF's effort)
    ref: effort unlimited   drive force limit 1e6
    ref: inertia geometry   every link's mass and inertia from its collision shapes (1000 kg/m^3)
    ref: no self-collision  the hand's links do not collide with each other
    ref: virtual root       the palm held by six position-driven virtual joints (DRO-Grasp)
    ref: virtual root without self-collision

    GGN_GSO_DIR=... GGN_CMAP_DIR=... python scripts/hand_physics_factors.py \\
        --hand-source ../shared/data/hands --out results/hand-physics [--grasps 10] [--ggn 0] [--hands barrett,...]

Resumable: each (configuration, hand) is one Parquet file under OUT/trials/; rerunning skips
those that exist. Writes OUT/factors.md (success per hand and configuration, with the number
of trials) at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from ggn_bench.generators.heuristic import HeuristicGenerator
from ggn_bench.hands import load_hand
from ggn_bench.hands.names import PAPER_ORDER
from ggn_bench.objects import load_object
from ggn_bench.sim import hand_physics
from ggn_bench.sim.protocol import Protocol
from ggn_bench.sim.sapien_eval import GraspEvaluator

OBJECTS = ("proc40/cube_medium", "proc40/cylinder_medium", "proc40/sphere_medium", "proc40/mug", "proc40/bottle",
           "proc40/hammer", "cmap/ycb+baseball", "cmap/contactdb+apple", "cmap/contactdb+camera", "cmap/ycb+pear")
CONFIGS: dict[str, tuple[bool, dict]] = {  # name: (reference hand?, protocol changes)
    "shipped": (False, {}),
    "reference": (True, {}),
    "ref: effort 10 all": (True, {"drive_force_limit": 10.0}),
    "ref: effort unlimited": (True, {"drive_force_limit": 1e6}),
    "ref: inertia geometry": (True, {"invalid_inertia": "all-geometry"}),
    "ref: no self-collision": (True, {"self_collision": False}),
    "ref: virtual root": (True, {"root": "virtual_joints"}),
    "ref: virtual root without self-collision": (True, {"root": "virtual_joints", "self_collision": False}),
}


def grasp_set(hands: list[str], source: Path, grasps: int, out: Path, ggn: int = 0) -> pd.DataFrame:
    """The fixed grasps (cached in OUT/grasps.parquet); ``ggn`` adds GraspGraphNet's grasps per
    (hand, object), made on the shipped hand (the model does not see collision geometry)."""
    path = out / "grasps.parquet"
    if path.is_file():
        return pd.read_parquet(path)
    rows = []
    for name in hands:
        makers = [("shipped", load_hand(name), HeuristicGenerator(), grasps),
                  ("reference", load_hand(name, source), HeuristicGenerator(), grasps)]
        if ggn:
            from ggn_bench.generators.registry import create_generator

            makers.append(("ggn", load_hand(name), create_generator("graspgraphnet"), ggn))
        for closed_on, hand, gen, n in makers:
            for obj_name in OBJECTS:
                obj = load_object(obj_name)
                gen.prepare(hand, obj)
                batch = gen.generate(hand, obj, n, seed=zlib.crc32(f"{name}/{obj_name}/{closed_on}".encode()))
                for i in range(n):
                    rows.append({"hand": name, "object": obj_name, "closed_on": closed_on, "i": i,
                                 "palm_pose": batch.palm_pose[i].tolist(), "q": np.asarray(batch.q[i]).tolist()})
        print(f"grasps: {name} done", flush=True)
    df = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    df.to_parquet(path)
    return df


def protocol_for(changes: dict) -> Protocol:
    changes = dict(changes)
    if changes.get("invalid_inertia") == "all-geometry":  # measurement only: treat every inertial as invalid
        changes["invalid_inertia"] = "geometry"
    return dataclasses.replace(Protocol(), **changes)


def simulate(config: str, hand_name: str, grasps: pd.DataFrame, source: Path) -> pd.DataFrame:
    reference, changes = CONFIGS[config]
    hand = load_hand(hand_name, source if reference else None)
    protocol = protocol_for(changes)
    every = changes.get("invalid_inertia") == "all-geometry"
    real = hand_physics.inertia_problem
    if every:
        hand_physics.inertia_problem = lambda inertial: None if inertial is None else "measured from geometry"
        hand_physics_cache_bust(hand)
    try:
        out = []
        for obj_name, rows in grasps[grasps["hand"] == hand_name].groupby("object", sort=True):
            obj = load_object(obj_name)
            from ggn_bench.generators.grasp import GraspBatch

            batch = GraspBatch(hand_name, np.stack(rows["palm_pose"].map(np.asarray)),
                               np.stack(rows["q"].map(np.asarray)))
            results = GraspEvaluator(hand, obj, protocol).run(batch.q, batch.root_poses(hand))
            for (_, row), r in zip(rows.iterrows(), results, strict=True):
                out.append({"config": config, "hand": hand_name, "object": obj_name, "closed_on": row["closed_on"],
                            "i": row["i"], "success": r.success, "final_displacement_m": r.final_displacement_m,
                            "failure": r.failure})
    finally:
        hand_physics.inertia_problem = real
        if every:
            hand_physics_cache_bust(hand)
    return pd.DataFrame(out)


def hand_physics_cache_bust(hand) -> None:
    """The physics URDF is cached by content and policy; this measurement changes the policy's meaning."""
    import shutil

    from ggn_bench import paths

    for d in (paths.cache_dir() / "sim-urdf").glob(f"{hand.name}-*"):
        shutil.rmtree(d, ignore_errors=True)


def table(trials: pd.DataFrame) -> str:
    hands = sorted(trials["hand"].unique())
    lines = ["| configuration | " + " | ".join(hands) + " |", "|---|" + "---|" * len(hands)]
    for config in CONFIGS:
        cells = []
        for h in hands:
            t = trials[(trials["config"] == config) & (trials["hand"] == h)]
            if not len(t):
                cells.append("")
                continue
            by = [f"{100 * t[t['closed_on'] == c]['success'].mean():.0f}" for c in ("shipped", "reference", "ggn")
                  if (t["closed_on"] == c).any()]
            cells.append(f"{100 * t['success'].mean():.1f} ({' / '.join(by)}; n={len(t)})")
        lines.append(f"| {config} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hand-source", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=Path("results/hand-physics"))
    ap.add_argument("--grasps", type=int, default=10, help="per (hand, object, grasp source)")
    ap.add_argument("--ggn", type=int, default=0, help="also GraspGraphNet grasps per (hand, object)")
    ap.add_argument("--hands", default=",".join(PAPER_ORDER))
    ap.add_argument("--configs", default=",".join(CONFIGS))
    args = ap.parse_args()
    hands = args.hands.split(",")
    grasps = grasp_set(hands, args.hand_source, args.grasps, args.out, args.ggn)
    (args.out / "trials").mkdir(parents=True, exist_ok=True)
    for config in args.configs.split(","):
        for hand in hands:
            path = args.out / "trials" / f"{config.replace(' ', '_').replace(':', '').replace(',', '')}--{hand}.parquet"
            if path.is_file():
                continue
            t0 = time.time()
            df = simulate(config, hand, grasps, args.hand_source)
            df.to_parquet(path)
            print(f"{config} / {hand}: {100 * df['success'].mean():.1f} % of {len(df)} "
                  f"({time.time() - t0:.0f} s)", flush=True)
    trials = pd.concat([pd.read_parquet(p) for p in sorted((args.out / "trials").glob("*.parquet"))])
    text = table(trials)
    (args.out / "factors.md").write_text(
        "Success % per hand (grasps closed on the shipped / on the reference geometry [/ GraspGraphNet's]; "
        "n trials), "
        "from `scripts/hand_physics_factors.py`.\n\n" + text)
    print(text)


if __name__ == "__main__":
    main()
