"""TRO-Grasp training: VQ-VAE pretraining, then the graph diffusion model (docs/baselines.md 2.3).

Stage 1 (``vqvae_steps``; upstream's ``vqvae.ckpt`` is not published, so it is trained here): the
VQ-VAE autoencodes ``vqvae_target_points`` surface points of the training objects (Chamfer +
codebook loss; AdamW 5e-4, betas (0.95, 0.999), weight decay 1e-6 as ``fracture_ae.py:83-89``).
Stage 2 (``steps``): the VQ-VAE is frozen (eval mode, no gradients) and the link-token MLP and
the denoiser train on the DDPM noise loss (``tro_graph.py:150-336``): Adam 1e-4, StepLR x0.8
every 20 epochs (``train.yaml:64-72``, ``train.py:55-106``), an epoch being ceil(grasps / batch)
steps of this data.  The project's conventions (as for GraspGraphNet and DRO-Grasp): held-out
objects (``split_objects``) give a held-out loss at every stage-2 checkpoint and ``best.pt``;
``last.pt`` carries both optimisers and the data generator's state, so a resumed run takes
exactly the steps an uninterrupted one would; ``log.jsonl``; ``--max-minutes`` stops and saves.

Determinism: every draw of a step (hands, grasps, object points, noise, timesteps, eps) comes
from one CPU ``torch.Generator``; the model has no dropout.  ``device`` (cpu, cuda, auto) moves
the model and each batch; the draws are made on the CPU and moved, so they do not depend on it
(the GPU path is untested on the development machine, which has no GPU).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch

from baselines.tro_grasp import checkpoint
from baselines.tro_grasp.config import TROConfig, TROTrainConfig
from baselines.tro_grasp.data import TROSampler
from baselines.tro_grasp.diffusion import GraphBatch, training_loss
from baselines.tro_grasp.network import build_model
from ggn_bench.api import (
    TrainingLoop,
    TrainingSet,
    TrainResult,
    loss_summary,
    pick_device,
    read_log,
    validation_summary,
)

__all__ = ["TROTrainer", "TrainResult", "pick_device", "read_log"]

TERMS = ("total", "trans", "rot")
VQ_TERMS = ("total", "chamfer", "embedding", "perplexity")


def _to(batch: GraphBatch, device: torch.device) -> GraphBatch:
    if device.type == "cpu":
        return batch
    return dataclasses.replace(batch, **{f.name: getattr(batch, f.name).to(device)
                                         for f in dataclasses.fields(batch) if getattr(batch, f.name) is not None})


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


class TROTrainer(TrainingLoop):
    """VQ-VAE then diffusion training on several hands.  ``data`` / ``hands`` may be given directly
    (tests); ``model_config`` overrides the budget's network (tests use tiny ones)."""

    method, title, checkpoints, config_key = "tro_grasp", "TRO-Grasp", checkpoint, "tro_config"
    config_options = "--budget/--batch/--vqvae-steps"

    def __init__(self, cfg: TROTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: TROConfig | None = None) -> None:
        super().__init__(cfg)
        train_pairs, val_pairs = self.take_data(data, hands)
        self.mcfg, self.budget = cfg.model_config(model_config), model_config.name if model_config else cfg.budget
        objects = self.data.objects
        self.sampler = TROSampler({h: train_pairs[h] for h in self.train_hands}, objects, self.hands, self.mcfg)
        val = {h: val_pairs[h] for h in self.train_hands if val_pairs.get(h)}
        self.val_sampler = (TROSampler(val, objects, self.hands, self.mcfg, graphs=self.sampler.graphs)
                            if val else None)
        self.device = pick_device(cfg.device)
        self.model = build_model(self.mcfg, seed=cfg.seed).to(self.device)
        self.warm_start()
        self.vq_params = list(self.model.vqvae.parameters())
        self.diff_params = [p for n, p in self.model.named_parameters() if not n.startswith("vqvae.")]
        m = self.mcfg
        self.vq_opt = torch.optim.AdamW(self.vq_params, lr=m.vqvae_lr, betas=m.vqvae_betas,
                                        weight_decay=m.vqvae_weight_decay)
        self.opt = torch.optim.Adam(self.diff_params, lr=m.lr)
        self.epoch_steps = max(1, math.ceil(self.sampler.num_grasps / m.batch_size))
        self.gen = torch.Generator().manual_seed(_seed(cfg.seed, 0))
        # VQ-VAE steps since each code was last picked (for --vq-restart-after)
        self.code_idle = torch.zeros(self.mcfg.vq_codebook, dtype=torch.long)

    @property
    def total_steps(self) -> int:
        return self.cfg.vqvae_steps + self.cfg.steps

    def lr_at(self, diffusion_step: int) -> float:
        """StepLR: lr x gamma every ``lr_step_epochs`` epochs of ``epoch_steps`` steps."""
        m = self.mcfg
        return m.lr * m.lr_gamma ** (diffusion_step // (m.lr_step_epochs * self.epoch_steps))

    # ---- hooks of the shared loop --------------------------------------------------------------------
    def training_state(self) -> dict[str, Any]:
        return {"optimizer": self.opt.state_dict(), "vqvae_optimizer": self.vq_opt.state_dict(),
                "generator": self.gen.get_state(), "code_idle": self.code_idle.clone()}

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.opt.load_state_dict(state["optimizer"])
        self.vq_opt.load_state_dict(state["vqvae_optimizer"])
        self.gen.set_state(state["generator"])
        if "code_idle" in state:
            self.code_idle = state["code_idle"].clone()

    def validates_now(self) -> bool:
        return self.step > self.cfg.vqvae_steps  # the held-out loss is a diffusion quantity

    def boundary(self) -> bool:
        return self.step == self.cfg.vqvae_steps  # the VQ-VAE stage ends

    def record_extra(self) -> dict[str, Any]:
        extra: dict[str, Any] = {"stage": 1 if self.step <= self.cfg.vqvae_steps else 2}
        if self.step == self.cfg.vqvae_steps > 0:  # the VQ-VAE stage's last record: what the denoiser will see
            extra |= self.codebook_usage()
        return extra

    def summarize(self, rows: list[dict]) -> dict[str, Any]:
        return summarize_rows(rows)

    # ---- steps -------------------------------------------------------------------------------------
    def optimise(self) -> dict[str, float]:
        """One optimiser step (VQ-VAE while ``step < vqvae_steps``, else diffusion)."""
        if self.step < self.cfg.vqvae_steps:
            self.model.vqvae.train()
            pcs = self.sampler.vqvae_clouds(self.mcfg.vqvae_batch_size, self.gen).to(self.device)
            terms = self.model.vqvae.pretrain_loss(pcs)
            self.vq_opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            self.vq_opt.step()
            rec = {f"vq_{k}": float(terms[k].detach()) for k in VQ_TERMS} | {"samples": self.mcfg.vqvae_batch_size}
            if self.cfg.vq_restart_after:
                rec["vq_restarted"] = self.restart_idle_codes(terms["indices"], terms["tokens"])
        else:
            self.model.train()
            self.model.vqvae.eval()  # frozen: eval-mode BN (a recorded deviation)
            lr = self.lr_at(self.step - self.cfg.vqvae_steps)
            for g in self.opt.param_groups:
                g["lr"] = lr
            batch = _to(self.sampler.sample(self.mcfg.batch_size, self.gen), self.device)
            terms = training_loss(self.model, batch, self.gen)
            self.opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            self.opt.step()
            rec = {k: float(terms[k].detach()) for k in TERMS} | {"lr": lr, "samples": self.mcfg.batch_size}
        return rec

    def restart_idle_codes(self, indices: torch.Tensor, tokens: torch.Tensor) -> int:
        """Count the steps since each code was picked; move those idle for ``vq_restart_after``
        steps onto this batch's encoder tokens (drawn from the run's generator, so a resumed run
        restarts the same codes). Returns how many moved."""
        used = torch.zeros_like(self.code_idle, dtype=torch.bool)
        used[indices.cpu()] = True
        self.code_idle = torch.where(used, 0, self.code_idle + 1)
        idle = torch.nonzero(self.code_idle >= self.cfg.vq_restart_after).flatten()
        self.model.vqvae.vector_quantization.restart(idle, tokens, self.gen)
        self.code_idle[idle] = 0
        return len(idle)

    @torch.no_grad()
    def codebook_usage(self) -> dict[str, float]:
        """The codes the frozen encoder (eval mode, as in stage 2) gives the training objects:
        how many distinct codes, and the perplexity over all their tokens (a fixed draw of
        ``n_object_points`` points per object, normalised as downstream)."""
        vq = self.model.vqvae
        was_training = vq.training
        vq.eval()
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 2))
        names = sorted(self.sampler.pools)
        indices = []
        for start in range(0, len(names), 16):
            pcs = torch.stack([self.sampler.object_cloud(n, self.mcfg.n_object_points, gen, noise=0.0)
                               for n in names[start:start + 16]])
            normal, _, _ = self.model.normalize_pc(pcs)
            indices.append(vq.encode(normal.to(self.device))["indices"].cpu())
        idx = torch.cat(indices)
        p = torch.bincount(idx, minlength=self.mcfg.vq_codebook).double() / len(idx)
        vq.train(was_training)
        return {"vq_codes_used": int((p > 0).sum()),
                "vq_objects_perplexity": float(torch.exp(-(p * torch.log(p + 1e-12)).sum()))}

    @torch.no_grad()
    def validation_loss(self) -> dict[str, float]:
        """Mean diffusion loss over ``val_batches`` held-out batches in eval mode, the same draws
        (objects, grasps, timesteps, noise) every time, so values compare across checkpoints."""
        if self.val_sampler is None or self.cfg.val_batches < 1:
            return {}
        self.model.eval()
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 1))
        rows = [training_loss(self.model, _to(self.val_sampler.sample(self.mcfg.batch_size, gen), self.device), gen)
                for _ in range(self.cfg.val_batches)]
        return {f"val_{k}": float(np.mean([float(r[k]) for r in rows])) for k in TERMS}


def summarize_rows(log: list[dict]) -> dict:
    """The VQ-VAE stage's first and last records, then the diffusion loss and the held-out loss."""
    out: dict[str, Any] = {}
    vq = [r for r in log if "vq_total" in r]
    if vq:
        out |= {"vqvae_records": len(vq), "vqvae_first_chamfer": vq[0]["vq_chamfer"],
                "vqvae_last_chamfer": vq[-1]["vq_chamfer"], "vqvae_last_perplexity": vq[-1]["vq_perplexity"]}
        if used := [r for r in vq if "vq_codes_used" in r]:
            out |= {"vqvae_codes_used": used[-1]["vq_codes_used"],
                    "vqvae_objects_perplexity": used[-1]["vq_objects_perplexity"]}
    return out | loss_summary(log) | validation_summary(log)
