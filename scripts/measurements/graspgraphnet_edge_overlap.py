"""How much do GraspGraphNet's dynamic world edges change along the Euler path?

For each (hand, object) the generator's own start states are integrated as in ``generate``;
at every step the world edges of the current state (each link's k nearest fine object
points) are compared with those of x0, which is what ``static_world_edges=true`` keeps.
Prints, per hand and step, the share of edges that are the same as at x0 and how far the
links have moved. A high share explains why the static-edge ablation changes little.

    python scripts/graspgraphnet_edge_overlap.py --objects proc40 --grasps 100 [--checkpoint PATH]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ggn_bench.bench.provenance import pair_seed
from ggn_bench.graspgraphnet.flow import start_palms
from ggn_bench.graspgraphnet.generator import GraspGraphNetGenerator
from ggn_bench.graspgraphnet.model import grasp_from_state, state_from_grasp
from ggn_bench.hands import load_hand
from ggn_bench.hands.names import TRAINING_HANDS
from ggn_bench.objects import load_object
from ggn_bench.objects.sets import resolve_object_set


def edge_overlap(gen: GraspGraphNetGenerator, hand, obj, n: int, seed: int) -> list[tuple[float, float]]:
    """Per Euler step k = 1..K: (share of world edges equal to x0's, mean link travel in cm)."""
    model, scale = gen.model, gen.model.cfg.translation_scale
    hg, hctx = gen._graph(hand)
    ob, points = gen._object(obj)
    g = torch.Generator().manual_seed(seed)
    x = state_from_grasp(hg, start_palms(points, n, g, gen.standoff), hg.open_q.to(torch.float64).expand(n, -1),
                         scale).float()
    octx = model.encode_objects(ob)
    sample_obj = torch.zeros(n, dtype=torch.long)

    def link_positions(state):
        palm_T, q = grasp_from_state(hg, state.float(), scale)
        return hg.forward_kinematics(q, hg.root_from_palm(palm_T))[1]

    e0, p0 = model.world_edges(hg, hctx, octx, sample_obj, x), link_positions(x)
    out = []
    dt = 1.0 / gen.steps
    for k in range(gen.steps):
        x = x + dt * model(hg, hctx, octx, sample_obj, x, x.new_full((n,), k * dt)).float()
        e = model.world_edges(hg, hctx, octx, sample_obj, x)
        same = (e.unsqueeze(-1) == e0.unsqueeze(-2)).any(-1).float().mean().item()
        travel = (link_positions(x) - p0).norm(dim=-1).mean().item() * 100
        out.append((same, travel))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default="proc40")
    ap.add_argument("--hands", default=",".join(TRAINING_HANDS))
    ap.add_argument("--grasps", type=int, default=100)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--checkpoint", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    gen = GraspGraphNetGenerator(checkpoint=args.checkpoint, steps=args.steps)
    names = resolve_object_set(args.objects)
    print(f"{len(names)} objects x {args.grasps} grasps, K = {args.steps}, k = {gen.model.cfg.world_k}")
    print("| hand | " + " | ".join(f"step {k + 1}: same edges as x0 / link travel" for k in range(args.steps)) + " |")
    print("|---" * (args.steps + 1) + "|")
    for hand_name in args.hands.split(","):
        hand = load_hand(hand_name)
        rows = []
        with torch.no_grad():
            for name in names:
                obj = load_object(name)
                rows.append(edge_overlap(gen, hand, obj, args.grasps, pair_seed(0, hand_name, name)))
        mean = np.asarray(rows).mean(axis=0)
        cells = [f"{100 * same:.1f} % / {travel:.1f} cm" for same, travel in mean]
        print(f"| {hand_name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
