"""Throughput of the ManiSkill3 backend: trials/s at 256, 1,024 and 4,096 parallel environments,
with the outcomes' agreement with the SAPIEN CPU evaluator on the same trials.

One hand per batch, objects and grasps varying across environments: ``max(--sizes)`` heuristic
grasps spread over the objects (seeded as ``ggn-bench run`` seeds a pair); a batch of N runs the
first N of them in one fresh scene. The SAPIEN side runs once, on all trials, in a process pool.
Writes ``throughput.json`` and ``throughput.md`` to --out (the device machine's $OUT)::

    python scripts/maniskill_throughput.py --out "$OUT"                                   # GPU
    python scripts/maniskill_throughput.py --out /tmp/tp --backend cpu --sizes 2,4 --objects 2   # smoke

On the CPU backend a "size" is that many trials, one environment at a time (ManiSkill3's CPU
backend does not batch). Needs ``.[gpu]`` (ManiSkill3).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

warnings.simplefilter("ignore")  # libvulkan and ManiSkill3 start-up notices

from ggn_bench.bench.provenance import pair_seed  # noqa: E402
from ggn_bench.generators.grasp import problems  # noqa: E402
from ggn_bench.generators.registry import create_generator  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.objects import load_object, object_args, resolve_object_set  # noqa: E402
from ggn_bench.sim.maniskill_agreement import PairedTrial, agreement  # noqa: E402
from ggn_bench.sim.maniskill_eval import BatchSimulator, env_trials  # noqa: E402
from ggn_bench.sim.protocol import Protocol  # noqa: E402


def load(name: str):
    return load_object(name, **object_args("fast", None, name))


def reference_trials(hand, objects: list[str], total: int, seed: int):
    """``total`` valid heuristic grasps spread over ``objects``: (object index, q, root_T) arrays."""
    gen = create_generator("heuristic")
    per = -(-total // len(objects))
    obj_idx, qs, roots = [], [], []
    for k, name in enumerate(objects):
        obj = load(name)
        gen.prepare(hand, obj)
        batch = gen.generate(hand, obj, per, pair_seed(seed, hand.name, obj.name))
        ok = [i for i, r in enumerate(problems(batch, hand, per)) if r is None]
        obj_idx += [k] * len(ok)
        qs.append(np.asarray(batch.q)[ok])
        roots.append(batch.root_poses(hand)[ok])
    q, root_T, obj_idx = np.concatenate(qs), np.concatenate(roots), np.asarray(obj_idx)
    order = np.random.default_rng(seed).permutation(len(q))[:total]  # objects mixed in every batch
    return obj_idx[order], q[order], root_T[order]


def sapien_job(hand_name: str, obj_name: str, q: np.ndarray, root_T: np.ndarray) -> list[tuple[bool, float]]:
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    rs = GraspEvaluator(load_hand(hand_name), load(obj_name)).run(q, root_T)
    return [(r.success, r.final_displacement_m) for r in rs]


def sapien_outcomes(hand, objects, obj_idx, q, root_T, workers: int) -> list[tuple[bool, float]]:
    """The SAPIEN CPU evaluator's (success, displacement) of every trial, in order."""
    out: list[tuple[bool, float] | None] = [None] * len(q)
    jobs = []
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for k, name in enumerate(objects):
            idx = np.flatnonzero(obj_idx == k)
            for part in np.array_split(idx, max(1, min(len(idx), -(-workers * 2 // len(objects))))):
                if len(part):
                    jobs.append((part, pool.submit(sapien_job, hand.name, name, q[part], root_T[part])))
        for part, fut in jobs:
            for i, r in zip(part, fut.result(), strict=True):
                out[i] = r
    return out  # type: ignore[return-value]


def measure(hand, objs, protocol, backend, size, trials, pen, sapien):
    """One batch of ``size`` environments (CPU: ``size`` trials one at a time): figures and agreement."""
    sim = BatchSimulator(hand, objs, protocol, backend, num_envs=1 if backend == "cpu" else size)
    t0 = time.perf_counter()
    results = sim.run(trials[:size], pen[:size])
    wall = time.perf_counter() - t0
    sim.close()
    stepping = sum(r.sim_seconds for r in results)  # simulate() only: scene building excluded
    paired = [PairedTrial("heuristic", hand.name, objs[t.obj].name, i, s[0], s[1], r.success, r.final_displacement_m)
              for i, (t, s, r) in enumerate(zip(trials[:size], sapien[:size], results, strict=True))]
    a = agreement(paired, protocol.threshold_m)
    failed = sum(r.failure is not None for r in results)
    return {"hand": hand.name, "envs": size, "trials": len(results), "wall_s": wall, "trials_per_s": size / wall,
            "stepping_s": stepping, "stepping_trials_per_s": size / stepping if stepping else float("nan"),
            "agreement": a.fraction, "disagreeing": len(a.disagreeing), "not_run": failed,
            "sapien_success": sum(s[0] for s in sapien[:size]) / size,
            "maniskill_success": sum(r.success for r in results) / size,
            "disagreeing_threshold_mm": [round(t.threshold_distance_mm(protocol.threshold_m), 3)
                                         for t in a.disagreeing]}


def device_name(backend: str) -> str:
    if backend == "gpu":
        import torch

        return torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no CUDA device"
    return f"{platform.processor() or platform.machine()} ({os.cpu_count()} CPUs), ManiSkill3 CPU backend"


def markdown(rows: list[dict], device: str) -> str:
    lines = [f"Device: {device}", "",
             "| hand | envs | trials/s (scene building included) | trials/s (stepping) | wall s "
             "| agreement with SAPIEN | disagreeing | success SAPIEN / ManiSkill3 |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['hand']} | {r['envs']} | {r['trials_per_s']:.1f} | {r['stepping_trials_per_s']:.1f} | "
                     f"{r['wall_s']:.1f} | {100 * r['agreement']:.1f} % | {r['disagreeing']} | "
                     f"{100 * r['sapien_success']:.1f} % / {100 * r['maniskill_success']:.1f} % |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--backend", choices=("gpu", "cpu"), default="gpu")
    ap.add_argument("--sizes", default="256,1024,4096")
    ap.add_argument("--hands", default="allegro")
    ap.add_argument("--objects", type=int, default=8, help="the first k proc40 objects, every 5th")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="SAPIEN processes")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sizes = [int(s) for s in args.sizes.split(",")]
    protocol, device = Protocol(), device_name(args.backend)
    names = list(resolve_object_set("proc40"))[::5][:args.objects]
    rows = []
    for hand_name in args.hands.split(","):
        hand = load_hand(hand_name)
        t0 = time.perf_counter()
        obj_idx, q, root_T = reference_trials(hand, names, max(sizes), args.seed)
        objs = [load(n) for n in names]
        trials = env_trials(hand, protocol, q, root_T, obj_idx)
        pen = np.zeros(len(trials))  # penetration is not part of the protocol's success; not timed
        t1 = time.perf_counter()
        sapien = sapien_outcomes(hand, names, obj_idx, q, root_T, args.workers)
        print(f"{hand_name}: {len(q)} grasps in {t1 - t0:.1f} s, SAPIEN on {args.workers} processes in "
              f"{time.perf_counter() - t1:.1f} s", flush=True)
        if args.backend == "gpu":  # CUDA context and kernels: not part of any figure
            measure(hand, objs, protocol, args.backend, min(16, len(trials)), trials, pen, sapien)
        for size in sizes:
            rows.append(measure(hand, objs, protocol, args.backend, min(size, len(trials)), trials, pen, sapien))
            print(json.dumps(rows[-1]), flush=True)
            (args.out / "throughput.json").write_text(json.dumps({"device": device, "rows": rows}, indent=2))
    text = markdown(rows, device)
    (args.out / "throughput.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
