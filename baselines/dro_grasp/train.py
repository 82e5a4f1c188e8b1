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

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from baselines.common.train_log import append_record, loss_summary, read_log, validation_summary
from baselines.dro_grasp.checkpoint import export_checkpoint, read_checkpoint, save_checkpoint
from baselines.dro_grasp.cli import DROTrainConfig, adapt_config
from baselines.dro_grasp.config import DROConfig
from baselines.dro_grasp.data import DROBatch, DROSampler
from baselines.dro_grasp.losses import drop_nan_gradients, pretrain_loss, training_losses
from baselines.dro_grasp.network import build_model, count_parameters
from ggn_bench.data.training_set import TrainingSet, read_grasps, split_objects
from ggn_bench.errors import GGNError

TERMS = ("total", "kl", "d", "se3", "depth")
# settings that may change between the sessions of one resumed run
RESUME_FREE = {"out", "max_minutes", "threads", "checkpoint_every", "log_every", "data", "steps"}


@dataclass
class TrainResult:
    out: Path
    step: int
    last_loss: float
    stopped_early: bool


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


class DROTrainer:
    """Stage-2 (and optional stage-1) DRO-Grasp training on several hands.

    ``data`` / ``hands`` may be given directly (tests); ``model_config`` overrides the budget's
    network (tests use tiny ones; the run then records ``model_config.name`` as its budget)."""

    def __init__(self, cfg: DROTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: DROConfig | None = None) -> None:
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
            self.mcfg = adapt_config(model_config, cfg.batch, cfg.pretrain_steps, cfg.seed)
            self.budget = model_config.name
        n_r, n_o = self.mcfg.n_robot_points, self.mcfg.n_object_points
        self.sampler = DROSampler({h: train_pairs[h] for h in self.train_hands}, data.objects, self.hands, n_r, n_o)
        clouds = {h.name: h.cloud for h in self.sampler.hand_data}
        val = {h: val_pairs[h] for h in self.train_hands if val_pairs.get(h)}
        self.val_sampler = DROSampler(val, data.objects, self.hands, n_r, n_o, clouds=clouds) if val else None
        self.model = build_model(self.mcfg, seed=cfg.seed)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.mcfg.lr)
        self.pre_opt = (torch.optim.Adam(self.model.robot_encoder.parameters(), lr=self.mcfg.pretrain_lr)
                        if cfg.pretrain_steps else None)
        self.gen = torch.Generator().manual_seed(_seed(cfg.seed, 0))
        self.step = 0
        self.best_val = float("inf")
        self.out = Path(cfg.out)

    @property
    def total_steps(self) -> int:
        return self.cfg.pretrain_steps + self.cfg.steps

    @property
    def num_parameters(self) -> int:
        return count_parameters(self.model)

    # ---- state -------------------------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out / "last.pt"

    def save(self, log_summary: dict | None = None) -> Path:
        state = {"optimizer": self.opt.state_dict(), "generator": self.gen.get_state(), "best_val": self.best_val}
        if self.pre_opt is not None:
            state["pretrain_optimizer"] = self.pre_opt.state_dict()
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
        fields = sorted(k for k in mine if doc["dro_config"].get(k) != mine[k])
        if fields or doc.get("budget") != self.budget:
            raise GGNError(f"{path}: was trained with another DRO-Grasp config (budget {doc.get('budget')}"
                           f"{', differing in ' + ', '.join(fields) if fields else ''}); resume with the same "
                           f"--budget/--batch/--pretrain-steps or use a new --out")
        self.model.load_state_dict(doc["model"])
        ts = doc["training_state"]
        self.opt.load_state_dict(ts["optimizer"])
        if self.pre_opt is not None and "pretrain_optimizer" in ts:
            self.pre_opt.load_state_dict(ts["pretrain_optimizer"])
        self.gen.set_state(ts["generator"])
        self.best_val = float(ts.get("best_val", float("inf")))
        self.step = int(doc["step"])
        return True

    # ---- steps -------------------------------------------------------------------------------------
    def batch_losses(self, batch: DROBatch, gen: torch.Generator) -> dict[str, torch.Tensor]:
        """The weighted stage-2 terms of one batch (posterior z, eps from ``gen``)."""
        out = self.model(batch.robot_pc, batch.object_pc, batch.target_pc, generator=gen)
        return training_losses(out, D_gt=batch.D_gt, object_pc=batch.object_pc, target_robot_pc=batch.target_pc,
                               link_points=batch.link_points, link_index=batch.link_index, n_links=batch.n_links,
                               surface_points=batch.surface_points, surface_normals=batch.surface_normals,
                               cfg=self.mcfg)

    def train_step(self) -> dict[str, float]:
        """One optimiser step (stage 1 while ``step < pretrain_steps``, else stage 2)."""
        self.model.train()
        t0 = time.perf_counter()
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
        self.step += 1
        return rec | {"nan_dropped": dropped, "seconds": time.perf_counter() - t0}

    @torch.no_grad()
    def validation_loss(self) -> dict[str, float]:
        """Mean stage-2 terms over ``val_batches`` held-out batches, eval mode; the same draws every
        time (a fixed generator), so values compare across checkpoints."""
        if self.val_sampler is None or self.cfg.val_batches < 1:
            return {}
        self.model.eval()
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 1))
        rows = [self.batch_losses(self.val_sampler.sample(self.mcfg.batch_size, gen), gen)
                for _ in range(self.cfg.val_batches)]
        self.model.train()
        return {f"val_{k}": float(np.mean([float(r[k]) for r in rows])) for k in TERMS}

    # ---- the loop ------------------------------------------------------------------------------------
    def run(self, resume: bool = False, progress: Callable[[dict], None] | None = None,
            until: int | None = None) -> TrainResult:
        """Train to ``pretrain_steps + steps`` (or step ``until``, or ``max_minutes``), saving on the way."""
        cfg = self.cfg
        end = self.total_steps if until is None else min(until, self.total_steps)
        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.resume()
        (self.out / "config.json").write_text(json.dumps(
            {"train": cfg.to_dict(), "dro_config": self.mcfg.to_dict(), "budget": self.budget}, indent=2))
        (self.out / "data.json").write_text(json.dumps(self.data.summary(), indent=2, sort_keys=True))
        log_path = self.out / "log.jsonl"
        t_start = time.perf_counter()
        window: list[dict[str, float]] = []
        last: dict[str, float] = {"total": float("nan")}
        stopped = False
        while self.step < end:
            last = self.train_step()
            window.append(last)
            if self.step % cfg.log_every == 0 or self.step == end:
                rec = _window_record(self.step, window, cfg.pretrain_steps, self.mcfg.batch_size)
                append_record(log_path, rec)
                if progress:
                    progress(rec)
                window = []
            out_of_time = cfg.max_minutes is not None and time.perf_counter() - t_start > 60 * cfg.max_minutes
            if self.step % cfg.checkpoint_every == 0 or self.step == end or out_of_time:
                self.checkpoint(log_path, progress)
            if out_of_time and self.step < end:
                stopped = True
                break
        if not (self.out / "model.pt").is_file():
            self.checkpoint(log_path, progress)
        return TrainResult(self.out, self.step, last.get("total", last.get("pretrain_loss", float("nan"))), stopped)

    def checkpoint(self, log_path: Path, progress: Callable[[dict], None] | None = None) -> None:
        """Validate (stage 2 only), save ``last.pt``, export ``model.pt`` and, on a new best, ``best.pt``."""
        new_best = False
        if self.step > self.cfg.pretrain_steps:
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


def _window_record(step: int, window: list[dict[str, float]], pretrain_steps: int, batch: int) -> dict:
    keys = [k for k in window[-1] if k not in ("nan_dropped", "seconds")]
    rows = [w for w in window if all(k in w for k in keys)]
    seconds = sum(w["seconds"] for w in window)
    return {"step": step, "stage": 1 if step <= pretrain_steps else 2,
            **{k: float(np.mean([w[k] for w in rows])) for k in keys},
            "nan_dropped": int(sum(w["nan_dropped"] for w in window)),
            "s_per_step": round(seconds / len(window), 4),
            "samples_per_s": round(batch * len(window) / max(seconds, 1e-9), 2)}


def summarize_log(path: Path) -> dict:
    rows = read_log(path)
    return loss_summary(rows) | validation_summary(rows)
