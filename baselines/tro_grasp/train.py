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
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.common.train_log import append_record, loss_summary, read_log, validation_summary
from baselines.tro_grasp.checkpoint import export_checkpoint, read_checkpoint, save_checkpoint
from baselines.tro_grasp.cli import TROTrainConfig, adapt_config
from baselines.tro_grasp.config import TROConfig
from baselines.tro_grasp.data import TROSampler
from baselines.tro_grasp.diffusion import GraphBatch, training_loss
from baselines.tro_grasp.network import build_model, count_parameters
from ggn_bench.data.training_set import TrainingSet, read_grasps, split_objects
from ggn_bench.errors import GGNError

TERMS = ("total", "trans", "rot")
VQ_TERMS = ("total", "chamfer", "embedding", "perplexity")
RESUME_FREE = {"out", "max_minutes", "threads", "device", "checkpoint_every", "log_every", "data", "steps"}


@dataclass
class TrainResult:
    out: Path
    step: int
    last_loss: float
    stopped_early: bool


def pick_device(name: str) -> torch.device:
    """``auto``: CUDA when available, else the CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _to(batch: GraphBatch, device: torch.device) -> GraphBatch:
    if device.type == "cpu":
        return batch
    return dataclasses.replace(batch, **{f.name: getattr(batch, f.name).to(device)
                                         for f in dataclasses.fields(batch) if getattr(batch, f.name) is not None})


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


class TROTrainer:
    """VQ-VAE then diffusion training on several hands.  ``data`` / ``hands`` may be given directly
    (tests); ``model_config`` overrides the budget's network (tests use tiny ones)."""

    def __init__(self, cfg: TROTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: TROConfig | None = None) -> None:
        from ggn_bench.hands import load_hand

        self.cfg = cfg
        torch.set_num_threads(cfg.threads)
        self.hands = hands or {h: load_hand(h) for h in cfg.hands}
        if data is None:
            df = read_grasps(cfg.data, hands=cfg.hands, require_success=cfg.require_success,
                             max_penetration_mm=cfg.max_penetration_mm)
            data = TrainingSet.from_frame(df, dofs={h: m.dof for h, m in self.hands.items()})
        self.data = data
        train_pairs, val_pairs = split_objects(data, cfg.val_objects, cfg.seed)
        self.train_hands = [h for h in cfg.hands if train_pairs.get(h)]
        if not self.train_hands:
            raise GGNError(f"no usable training grasps for hands {', '.join(cfg.hands)} in {', '.join(cfg.data)}")
        if model_config is None:
            self.mcfg, self.budget = cfg.model_config(), cfg.budget
        else:
            self.mcfg = adapt_config(model_config, cfg.batch, cfg.vqvae_steps, cfg.seed)
            self.budget = model_config.name
        self.sampler = TROSampler({h: train_pairs[h] for h in self.train_hands}, data.objects, self.hands, self.mcfg)
        val = {h: val_pairs[h] for h in self.train_hands if val_pairs.get(h)}
        self.val_sampler = (TROSampler(val, data.objects, self.hands, self.mcfg, graphs=self.sampler.graphs)
                            if val else None)
        self.device = pick_device(cfg.device)
        self.model = build_model(self.mcfg, seed=cfg.seed).to(self.device)
        self.vq_params = list(self.model.vqvae.parameters())
        self.diff_params = [p for n, p in self.model.named_parameters() if not n.startswith("vqvae.")]
        m = self.mcfg
        self.vq_opt = torch.optim.AdamW(self.vq_params, lr=m.vqvae_lr, betas=m.vqvae_betas,
                                        weight_decay=m.vqvae_weight_decay)
        self.opt = torch.optim.Adam(self.diff_params, lr=m.lr)
        self.epoch_steps = max(1, math.ceil(self.sampler.num_grasps / m.batch_size))
        self.gen = torch.Generator().manual_seed(_seed(cfg.seed, 0))
        self.step = 0
        self.best_val = float("inf")
        self.out = Path(cfg.out)

    @property
    def total_steps(self) -> int:
        return self.cfg.vqvae_steps + self.cfg.steps

    @property
    def num_parameters(self) -> int:
        return count_parameters(self.model)

    def lr_at(self, diffusion_step: int) -> float:
        """StepLR: lr x gamma every ``lr_step_epochs`` epochs of ``epoch_steps`` steps."""
        m = self.mcfg
        return m.lr * m.lr_gamma ** (diffusion_step // (m.lr_step_epochs * self.epoch_steps))

    # ---- state -------------------------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out / "last.pt"

    def save(self, log_summary: dict | None = None) -> Path:
        state = {"optimizer": self.opt.state_dict(), "vqvae_optimizer": self.vq_opt.state_dict(),
                 "generator": self.gen.get_state(), "best_val": self.best_val}
        return save_checkpoint(self.checkpoint_path, self.model, budget=self.budget,
                               hands={h: self.hands[h].spec.content_hash() for h in self.train_hands},
                               data_hash=self.data.hash, step=self.step, train_config=self.cfg.to_dict(),
                               log_summary=log_summary, training_state=state)

    def resume(self) -> bool:
        """Continue from ``last.pt`` when it exists; refuses one of other data, config or settings."""
        path = self.checkpoint_path
        if not path.is_file():
            return False
        doc = read_checkpoint(path)
        if doc["data_hash"] != self.data.hash:
            raise GGNError(f"{path}: trained on data {doc['data_hash']}, the data now hashes to {self.data.hash}; "
                           f"use a new --out to start over")
        theirs, ours = doc.get("train_config", {}), self.cfg.to_dict()
        differ = sorted(k for k in ours if k not in RESUME_FREE and theirs.get(k) != ours[k])
        if differ:
            raise GGNError(f"{path}: was trained with other settings "
                           f"({', '.join(f'{k}={theirs.get(k)!r}' for k in differ)}); "
                           f"resume with the same ones or use a new --out")
        mine = self.mcfg.to_dict()
        fields = sorted(k for k in mine if doc["tro_config"].get(k) != mine[k])
        if fields or doc.get("budget") != self.budget:
            raise GGNError(f"{path}: was trained with another TRO-Grasp config (budget {doc.get('budget')}"
                           f"{', differing in ' + ', '.join(fields) if fields else ''}); resume with the same "
                           f"--budget/--batch/--vqvae-steps or use a new --out")
        self.model.load_state_dict(doc["model"])  # copies into the model's device
        ts = doc["training_state"]
        self.opt.load_state_dict(ts["optimizer"])
        self.vq_opt.load_state_dict(ts["vqvae_optimizer"])
        self.gen.set_state(ts["generator"])
        self.best_val = float(ts.get("best_val", float("inf")))
        self.step = int(doc["step"])
        return True

    # ---- steps -------------------------------------------------------------------------------------
    def train_step(self) -> dict[str, float]:
        """One optimiser step (VQ-VAE while ``step < vqvae_steps``, else diffusion)."""
        t0 = time.perf_counter()
        if self.step < self.cfg.vqvae_steps:
            self.model.vqvae.train()
            pcs = self.sampler.vqvae_clouds(self.mcfg.vqvae_batch_size, self.gen).to(self.device)
            terms = self.model.vqvae.pretrain_loss(pcs)
            self.vq_opt.zero_grad(set_to_none=True)
            terms["total"].backward()
            self.vq_opt.step()
            rec = {f"vq_{k}": float(terms[k].detach()) for k in VQ_TERMS}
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
            rec = {k: float(terms[k].detach()) for k in TERMS} | {"lr": lr}
        self.step += 1
        return rec | {"seconds": time.perf_counter() - t0}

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

    # ---- the loop ------------------------------------------------------------------------------------
    def run(self, resume: bool = False, progress: Callable[[dict], None] | None = None,
            until: int | None = None) -> TrainResult:
        """Train to ``vqvae_steps + steps`` (or step ``until``, or ``max_minutes``), saving on the way."""
        cfg = self.cfg
        end = self.total_steps if until is None else min(until, self.total_steps)
        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.resume()
        (self.out / "config.json").write_text(json.dumps(
            {"train": cfg.to_dict(), "tro_config": self.mcfg.to_dict(), "budget": self.budget}, indent=2))
        (self.out / "data.json").write_text(json.dumps(self.data.summary(), indent=2, sort_keys=True))
        log_path = self.out / "log.jsonl"
        t_start = time.perf_counter()
        window: list[dict[str, float]] = []
        last: dict[str, float] = {"total": float("nan")}
        stopped = False
        while self.step < end:
            last = self.train_step()
            window.append(last)
            stage_end = self.step == cfg.vqvae_steps
            if self.step % cfg.log_every == 0 or self.step == end or stage_end:
                rec = _window_record(self.step, window, cfg.vqvae_steps, self.mcfg.batch_size)
                append_record(log_path, rec)
                if progress:
                    progress(rec)
                window = []
            out_of_time = cfg.max_minutes is not None and time.perf_counter() - t_start > 60 * cfg.max_minutes
            if self.step % cfg.checkpoint_every == 0 or self.step == end or out_of_time or stage_end:
                self.checkpoint(log_path, progress)
            if out_of_time and self.step < end:
                stopped = True
                break
        if not (self.out / "model.pt").is_file():
            self.checkpoint(log_path, progress)
        return TrainResult(self.out, self.step, last.get("total", last.get("vq_total", float("nan"))), stopped)

    def checkpoint(self, log_path: Path, progress: Callable[[dict], None] | None = None) -> None:
        """Validate (stage 2), save ``last.pt``, export ``model.pt`` and, on a new best, ``best.pt``."""
        new_best = False
        if self.step > self.cfg.vqvae_steps:
            val = self.validation_loss()
            if val:
                rec = {"step": self.step, **val}
                append_record(log_path, rec)
                if progress:
                    progress(rec)
                new_best = val["val_total"] < self.best_val
                self.best_val = min(self.best_val, val["val_total"])
        summary = summarize_log(log_path)
        self.save(summary)
        export_checkpoint(self.checkpoint_path, self.out / "model.pt")
        if new_best:
            export_checkpoint(self.checkpoint_path, self.out / "best.pt")
        (self.out / "log_summary.json").write_text(json.dumps(summary, indent=2))


def _window_record(step: int, window: list[dict[str, float]], vqvae_steps: int, batch: int) -> dict[str, Any]:
    keys = [k for k in window[-1] if k != "seconds"]
    rows = [w for w in window if all(k in w for k in keys)]
    seconds = sum(w["seconds"] for w in window)
    return {"step": step, "stage": 1 if step <= vqvae_steps else 2,
            **{k: float(np.mean([w[k] for w in rows])) for k in keys},
            "s_per_step": round(seconds / len(window), 4),
            "samples_per_s": round(batch * len(window) / max(seconds, 1e-9), 2)}


def summarize_log(path: Path) -> dict:
    log = read_log(path)
    out: dict[str, Any] = {}
    vq = [r for r in log if "vq_total" in r]
    if vq:
        out |= {"vqvae_records": len(vq), "vqvae_first_chamfer": vq[0]["vq_chamfer"],
                "vqvae_last_chamfer": vq[-1]["vq_chamfer"], "vqvae_last_perplexity": vq[-1]["vq_perplexity"]}
    return out | loss_summary(log) | validation_summary(log)
