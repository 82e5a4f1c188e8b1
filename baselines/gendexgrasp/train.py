"""CMap-CVAE training (docs/baselines.md 3.2; ``train_cvae.py``, ``train_cvae_criterion.py``).

Upstream recipe: Adam (lr 1e-4, betas 0.9 / 0.999), batch 128, shuffled epochs over every
training map, loss = lw_kld(epoch) KL + 1000 recon with the KL weight x1.5 after every second
epoch; after each epoch the held-out (unseen-object) recon decides whether this epoch's weights
are the best (``train_cvae.py:115-121``).  Project conventions as for the other baselines:
held-out objects from ``split_objects``; ``last.pt`` (weights, Adam, the position in the epoch)
every ``checkpoint_every`` steps and at every epoch end, so a resumed run takes exactly the steps
an uninterrupted one would; ``best.pt`` = the best held-out epoch, ``model.pt`` = the latest;
``log.jsonl``; ``--max-minutes`` stops and saves (also while the contact maps are computed:
those stay cached).

Determinism: the epoch's order comes from a generator seeded by (seed, epoch), each batch's
jitter and reparameterisation eps from one seeded by (seed, epoch, batch), validation from a
fixed one, so nothing but the weights, Adam and the position needs saving.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.common.train_log import append_record, read_log, validation_summary
from baselines.gendexgrasp.checkpoint import export_checkpoint, read_checkpoint, save_checkpoint
from baselines.gendexgrasp.cli import GenDexTrainConfig, adapt_config
from baselines.gendexgrasp.config import GenDexConfig
from baselines.gendexgrasp.data import CMapBatches, MapSet, build_maps
from baselines.gendexgrasp.losses import cvae_loss, kld_weight
from baselines.gendexgrasp.network import build_model, count_parameters
from ggn_bench.data.training_set import PairGrasps, TrainingSet, read_grasps, split_objects
from ggn_bench.errors import GGNError

RESUME_FREE = {"out", "max_minutes", "threads", "checkpoint_every", "log_every", "data", "cache_dir"}


@dataclass
class TrainResult:
    out: Path
    epoch: int
    step: int
    stopped_early: bool


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) % (2**32) for p in parts]).generate_state(1)[0])


def _truncate(data: TrainingSet, k: int | None) -> tuple[TrainingSet, str]:
    if k is None:
        return data, data.hash
    pairs = {h: [PairGrasps(p.object, p.palm_T[:k], p.q[:k]) for p in ps] for h, ps in data.pairs.items()}
    n = sum(len(p.q) for ps in pairs.values() for p in ps)
    return TrainingSet(pairs, data.objects, f"{data.hash}-first{k}", n), f"{data.hash}-first{k}"


class GenDexTrainer:
    """Trains the CVAE; ``data`` / ``hands`` may be given directly and ``model_config`` overrides
    the budget's config (tests use small ones; the run records ``model_config.name``)."""

    def __init__(self, cfg: GenDexTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: GenDexConfig | None = None) -> None:
        from ggn_bench.hands import load_hand

        self.cfg = cfg
        torch.set_num_threads(cfg.threads)
        self.hands = hands or {h: load_hand(h) for h in cfg.hands}
        if data is None:
            df = read_grasps(cfg.data, hands=cfg.hands, require_success=cfg.require_success,
                             max_penetration_mm=cfg.max_penetration_mm)
            data = TrainingSet.from_frame(df, dofs={h: m.dof for h, m in self.hands.items()})
        self.data, self.data_hash = _truncate(data, cfg.max_grasps_per_pair)
        self.train_pairs, self.val_pairs = split_objects(self.data, cfg.val_objects, cfg.seed)
        self.train_hands = [h for h in cfg.hands if self.train_pairs.get(h)]
        if not self.train_hands:
            raise GGNError(f"no usable training grasps for hands {', '.join(cfg.hands)} in {', '.join(cfg.data)}")
        if model_config is None:
            self.mcfg, self.budget = cfg.model_config(), cfg.budget
        else:
            self.mcfg, self.budget = adapt_config(model_config, cfg), model_config.name
        self.model = build_model(self.mcfg, seed=cfg.seed)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.mcfg.lr, betas=tuple(self.mcfg.betas))
        self.epoch, self.batch_index, self.step = 0, 0, 0
        self.best_val, self.best_epoch = float("inf"), -1
        self.out = Path(cfg.out)
        self.maps: MapSet | None = None
        self.train_set: CMapBatches | None = None
        self.val_set: CMapBatches | None = None

    @property
    def num_parameters(self) -> int:
        return count_parameters(self.model)

    @property
    def checkpoint_path(self) -> Path:
        return self.out / "last.pt"

    # ---- state ---------------------------------------------------------------------------------------
    def save(self, summary: dict | None = None) -> Path:
        state = {"optimizer": self.opt.state_dict(), "batch_index": self.batch_index}
        return save_checkpoint(self.checkpoint_path, self.model, budget=self.budget,
                               hands={h: self.hands[h].spec.content_hash() for h in self.train_hands},
                               data_hash=self.data_hash, epoch=self.epoch, step=self.step, best_val=self.best_val,
                               best_epoch=self.best_epoch, train_config=self.cfg.to_dict(),
                               log_summary=summary or {}, training_state=state)

    def resume(self) -> bool:
        """Continue from ``last.pt`` when it exists; refuses one of other data, config or settings."""
        path = self.checkpoint_path
        if not path.is_file():
            return False
        doc = read_checkpoint(path)
        if doc.get("data_hash") != self.data_hash:
            raise GGNError(f"{path}: trained on data {doc.get('data_hash')}, the data now hashes to {self.data_hash}; "
                           f"use a new --out to start over")
        theirs, ours = doc.get("train_config", {}), self.cfg.to_dict()
        differ = sorted(k for k in ours if k not in RESUME_FREE and theirs.get(k) != ours[k])
        if differ:
            raise GGNError(f"{path}: was trained with other settings "
                           f"({', '.join(f'{k}={theirs.get(k)!r}' for k in differ)}); resume with the same ones "
                           f"or use a new --out")
        if doc.get("gendex_config") != self.mcfg.to_dict() or doc.get("budget") != self.budget:
            raise GGNError(f"{path}: was trained with another GenDexGrasp config (budget {doc.get('budget')}); "
                           f"resume with the same --budget/--epochs/--batch or use a new --out")
        self.model.load_state_dict(doc["model"])
        self.opt.load_state_dict(doc["training_state"]["optimizer"])
        self.batch_index = int(doc["training_state"]["batch_index"])
        self.epoch, self.step = int(doc["epoch"]), int(doc["step"])
        self.best_val, self.best_epoch = float(doc["best_val"]), int(doc["best_epoch"])
        return True

    # ---- data -----------------------------------------------------------------------------------------
    def prepare_maps(self, deadline: float | None = None, progress: Callable[[dict], None] | None = None) -> bool:
        """Compute or load every contact map; False when ``deadline`` passed first."""
        pairs = {h: list(self.train_pairs.get(h, [])) + list(self.val_pairs.get(h, [])) for h in self.train_hands}
        say = (lambda m: progress({"message": m})) if progress else None
        maps = build_maps(pairs, self.data.objects, self.hands, self.mcfg, self.cfg.cache_path, deadline, say)
        if maps is None:
            return False
        self.maps = maps
        train_keys = [(h, p.object) for h in self.train_hands for p in self.train_pairs[h]]
        val_keys = [(h, p.object) for h in self.train_hands for p in self.val_pairs.get(h, [])]
        self.train_set = CMapBatches(maps, train_keys, self.mcfg.jitter_std)
        self.val_set = CMapBatches(maps, val_keys, self.mcfg.jitter_std) if val_keys else None
        return True

    # ---- steps ----------------------------------------------------------------------------------------
    def train_step(self, index: torch.Tensor, gen: torch.Generator) -> dict[str, float]:
        self.model.train()
        t0 = time.perf_counter()
        cmap, _ = self.train_set.batch(index, gen)
        pred, means, logvars, _ = self.model(cmap, generator=gen)
        terms = cvae_loss(means, logvars, cmap[:, :, 3], pred, self.mcfg, self.epoch)
        self.opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        self.opt.step()
        self.step += 1
        return {k: float(v.detach()) for k, v in terms.items()} | {"seconds": time.perf_counter() - t0}

    @torch.no_grad()
    def validation(self) -> dict[str, float]:
        """Mean held-out recon / KL over the held-out maps (eval mode, fixed draws)."""
        if self.val_set is None:
            return {}
        self.model.eval()
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 1))
        order = self.val_set.order(gen)
        rows = []
        for s in range(0, len(order), self.mcfg.batch_size):
            cmap, _ = self.val_set.batch(order[s:s + self.mcfg.batch_size], gen)
            pred, means, logvars, _ = self.model(cmap, generator=gen)
            rows.append({k: float(v) for k, v in cvae_loss(means, logvars, cmap[:, :, 3], pred, self.mcfg,
                                                         self.epoch).items()})
        self.model.train()
        return {f"val_{k}": float(np.mean([r[k] for r in rows])) for k in ("total", "recon", "kld")}

    # ---- the loop -------------------------------------------------------------------------------------
    def run(self, resume: bool = False, progress: Callable[[dict], None] | None = None,
            until_step: int | None = None) -> TrainResult:
        """Train to ``epochs`` (or ``until_step`` steps, or ``max_minutes``), saving on the way."""
        cfg, mc = self.cfg, self.mcfg
        t_start = time.perf_counter()
        deadline = None if cfg.max_minutes is None else t_start + 60 * cfg.max_minutes
        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.resume()
        (self.out / "config.json").write_text(json.dumps(
            {"train": cfg.to_dict(), "gendex_config": mc.to_dict(), "budget": self.budget}, indent=2))
        (self.out / "data.json").write_text(json.dumps(self.data.summary() | {"hash": self.data_hash}, indent=2))
        if not self.prepare_maps(deadline, progress):
            return TrainResult(self.out, self.epoch, self.step, True)
        log = self.out / "log.jsonl"
        window: list[dict[str, float]] = []
        while self.epoch < mc.epochs:
            order = self.train_set.order(torch.Generator().manual_seed(_seed(cfg.seed, self.epoch, 2**31)))
            n_batches = self.train_set.num_batches(mc.batch_size)
            while self.batch_index < n_batches:
                b = self.batch_index
                gen = torch.Generator().manual_seed(_seed(cfg.seed, self.epoch, b))
                window.append(self.train_step(order[b * mc.batch_size:(b + 1) * mc.batch_size], gen))
                self.batch_index += 1
                if self.step % cfg.log_every == 0 or self.batch_index == n_batches:
                    self._log(log, window, progress)
                    window = []
                stop = (deadline is not None and time.perf_counter() > deadline) or (
                    until_step is not None and self.step >= until_step)
                if stop or self.step % cfg.checkpoint_every == 0:
                    self._save(log)
                if stop:
                    return TrainResult(self.out, self.epoch, self.step, True)
            self.end_epoch(log, progress)
        self._save(log)
        return TrainResult(self.out, self.epoch, self.step, False)

    def end_epoch(self, log: Path, progress: Callable[[dict], None] | None) -> None:
        """Validate, keep the best epoch, move to the next epoch (the KL weight follows it)."""
        val = self.validation()
        if val:
            rec = {"epoch": self.epoch, "step": self.step, **val}
            append_record(log, rec)
            if progress:
                progress(rec)
        new_best = not val or val["val_recon"] < self.best_val
        if new_best:
            self.best_val = val.get("val_recon", float("nan")) if val else self.best_val
            self.best_epoch = self.epoch
        self.epoch += 1
        self.batch_index = 0
        self._save(log)
        if new_best:
            export_checkpoint(self.checkpoint_path, self.out / "best.pt")

    def _save(self, log: Path) -> None:
        summary = summarize_log(log)
        self.save(summary)
        export_checkpoint(self.checkpoint_path, self.out / "model.pt")
        (self.out / "log_summary.json").write_text(json.dumps(summary, indent=2))

    def _log(self, log: Path, window: list[dict[str, float]], progress: Callable[[dict], None] | None) -> None:
        secs = sum(w["seconds"] for w in window)
        rec = {"epoch": self.epoch, "step": self.step, "kld_weight": kld_weight(self.mcfg, self.epoch),
               **{k: float(np.mean([w[k] for w in window])) for k in ("total", "recon", "kld")},
               "s_per_step": round(secs / len(window), 4)}
        append_record(log, rec)
        if progress:
            progress(rec)


def summarize_log(path: Path) -> dict[str, Any]:
    rows = read_log(path, merge_steps=False)
    train = [r for r in rows if "recon" in r]
    out: dict[str, Any] = {}
    if train:
        out |= {"records": len(train), "last_step": train[-1]["step"], "first_recon": train[0]["recon"],
                "last_recon": train[-1]["recon"], "median_s_per_step": float(np.median([r["s_per_step"] for r in train]))}
    return out | validation_summary(rows, "val_recon", at="epoch")
