#!/usr/bin/env python
"""The full GraspGraphNet training: on a CUDA GPU when one is available, else on the CPU.

Same code path as ``ggn-bench train graspgraphnet``; only the batch size follows the device
(GPU: ``GPU_SETTINGS``, larger batches in bf16 for more steps; CPU: ``TrainConfig``'s defaults).
On the CPU run it in the background with a time budget and resume as often as needed::

    nohup python scripts/train_graspgraphnet.py --max-minutes 60 --resume > train.log 2>&1 &

``--ship`` copies the final model, its config, data summary and log summary into
``ggn_bench/graspgraphnet/checkpoints/`` (the checkpoint the generator loads by default).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from ggn_bench.graspgraphnet.cli import train
from ggn_bench.graspgraphnet.config import TrainConfig

SHIP_DIR = Path(__file__).resolve().parents[1] / "ggn_bench" / "graspgraphnet" / "checkpoints"
# a GPU affords larger batches and more steps; everything else is TrainConfig's default
GPU_SETTINGS = {"steps": 40000, "objects_per_batch": 16, "grasps_per_object": 64, "bf16": True,
                "checkpoint_every": 1000}


def main() -> None:
    d = TrainConfig()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", action="append", help="grasp dataset folder or results run (repeatable)")
    p.add_argument("--hands", default=",".join(d.hands))
    p.add_argument("--out", type=Path, default=Path(d.out))
    p.add_argument("--steps", type=int, default=None,
                   help=f"default: {GPU_SETTINGS['steps']} on a GPU, {d.steps} on the CPU")
    p.add_argument("--max-minutes", type=float, default=d.max_minutes)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--ship", action="store_true")
    p.add_argument("--no-cross-attention", action="store_true")
    p.add_argument("--no-world-edges", action="store_true")
    p.add_argument("--direct-regression", action="store_true")
    a = p.parse_args()
    settings = dict(GPU_SETTINGS) if torch.cuda.is_available() else {}
    if a.steps:
        settings["steps"] = a.steps
    cfg = TrainConfig.from_cli(data=a.data, hands=a.hands, out=a.out, seed=a.seed, max_minutes=a.max_minutes,
                               no_cross_attention=a.no_cross_attention, no_world_edges=a.no_world_edges,
                               direct_regression=a.direct_regression, **settings)
    train(cfg, a.resume, SHIP_DIR if a.ship else None)


if __name__ == "__main__":
    main()
