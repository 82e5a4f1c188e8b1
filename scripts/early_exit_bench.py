"""The exact early exit measured: the same trials with and without it (docs/reproducibility.md).

For every (method, hand, object) the method's grasps are generated once (the pair's seed, as
``ggn-bench run`` draws it) and simulated twice in SAPIEN, every step and with the exit. It
prints a table of trials/s (CPU time of the simulations alone) per method, the success flags
that differ (there must be none), and the largest difference between the closed-form and the
simulated final displacement of the stopped trials; ``--json`` keeps every trial.

    python scripts/early_exit_bench.py --methods heuristic,graspgraphnet,random --hands base \
        --objects proc40 --grasps 10 --workers 2
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def pair_trials(method: str, hand_name: str, obj_name: str, grasps: int, seed: int) -> list[dict]:
    import torch

    from ggn_bench.bench.provenance import pair_seed
    from ggn_bench.generators.registry import create_generator
    from ggn_bench.hands import load_hand
    from ggn_bench.objects import load_object
    from ggn_bench.sim.protocol import Protocol
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    torch.set_num_threads(1)
    hand, obj = load_hand(hand_name), load_object(obj_name)
    gen = create_generator(method)
    gen.prepare(hand, obj)
    batch = gen.generate(hand, obj, grasps, pair_seed(seed, hand_name, obj_name))
    q, root_T = np.asarray(batch.q), batch.root_poses(hand)
    ok = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(root_T.reshape(len(q), -1)), axis=1)
    q, root_T = q[ok], root_T[ok]
    rows = []
    runs = {}
    for exit_on in (False, True):
        ev = GraspEvaluator(hand, obj, Protocol(early_exit=exit_on))
        ev.run(q[:1], root_T[:1])  # parse the hand outside the timing
        t0 = time.process_time()
        runs[exit_on] = ev.run(q, root_T)
        runs[f"t{exit_on}"] = time.process_time() - t0
    for i, (full, fast) in enumerate(zip(runs[False], runs[True])):
        rows.append({"method": method, "hand": hand_name, "object": obj_name, "i": i,
                     "success_full": full.success, "success_exit": fast.success,
                     "final_full": full.final_displacement_m, "final_exit": fast.final_displacement_m,
                     "squeeze_full": full.squeeze_displacement_m, "squeeze_exit": fast.squeeze_displacement_m,
                     "stopped_at_step": fast.stopped_at_step, "failure": full.failure or fast.failure})
    return [{"cpu_full": runs["tFalse"], "cpu_exit": runs["tTrue"], "n": int(len(q))}, *rows]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="heuristic,graspgraphnet,random")
    ap.add_argument("--hands", default="base")
    ap.add_argument("--objects", default="proc40")
    ap.add_argument("--grasps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None, help="write every trial here")
    args = ap.parse_args()
    from ggn_bench.hands import hand_names
    from ggn_bench.objects import resolve_object_set

    hands, objects = hand_names(args.hands), resolve_object_set(args.objects)
    jobs = [(m, h, o) for m in args.methods.split(",") for h in hands for o in objects]
    results = []
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(pair_trials, m, h, o, args.grasps, args.seed) for m, h, o in jobs]
        for k, ((m, h, o), fut) in enumerate(zip(jobs, futures)):
            try:
                results.append(fut.result())
            except Exception as exc:  # one pair's method or object failing ends no measurement
                print(f"skipped {m} / {h} / {o}: {type(exc).__name__}: {exc}", flush=True)
                results.append([{"cpu_full": 0.0, "cpu_exit": 0.0, "n": 0}])
            if (k + 1) % 50 == 0:
                print(f"{k + 1}/{len(jobs)} pairs", flush=True)
    trials = [r for res in results for r in res[1:]]
    print("| method | trials | stopped | success full / exit | flags differ | trials/s full | trials/s exit | factor "
          "| max abs diff final (stopped) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in args.methods.split(","):
        sel = [res for (mm, _, _), res in zip(jobs, results) if mm == m]
        t = [r for res in sel for r in res[1:]]
        n = sum(res[0]["n"] for res in sel)
        cf, ce = sum(res[0]["cpu_full"] for res in sel), sum(res[0]["cpu_exit"] for res in sel)
        stopped = [r for r in t if r["stopped_at_step"] is not None]
        differ = sum(r["success_full"] != r["success_exit"] for r in t)
        diff = max((abs(r["final_full"] - r["final_exit"]) for r in stopped), default=float("nan"))
        print(f"| {m} | {n} | {len(stopped)} | "
              f"{sum(r['success_full'] for r in t)} / {sum(r['success_exit'] for r in t)} "
              f"| {differ} | {n / cf:.2f} | {n / ce:.2f} | {cf / ce:.2f} | {diff * 1000:.2f} mm |")
    differ = [r for r in trials if r["success_full"] != r["success_exit"]]
    for r in differ[:20]:
        print("DIFFERS:", r)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(trials, fh)
    if differ:
        raise SystemExit(f"{len(differ)} trials end otherwise with the exit than without it")


if __name__ == "__main__":
    main()
