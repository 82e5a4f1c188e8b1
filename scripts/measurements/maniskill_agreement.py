"""Agreement of ``--sim-backend maniskill`` (ManiSkill3, CPU backend) with the SAPIEN evaluator.

A fixed reference set: grasps of several hands on proc40 and a few bench40 objects, from the
``heuristic`` and ``graspgraphnet`` methods (seeded as ``ggn-bench run`` seeds a pair), each
simulated by both backends in this process. Prints the agreement, the per-hand success rates
with the tolerance of ``ggn-bench check``, and the disagreeing trials by their distance from
the 2 cm threshold; writes ``trials.jsonl``, ``agreement.json`` and ``agreement.md`` to --out.

    python scripts/maniskill_agreement.py --out /tmp/maniskill-agreement            # 1,040 trials
    python scripts/maniskill_agreement.py --out /tmp/a --grasps 5 --budget-s 840    # what fits

``--budget-s`` stops starting new (method, hand, object) pairs once this process has used that
many CPU seconds; the figures are then of the trials done, and say so. Needs ``.[gpu]`` (ManiSkill3).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np

warnings.simplefilter("ignore")  # libvulkan and ManiSkill3 start-up notices

from ggn_bench.bench.provenance import pair_seed  # noqa: E402
from ggn_bench.errors import GGNError  # noqa: E402
from ggn_bench.generators.grasp import problems  # noqa: E402
from ggn_bench.generators.registry import create_generator  # noqa: E402
from ggn_bench.hands import load_hand  # noqa: E402
from ggn_bench.objects import load_object, object_args, resolve_object_set  # noqa: E402
from ggn_bench.sim.maniskill_agreement import PairedTrial, agreement, summary_markdown  # noqa: E402
from ggn_bench.sim.maniskill_eval import ManiSkillEvaluator  # noqa: E402
from ggn_bench.sim.protocol import Protocol  # noqa: E402
from ggn_bench.sim.sapien_eval import GraspEvaluator  # noqa: E402

HANDS = ("allegro", "barrett", "shadow", "allegro_wo_f2")  # graspgraphnet refuses hands it never saw (leap)
BENCH40 = ("cmap/contactdb+apple", "cmap/ycb+tomato_soup_can", "gso/Cole_Hardware_Mug_Classic_Blue")
METHODS = ("heuristic", "graspgraphnet")


def reference_objects(proc40_every: int) -> list[str]:
    """Every ``proc40_every``-th proc40 object (in the set's order), then the BENCH40 ones."""
    return list(resolve_object_set("proc40"))[::proc40_every] + list(BENCH40)


def pair_trials(method: str, generator, hand, obj, n: int, seed: int,
                protocol: Protocol) -> tuple[list[PairedTrial], float, float]:
    """The pair's valid grasps through both backends; (trials, SAPIEN and ManiSkill3 CPU seconds)."""
    batch = generator.generate(hand, obj, n, pair_seed(seed, hand.name, obj.name))
    ok = [i for i, r in enumerate(problems(batch, hand, n)) if r is None]
    if not ok:
        return [], 0.0, 0.0
    q, root_T = np.asarray(batch.q)[ok], batch.root_poses(hand)[ok]
    t0 = time.process_time()
    a = GraspEvaluator(hand, obj, protocol).run(q, root_T)
    t1 = time.process_time()
    ms = ManiSkillEvaluator(hand, obj, protocol, backend="cpu")
    b = ms.run(q, root_T)
    t2 = time.process_time()
    ms._batch.close()
    trials = [PairedTrial(method, hand.name, obj.name, i, x.success, x.final_displacement_m, y.success,
                          y.final_displacement_m, x.failure, y.failure) for i, x, y in zip(ok, a, b, strict=True)]
    return trials, t1 - t0, t2 - t1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--hands", default=",".join(HANDS))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--proc40-every", type=int, default=4, help="every k-th proc40 object (4: 10 objects)")
    ap.add_argument("--grasps", type=int, default=10, help="grasps per (method, hand, object)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--alpha", type=float, default=0.01)
    ap.add_argument("--budget-s", type=float, default=float("inf"),
                    help="start no new pair after this many CPU seconds")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    protocol = Protocol()
    objects = reference_objects(args.proc40_every)
    trials: list[PairedTrial] = []
    seconds = {"sapien": 0.0, "maniskill": 0.0}
    skipped: list[str] = []
    start, stopped = time.process_time(), None  # the budget is CPU time: this machine may be shared
    with open(args.out / "trials.jsonl", "w") as log:
        generators = {m: create_generator(m) for m in args.methods.split(",")}
        hands = [load_hand(h) for h in args.hands.split(",")]
        pairs = [(o, m, h) for o in objects for m in generators for h in hands]  # a partial set covers every hand
        for obj_name, method, hand in pairs:
            if time.process_time() - start > args.budget_s:
                stopped = f"stopped by --budget-s {args.budget_s:g} before {obj_name} / {method} / {hand.name}"
                break
            obj = load_object(obj_name, **object_args("fast", None, obj_name))
            try:
                generators[method].prepare(hand, obj)
                done, s_sapien, s_ms = pair_trials(method, generators[method], hand, obj, args.grasps, args.seed,
                                                   protocol)
            except GGNError as exc:  # a method refusing a hand: the pair is left out, and said so
                skipped.append(f"{method} / {hand.name} / {obj_name}: {exc}")
                print(f"skipped {skipped[-1]}", flush=True)
                continue
            seconds["sapien"] += s_sapien
            seconds["maniskill"] += s_ms
            trials += done
            for t in done:
                log.write(json.dumps(asdict(t)) + "\n")
            log.flush()
            print(f"{method} {hand.name} {obj_name}: {sum(t.agrees for t in done)}/{len(done)} agree "
                  f"(SAPIEN {s_sapien:.1f} s, ManiSkill3 {s_ms:.1f} s)", flush=True)
    a = agreement(trials, protocol.threshold_m, args.alpha)
    text = summary_markdown(a)
    per = {k: v / max(len(trials), 1) for k, v in seconds.items()}
    text += (f"\nSimulation CPU time per trial on this machine: SAPIEN {per['sapien']:.3f} s, ManiSkill3 CPU backend "
             f"{per['maniskill']:.3f} s (scene building included).\n")
    if stopped:
        text += f"\nPartial reference set: {stopped}.\n"
    if skipped:
        text += f"\n{len(skipped)} pairs skipped: " + "; ".join(skipped) + "\n"
    (args.out / "agreement.json").write_text(json.dumps({**a.to_dict(), "seconds_per_trial": per, "stopped": stopped,
                                                         "skipped": skipped,
                                                         "hands_asked": args.hands, "objects": objects,
                                                         "methods": args.methods, "grasps": args.grasps,
                                                         "seed": args.seed}, indent=2))
    (args.out / "agreement.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
