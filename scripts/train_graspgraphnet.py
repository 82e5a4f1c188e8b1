#!/usr/bin/env python
"""The full GraspGraphNet training: on a CUDA GPU when one is available, else on the CPU.

Same code path as ``ggn-bench train graspgraphnet``; only the batch size follows the device
(GPU: 16 objects x 64 grasps, bf16; CPU: 8 x 32, fp32, one thread). On the CPU run it in the
background with a time budget and resume as often as needed::

    nohup python scripts/train_graspgraphnet.py --max-minutes 60 --resume > train.log 2>&1 &

``--ship`` copies the final model, its config, data summary and log summary into
``ggn_bench/graspgraphnet/checkpoints/`` (the checkpoint the generator loads by default).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from ggn_bench.graspgraphnet.cli import make_config, train

SHIP_DIR = Path(__file__).resolve().parents[1] / "ggn_bench" / "graspgraphnet" / "checkpoints"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", action="append", help="grasp dataset folder or results run (repeatable)")
    p.add_argument("--hands", default="barrett,allegro,shadow")
    p.add_argument("--out", type=Path, default=Path("runs/graspgraphnet"))
    p.add_argument("--steps", type=int, default=None, help="default: 40000 on a GPU, 20000 on the CPU")
    p.add_argument("--max-minutes", type=float, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--ship", action="store_true")
    p.add_argument("--no-cross-attention", action="store_true")
    p.add_argument("--no-world-edges", action="store_true")
    p.add_argument("--direct-regression", action="store_true")
    a = p.parse_args()
    gpu = torch.cuda.is_available()
    cfg = make_config(a.data or ["data/train"], a.hands, a.out, a.steps or (40000 if gpu else 20000),
                      16 if gpu else 8, 64 if gpu else 32, 3e-4, a.seed, gpu, a.max_minutes, "auto", 1,
                      1000 if gpu else 250, a.no_cross_attention, a.no_world_edges, a.direct_regression)
    train(cfg, a.resume, SHIP_DIR if a.ship else None)


if __name__ == "__main__":
    main()
