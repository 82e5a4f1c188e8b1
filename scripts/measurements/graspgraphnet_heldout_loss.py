#!/usr/bin/env python
"""Flow-matching loss of GraspGraphNet checkpoints on a grasp set, with the same draws for each.

Use it to compare checkpoints on grasps they were not trained on (overfitting shows as a
training loss that falls while this one rises):

    python scripts/graspgraphnet_heldout_loss.py --data data/train-shadow-s1 --hands shadow \
        runs/ggn-main/model.pt runs/ggn-main-ft/model.pt

or on the objects a run held out (`--val-objects`, with that run's data and seed), per flow
time (where along the path a model is worse; direct regression is only meaningful at t = 0):

    python scripts/graspgraphnet_heldout_loss.py --data data/train --data data/train-s1 \
        --data data/train-shadow-s1 --val-objects 8 --t 0,0.333,0.667 \
        runs/ggn-v2/best.pt runs/ggn-v2-direct/best.pt

``--endpoint-steps 1,3,10`` (with ``--val-objects``) also scores where the sampler ends:
the mean squared error between K Euler steps from x0 and x1, palm and joints.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ggn_bench.graspgraphnet.checkpoint import read_checkpoint
from ggn_bench.graspgraphnet.config import ModelConfig, TrainConfig
from ggn_bench.graspgraphnet.model import GraspGraphNet
from ggn_bench.graspgraphnet.train import Trainer
from ggn_bench.hands.names import TRAINING_HANDS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--data", action="append", required=True, help="grasp dataset or results run (repeatable)")
    ap.add_argument("--hands", default=",".join(TRAINING_HANDS))
    ap.add_argument("--batches", type=int, default=12)
    ap.add_argument("--seed", type=int, default=7, help="draws (with --val-objects: the training run's seed)")
    ap.add_argument("--val-objects", type=int, default=0,
                    help="score the objects a run with this --val-objects (and --seed) held out")
    ap.add_argument("--t", default="", help="comma-separated flow times (default: t ~ U(0, 1))")
    ap.add_argument("--endpoint-steps", default="",
                    help="with --val-objects: comma-separated K; also print the mean squared error between "
                         "where K Euler steps from x0 end and x1")
    args = ap.parse_args()
    times = [float(t) for t in args.t.split(",")] if args.t else [None]
    torch.set_num_threads(1)
    trainer = None
    print(f"{'checkpoint':40s} {'t':>6s} {'loss':>8s} {'palm':>8s} {'q':>8s}")
    for path in args.checkpoints:
        doc = read_checkpoint(path)
        cfg = TrainConfig(data=tuple(args.data), hands=tuple(args.hands.split(",")), out="/tmp/ggn-heldout",
                          seed=args.seed, val_objects=args.val_objects,
                          model=ModelConfig.from_dict(doc["model_config"]))
        if trainer is None:  # the data and hands are loaded once; only the network changes
            trainer = Trainer(cfg)
        if trainer.model.cfg != cfg.model:  # e.g. direct regression: integrate() reads the model's config
            trainer.cfg, trainer.model = cfg, GraspGraphNet(cfg.model).to(trainer.device)
        trainer.model.load_state_dict(doc["model"])
        trainer.model.eval()
        for t in times:
            if args.val_objects:
                mean = {k[4:]: v for k, v in trainer.validation_loss(t).items()}
            else:
                with torch.no_grad():
                    rows = [trainer.batch_loss(s, t)[0] for s in range(args.batches)]
                mean = {k: np.mean([float(r[k]) for r in rows]) for k in ("loss", "loss_palm", "loss_q")}
            label = "U(0,1)" if t is None else f"{t:.3f}"
            print(f"{path:40s} {label:>6s} {mean['loss']:8.4f} {mean['loss_palm']:8.4f} {mean['loss_q']:8.4f}")
        for k in (int(k) for k in args.endpoint_steps.split(",") if k):
            if not args.val_objects:
                raise SystemExit("--endpoint-steps needs --val-objects")
            err = trainer.validation_endpoint_error(k)
            print(f"{path:40s} {'K=' + str(k):>6s} endpoint {err['val_endpoint_palm'] + err['val_endpoint_q']:8.4f} "
                  f"{err['val_endpoint_palm']:8.4f} {err['val_endpoint_q']:8.4f}")


if __name__ == "__main__":
    main()
