#!/usr/bin/env python
"""Does a DRO-Grasp checkpoint use its latent? (issue 36; docs/baselines.md, the v3 retrain)

On the run's own held-out batches (the trainer's split and draws), D's mean absolute error with z
from the posterior (as in training), at the posterior's mean, from the prior N(0, I) (as at
inference) and at z = 0; the KL per sample, and the active units (latent dimensions whose
posterior mean varies across samples by more than 0.01 in variance: Burda et al. 2016, the
usual measure of posterior collapse). A used latent shows as prior error above posterior error
and active units above 0.

    python scripts/measurements/dro_latent_use.py training-state/dro_grasp/v3-cpu --checkpoint best.pt --batches 16
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from baselines.dro_grasp.checkpoint import load_model  # noqa: E402
from baselines.dro_grasp.config import DROTrainConfig  # noqa: E402
from baselines.dro_grasp.losses import d_loss  # noqa: E402
from baselines.dro_grasp.train import DROTrainer, _seed  # noqa: E402

ACTIVE_VARIANCE = 0.01


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("state", type=Path, help="a DRO-Grasp state folder (config.json, last.pt, best.pt)")
    ap.add_argument("--checkpoint", default="best.pt", help="the weights, in the state folder or a path")
    ap.add_argument("--batches", type=int, default=16, help="held-out batches (the trainer's first ones)")
    args = ap.parse_args()

    settings = json.loads((args.state / "config.json").read_text())["train"]
    cfg = DROTrainConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in settings.items()})
    trainer = DROTrainer(cfg)
    path = args.checkpoint if Path(args.checkpoint).is_file() else args.state / args.checkpoint
    model, info = load_model(path)
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(_seed(cfg.seed, 1))
    prior = torch.Generator().manual_seed(_seed(cfg.seed, 2))
    errors: dict[str, list[float]] = {"posterior": [], "posterior mean": [], "prior": [], "zero": []}
    mus, kls = [], []
    with torch.no_grad():
        for _ in range(args.batches):
            b = trainer.val_sampler.sample(trainer.mcfg.batch_size, gen)
            out = model(b.robot_pc, b.object_pc, b.target_pc, generator=gen)
            mu, logvar = out["mu"], out["logvar"]
            mus.append(mu)
            kls.append(-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(-1))
            zs = {"posterior mean": mu, "prior": torch.randn(mu.shape, generator=prior), "zero": torch.zeros_like(mu)}
            errors["posterior"].append(float(d_loss(out["D"], b.D_gt)))
            for name, z in zs.items():
                errors[name].append(float(d_loss(model(b.robot_pc, b.object_pc, z=z)["D"], b.D_gt)))
    mu = torch.cat(mus)
    active = int((mu.var(dim=0) > ACTIVE_VARIANCE).sum())
    print(f"{path}: step {info.step}, {len(mu)} held-out samples")
    print("| z | D mean abs. error (m) |\n|---|---|")
    for name, v in errors.items():
        print(f"| {name} | {np.mean(v):.5f} |")
    print(f"\nKL per sample {float(torch.cat(kls).mean()):.4g} nats; active units {active} of {mu.shape[1]} "
          f"(posterior-mean variance > {ACTIVE_VARIANCE}; largest {float(mu.var(dim=0).max()):.3g})")


if __name__ == "__main__":
    main()
