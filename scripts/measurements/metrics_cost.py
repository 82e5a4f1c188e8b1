"""What the grasp metrics cost the grid (issue 37, docs/metrics.md).

``breakdown``: per (hand, object), the method's grasps are generated once and then simulated and
measured in this process; prints the CPU time of a SAPIEN trial and of one grasp's metrics (plus
the per-pair SDF load and the per-hand surface samples), and the metrics' share of the simulation.
Robust on a shared machine, since both are timed on the same grasps in the same process.

``grid``: the same small grid run with the metrics off and on, alternating (after one warm-up
run), with one simulation worker; prints wall and CPU time (this process and its workers) per run.

    python scripts/metrics_cost.py breakdown --grasps 10
    python scripts/metrics_cost.py grid --grasps 10 --reps 2
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import time
from pathlib import Path

HANDS = ("allegro", "barrett", "leap", "shadow")
OBJECTS = ("proc40/mug", "proc40/sphere_medium", "proc40/cube_medium", "proc40/cylinder_medium")


def breakdown(method: str, grasps: int) -> None:
    from ggn_bench.bench.provenance import pair_seed
    from ggn_bench.generators.registry import create_generator
    from ggn_bench.hands import load_hand
    from ggn_bench.metrics.evaluate import GraspMetricsEvaluator
    from ggn_bench.metrics.surface import HandSurface
    from ggn_bench.objects import load_object, object_args
    from ggn_bench.sim.protocol import Protocol
    from ggn_bench.sim.sapien_eval import GraspEvaluator

    gen = create_generator(method)
    sim = metrics = fields = surfaces = 0.0
    for hand_name in HANDS:
        hand = load_hand(hand_name)
        c = time.process_time()
        HandSurface.of(hand)  # what each worker pays once per hand (the evaluators below reuse it)
        surfaces += time.process_time() - c
        for obj_name in OBJECTS:
            obj = load_object(obj_name, **object_args("fast", None, obj_name))
            gen.prepare(hand, obj)
            batch = gen.generate(hand, obj, grasps, pair_seed(0, hand_name, obj_name))
            root = batch.root_poses(hand)
            c = time.process_time()
            GraspEvaluator(hand, obj, Protocol()).run(batch.q, root)
            s = time.process_time() - c
            c = time.process_time()
            ev = GraspMetricsEvaluator(hand, obj, Protocol().friction)
            f = time.process_time() - c
            c = time.process_time()
            ev.evaluate(batch.q, root)
            m = time.process_time() - c
            sim, metrics, fields = sim + s, metrics + m, fields + f
            print(f"{hand_name:8s} {obj_name:24s} sim {1000 * s / grasps:6.1f} ms/trial   metrics "
                  f"{1000 * m / grasps:5.1f} ms/grasp   SDF load {1000 * f:4.0f} ms", flush=True)
    n, pairs = grasps * len(HANDS) * len(OBJECTS), len(HANDS) * len(OBJECTS)
    print(f"sim {1000 * sim / n:.1f} ms/trial; metrics {1000 * metrics / n:.1f} ms/grasp, SDF load "
          f"{1000 * fields / pairs:.0f} ms/pair, surface {1000 * surfaces / len(HANDS):.0f} ms/hand: "
          f"{100 * (metrics + fields + surfaces) / sim:.1f} % of the simulation's CPU time")


def _cpu() -> float:
    return sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
               for f in ("ru_utime", "ru_stime"))


def grid(method: str, grasps: int, reps: int, out: Path) -> None:
    from ggn_bench.bench.run import RunConfig, run_benchmark

    shutil.rmtree(out, ignore_errors=True)

    def config(name: str, n: int, on: bool) -> RunConfig:
        return RunConfig(method=method, hands=HANDS, objects=OBJECTS, grasps=n, workers=1, out=out / name,
                         grasp_metrics=on)

    run_benchmark(config("warm", 2, True))  # caches (objects, SDFs, physics URDFs) and imports
    times: dict[str, list[tuple[float, float]]] = {"off": [], "on": []}
    for rep in range(reps):
        for mode in ("off", "on"):
            t, c = time.perf_counter(), _cpu()
            run_benchmark(config(f"{mode}{rep}", grasps, mode == "on"))
            times[mode].append((time.perf_counter() - t, _cpu() - c))
            print(mode, rep, json.dumps({"wall_s": times[mode][-1][0], "cpu_s": times[mode][-1][1]}), flush=True)
    for k, what in enumerate(("wall", "CPU")):
        off, on = (sum(r[k] for r in times[m]) / reps for m in ("off", "on"))
        print(f"{what}: off {off:.1f} s, on {on:.1f} s: {100 * (on / off - 1):+.1f} %")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("breakdown", "grid"))
    p.add_argument("--method", default="heuristic")
    p.add_argument("--grasps", type=int, default=10)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("/tmp/metrics-cost"))
    a = p.parse_args()
    if a.mode == "breakdown":
        breakdown(a.method, a.grasps)
    else:
        grid(a.method, a.grasps, a.reps, a.out)


if __name__ == "__main__":
    main()
