"""DRO-Grasp stage-2 training (docs/baselines.md 1.4), optionally after stage-1 pretraining (1.3).

Upstream recipe (``configs/train.yaml``, ``model/module.py:33-114``, ``train.py``): Adam 1e-4,
constant; gradient-norm clip 0.1; a NaN gradient is dropped for that step; loss = 0.01 KL + L1(D)
+ 0.01 SE(3) + depth; each dataset item is a batch of 8 (x 8 GPUs with DDP).  The project's
conventions (as for GraspGraphNet): held-out objects (``split_objects``) give a validation loss
at every checkpoint and ``best.pt``; ``last.pt`` carries the optimiser(s) and the data
generator's state, so a resumed run takes exactly the steps an uninterrupted one would;
``log.jsonl`` holds the loss records; ``--max-minutes`` stops and saves.

Determinism: every draw of a step (hands, grasps, object points, noise, initial poses, the
posterior's eps) comes from one ``torch.Generator``; dropout uses the global RNG, reseeded per
step from that generator inside ``torch.random.fork_rng`` (the caller's global RNG is untouched).

Deviations (also in the checkpoint's ``DROConfig.deviations``): one process, effective batch
``batch`` (upstream 64); a run is ``steps`` optimiser steps, not 200 epochs; stage-1 pretraining
is off by default (``pretrain_steps`` 0), and then the robot encoder is trained end to end in
stage 2 (upstream's setting without a pretrained encoder, ``network.py:54-55``) instead of being
frozen; with ``pretrain_steps`` > 0 it is pretrained on the training grasps (upstream: MultiDex)
with its own Adam and then detached, as upstream.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from baselines.dro_grasp import checkpoint
from baselines.dro_grasp.config import DROConfig, DROTrainConfig
from baselines.dro_grasp.data import DROBatch, DROSampler
from baselines.dro_grasp.losses import d_loss, drop_nan_gradients, pretrain_loss, training_losses
from baselines.dro_grasp.network import build_model
from ggn_bench.api import TrainingLoop, TrainingSet, TrainResult, read_log

__all__ = ["DROTrainer", "TrainResult", "read_log"]

TERMS = ("total", "kl", "d", "se3", "depth")


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


class DROTrainer(TrainingLoop):
    """Stage-2 (and optional stage-1) DRO-Grasp training on several hands.

    ``data`` / ``hands`` may be given directly (tests); ``model_config`` overrides the budget's
    network (tests use tiny ones; the run then records ``model_config.name`` as its budget)."""

    method, title, checkpoints, config_key = "dro_grasp", "DRO-Grasp", checkpoint, "dro_config"
    config_options = "--budget/--batch/--pretrain-steps"

    def __init__(self, cfg: DROTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: DROConfig | None = None) -> None:
        super().__init__(cfg)
        train_pairs, val_pairs = self.take_data(data, hands)
        self.mcfg, self.budget = cfg.model_config(model_config), model_config.name if model_config else cfg.budget
        n_r, n_o = self.mcfg.n_robot_points, self.mcfg.n_object_points
        self.sampler = DROSampler({h: train_pairs[h] for h in self.train_hands}, self.data.objects, self.hands,
                                  n_r, n_o)
        clouds = {h.name: h.cloud for h in self.sampler.hand_data}
        val = {h: val_pairs[h] for h in self.train_hands if val_pairs.get(h)}
        self.val_sampler = DROSampler(val, self.data.objects, self.hands, n_r, n_o, clouds=clouds) if val else None
        self.model = build_model(self.mcfg, seed=cfg.seed)
        self.warm_start()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.mcfg.lr)
        self.pre_opt = (torch.optim.Adam(self.model.robot_encoder.parameters(), lr=self.mcfg.pretrain_lr)
                        if cfg.pretrain_steps else None)
        self.gen = torch.Generator().manual_seed(_seed(cfg.seed, 0))

    @property
    def total_steps(self) -> int:
        return self.cfg.pretrain_steps + self.cfg.steps

    # ---- hooks of the shared loop --------------------------------------------------------------------
    def warm_start(self) -> dict[str, Any] | None:
        """As the shared loop's; and a source run that is past the same stage-1 pretraining has
        done this run's stage 1: the run starts at stage 2 (step ``pretrain_steps``) from its
        weights, so a stage-2 setting (``kl_free_bits``) is tried without pretraining again."""
        doc = super().warm_start()
        pre = self.cfg.pretrain_steps
        if doc is not None and pre and doc.get("train_config", {}).get("pretrain_steps") == pre and doc["step"] >= pre:
            self.step = pre
        return doc

    def training_state(self) -> dict[str, Any]:
        state = {"optimizer": self.opt.state_dict(), "generator": self.gen.get_state()}
        if self.pre_opt is not None:
            state["pretrain_optimizer"] = self.pre_opt.state_dict()
        return state

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.opt.load_state_dict(state["optimizer"])
        if self.pre_opt is not None and "pretrain_optimizer" in state:
            self.pre_opt.load_state_dict(state["pretrain_optimizer"])
        self.gen.set_state(state["generator"])

    def validates_now(self) -> bool:
        return self.step > self.cfg.pretrain_steps  # the held-out loss is a stage-2 quantity

    def record_extra(self) -> dict[str, Any]:
        return {"stage": 1 if self.step <= self.cfg.pretrain_steps else 2}

    # ---- steps -------------------------------------------------------------------------------------
    def batch_losses(self, batch: DROBatch, gen: torch.Generator) -> dict[str, torch.Tensor]:
        """The weighted stage-2 terms of one batch (posterior z, eps from ``gen``)."""
        out = self.model(batch.robot_pc, batch.object_pc, batch.target_pc, generator=gen)
        return training_losses(out, D_gt=batch.D_gt, object_pc=batch.object_pc, target_robot_pc=batch.target_pc,
                               link_points=batch.link_points, link_index=batch.link_index, n_links=batch.n_links,
                               surface_points=batch.surface_points, surface_normals=batch.surface_normals,
                               cfg=self.mcfg, kl_free_bits=self.cfg.kl_free_bits)

    def optimise(self) -> dict[str, float]:
        """One optimiser step (stage 1 while ``step < pretrain_steps``, else stage 2)."""
        self.model.train()
        if self.step < self.cfg.pretrain_steps:
            v1, v2 = self.sampler.pretrain_views(self.mcfg.pretrain_batch_size, self.gen)
            loss, order = pretrain_loss(self.model.robot_encoder, v1, v2, self.mcfg.pretrain_temperature)
            self.pre_opt.zero_grad(set_to_none=True)
            loss.backward()
            dropped = drop_nan_gradients(self.model.robot_encoder)
            self.pre_opt.step()
            rec = {"pretrain_loss": float(loss.detach()), "pretrain_order": float(order)}
        else:
            batch = self.sampler.sample(self.mcfg.batch_size, self.gen)
            dropout_seed = int(torch.randint(2**62, (1,), generator=self.gen))
            self.opt.zero_grad(set_to_none=True)
            try:
                with torch.random.fork_rng(devices=[]):
                    torch.manual_seed(dropout_seed)
                    terms = self.batch_losses(batch, self.gen)
                    terms["total"].backward()
            except torch.linalg.LinAlgError:
                # non-finite points reach an SVD / solve, which raises on CPU (on CUDA they give
                # NaN, and the guard below drops every gradient): the step is skipped alike
                self.opt.zero_grad(set_to_none=True)
                terms = {k: torch.tensor(float("nan")) for k in TERMS}
            dropped = drop_nan_gradients(self.model)  # module.py:96-103, before the clip
            if terms["total"].isnan():
                dropped = max(dropped, 1)
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.mcfg.grad_clip_norm)
            self.opt.step()
            rec = {k: float(terms[k].detach()) for k in TERMS}
        return rec | {"nan_dropped": dropped, "samples": self.mcfg.batch_size}

    @torch.no_grad()
    def validation_loss(self) -> dict[str, float]:
        """Mean stage-2 terms over ``val_batches`` held-out batches, eval mode; the same draws every
        time (a fixed generator), so values compare across checkpoints."""
        if self.val_sampler is None or self.cfg.val_batches < 1:
            return {}
        self.model.eval()
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 1))
        prior_gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 2))  # gen's draws stay as they were
        rows, d_prior = [], []
        for _ in range(self.cfg.val_batches):
            batch = self.val_sampler.sample(self.mcfg.batch_size, gen)
            rows.append(self.batch_losses(batch, gen))
            d_prior.append(float(d_loss(self.model(batch.robot_pc, batch.object_pc, generator=prior_gen)["D"],
                                        batch.D_gt)))
        self.model.train()
        # val_d_prior: D's error with z drawn from the prior, as at inference; what it exceeds val_d
        # (z from the posterior) by is what the latent carries about the grasp (0: a collapsed latent)
        return {f"val_{k}": float(np.mean([float(r[k]) for r in rows])) for k in TERMS} | {
            "val_d_prior": float(np.mean(d_prior))}
