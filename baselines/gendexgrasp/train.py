"""CMap-CVAE training (docs/baselines.md 3.2; ``train_cvae.py``, ``train_cvae_criterion.py``).

Upstream recipe: Adam (lr 1e-4, betas 0.9 / 0.999), batch 128, shuffled epochs over every
training map, loss = lw_kld(epoch) KL + 1000 recon with the KL weight x1.5 after every second
epoch; after each epoch the held-out (unseen-object) recon decides whether this epoch's weights
are the best (``train_cvae.py:115-121``).  Project conventions (the shared loop of
:mod:`ggn_bench.training`): held-out objects from ``split_objects``; ``last.pt`` (weights, Adam,
the step) every ``checkpoint_every`` steps and at every epoch end, so a resumed run takes exactly
the steps an uninterrupted one would; ``best.pt`` = the best held-out epoch (without held-out
objects: the latest), ``model.pt`` = the latest; ``log.jsonl``; ``--max-minutes`` stops and saves
(also while the contact maps are computed: those stay cached).

Determinism: the epoch's order comes from a generator seeded by (seed, epoch), each batch's
jitter and reparameterisation eps from one seeded by (seed, epoch, batch), validation from a
fixed one, so nothing but the weights, Adam and the step needs saving (the epoch and the batch follow
from the step: every epoch has the same number of batches).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from baselines.gendexgrasp import checkpoint
from baselines.gendexgrasp.config import GenDexConfig, GenDexTrainConfig
from baselines.gendexgrasp.data import CMapBatches, MapSet, build_maps
from baselines.gendexgrasp.losses import cvae_loss, kld_weight
from baselines.gendexgrasp.network import build_model
from ggn_bench.api import PairGrasps, TrainingLoop, TrainingSet, TrainResult, read_log, validation_summary

__all__ = ["GenDexTrainer", "TrainResult", "read_log"]


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) % (2**32) for p in parts]).generate_state(1)[0])


def _truncate(data: TrainingSet, k: int | None) -> TrainingSet:
    if k is None:
        return data
    pairs = {h: [PairGrasps(p.object, p.palm_T[:k], p.q[:k]) for p in ps] for h, ps in data.pairs.items()}
    n = sum(len(p.q) for ps in pairs.values() for p in ps)
    return TrainingSet(pairs, data.objects, f"{data.hash}-first{k}", n)


class GenDexTrainer(TrainingLoop):
    """Trains the CVAE; ``data`` / ``hands`` may be given directly and ``model_config`` overrides
    the budget's config (tests use small ones; the run records ``model_config.name``)."""

    method, title, checkpoints, config_key = "gendexgrasp", "GenDexGrasp", checkpoint, "gendex_config"
    config_options = "--budget/--epochs/--batch"
    val_key, best_without_held_out = "val_recon", True  # upstream keeps the best epoch's weights

    def __init__(self, cfg: GenDexTrainConfig, data: TrainingSet | None = None, hands: dict | None = None,
                 model_config: GenDexConfig | None = None) -> None:
        super().__init__(cfg)
        self.train_pairs, self.val_pairs = self.take_data(data, hands)
        self.mcfg, self.budget = cfg.model_config(model_config), model_config.name if model_config else cfg.budget
        self.model = build_model(self.mcfg, seed=cfg.seed)
        self.warm_start()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=self.mcfg.lr, betas=tuple(self.mcfg.betas))
        self.maps: MapSet | None = None
        self.train_set: CMapBatches | None = None
        self.val_set: CMapBatches | None = None
        self._order: tuple[int, torch.Tensor] | None = None

    @property
    def batches_per_epoch(self) -> int:
        return self.train_set.num_batches(self.mcfg.batch_size) if self.train_set is not None else 0

    @property
    def epoch(self) -> int:
        """Epochs completed."""
        return self.step // self.batches_per_epoch if self.batches_per_epoch else 0

    @property
    def total_steps(self) -> int:
        return self.mcfg.epochs * self.batches_per_epoch

    # ---- hooks of the shared loop ----------------------------------------------------------------------
    def header_meta(self) -> dict[str, Any]:
        return super().header_meta() | {"epoch": self.epoch}

    def select(self, data: TrainingSet) -> TrainingSet:
        return _truncate(data, self.cfg.max_grasps_per_pair)

    def training_state(self) -> dict[str, Any]:
        return {"optimizer": self.opt.state_dict()}

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.opt.load_state_dict(state["optimizer"])

    def prepare(self, deadline: float | None, progress: Callable[[dict], None] | None) -> bool:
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

    def boundary(self) -> bool:
        return self.step % self.batches_per_epoch == 0  # an epoch ends

    def validates_now(self) -> bool:
        return self.boundary()  # upstream validates after each epoch

    def record_extra(self) -> dict[str, Any]:
        epoch = (self.step - 1) // self.batches_per_epoch  # the epoch of the step just taken
        return {"epoch": epoch, "kld_weight": kld_weight(self.mcfg, epoch)}

    def summarize(self, rows: list[dict]) -> dict[str, Any]:
        return summarize_rows(read_log(self.paths.log, merge_steps=False))

    def result(self, last: dict[str, float], stopped: bool) -> TrainResult:
        return TrainResult(self.out, self.step, stopped, last, epoch=self.epoch)

    # ---- steps ----------------------------------------------------------------------------------------
    def epoch_order(self, epoch: int) -> torch.Tensor:
        """The epoch's shuffled order of the training maps (a function of seed and epoch)."""
        if self._order is None or self._order[0] != epoch:
            gen = torch.Generator().manual_seed(_seed(self.cfg.seed, epoch, 2**31))
            self._order = (epoch, self.train_set.order(gen))
        return self._order[1]

    def optimise(self) -> dict[str, float]:
        self.model.train()
        bs = self.mcfg.batch_size
        epoch, b = divmod(self.step, self.batches_per_epoch)
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, epoch, b))
        cmap, _ = self.train_set.batch(self.epoch_order(epoch)[b * bs:(b + 1) * bs], gen)
        pred, means, logvars, _ = self.model(cmap, generator=gen)
        terms = cvae_loss(means, logvars, cmap[:, :, 3], pred, self.mcfg, epoch)
        self.opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        self.opt.step()
        return {k: float(v.detach()) for k, v in terms.items()} | {"samples": int(cmap.shape[0])}

    @torch.no_grad()
    def validation_loss(self) -> dict[str, float]:
        """Mean held-out recon / KL over the held-out maps of the epoch just ended (eval mode,
        fixed draws)."""
        if self.val_set is None:
            return {}
        self.model.eval()
        epoch = (self.step - 1) // self.batches_per_epoch
        gen = torch.Generator().manual_seed(_seed(self.cfg.seed, 1))
        order = self.val_set.order(gen)
        rows = []
        for s in range(0, len(order), self.mcfg.batch_size):
            cmap, _ = self.val_set.batch(order[s:s + self.mcfg.batch_size], gen)
            pred, means, logvars, _ = self.model(cmap, generator=gen)
            rows.append({k: float(v) for k, v in cvae_loss(means, logvars, cmap[:, :, 3], pred, self.mcfg,
                                                         epoch).items()})
        self.model.train()
        return {f"val_{k}": float(np.mean([r[k] for r in rows])) for k in ("total", "recon", "kld")}


def summarize_rows(rows: list[dict]) -> dict[str, Any]:
    """First and last training recon, step time, and the best held-out epoch."""
    train = [r for r in rows if "recon" in r]
    out: dict[str, Any] = {}
    if train:
        out |= {"records": len(train), "last_step": train[-1]["step"], "first_recon": train[0]["recon"],
                "last_recon": train[-1]["recon"],
                "median_s_per_step": float(np.median([r["s_per_step"] for r in train]))}
    return out | validation_summary(rows, "val_recon", at="epoch")
