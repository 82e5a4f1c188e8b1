"""GraspGraphNet's training on the shared loop (:mod:`ggn_bench.training`): one hand per
batch, several objects x grasps, each object encoded once.

Deterministic for a seed: every step draws its batch and its flow times from generators
seeded by (seed, step), so a run that is stopped and resumed takes exactly the steps an
uninterrupted run would. ``last.pt`` carries the optimiser, scheduler, step and RNG states;
``log.jsonl`` and ``loss.png`` hold the loss curves.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ggn_bench.api import (
    SHIP_LIMIT_BYTES,
    GGNError,
    TrainingLoop,
    TrainingSet,
    TrainResult,
    loss_summary,
    pick_device,
    read_log,
    split_objects,
    validation_summary,
)
from ggn_bench.graspgraphnet import checkpoint
from ggn_bench.graspgraphnet.config import TrainConfig
from ggn_bench.graspgraphnet.flow import flow_matching_loss, integrate, make_pairs
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.hierarchy import HierarchyCache, object_batch
from ggn_bench.graspgraphnet.model import PALM_DIM, GraspGraphNet

__all__ = ["Trainer", "TrainResult", "lr_lambda", "read_log", "ship_checkpoint", "split_objects", "step_seed"]


def lr_lambda(cfg: TrainConfig) -> Callable[[int], float]:
    """Linear warm-up, then cosine decay to 5 % of the peak over ``cfg.steps``."""
    def f(step: int) -> float:
        if step < cfg.warmup_steps:
            return (step + 1) / cfg.warmup_steps
        p = min(1.0, (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps))
        return 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * p))
    return f


def step_seed(seed: int, step: int) -> int:
    return int(np.random.SeedSequence([seed, step]).generate_state(1)[0])


class Trainer(TrainingLoop):
    """Flow-matching training of one GraspGraphNet on several hands."""

    method, title, checkpoints = "graspgraphnet", "GraspGraphNet", checkpoint
    config_key, config_options = "model_config", "model options"
    loss_key, val_key = "loss", "val_loss"

    def __init__(self, cfg: TrainConfig, data: TrainingSet | None = None, hands: dict | None = None) -> None:
        super().__init__(cfg)
        self.device = pick_device(cfg.device)
        self.train_pairs, self.val_pairs = self.take_data(data, hands)
        self.hand_cycle = self.check_hand_cycle(cfg.hand_cycle)
        mc = cfg.model
        self.graphs = {h: HandGraph.from_hand(self.hands[h], mc.translation_scale, self.device)
                       for h in self.train_hands}
        self.graphs_cpu = (self.graphs if self.device.type == "cpu" else
                           {h: HandGraph.from_hand(self.hands[h], mc.translation_scale) for h in self.train_hands})
        self.hier = HierarchyCache(mc.levels, mc.knn_within, mc.knn_group)
        self.points = {n: torch.as_tensor(np.asarray(o.points), dtype=torch.float64)
                       for n, o in self.data.objects.items()}
        torch.manual_seed(cfg.seed)
        self.model = GraspGraphNet(mc).to(self.device)
        self.warm_start()
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lr_lambda(cfg))

    # ---- hooks of the shared loop ----------------------------------------------------------------------
    def training_state(self) -> dict[str, Any]:
        return {"optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict()}

    def load_training_state(self, state: dict[str, Any]) -> None:
        self.opt.load_state_dict(state["optimizer"])
        self.sched.load_state_dict(state["scheduler"])

    def validates_now(self) -> bool:
        return bool(self.val_pairs)

    def record_extra(self) -> dict[str, Any]:
        return {"lr": self.sched.get_last_lr()[0]}

    def summarize(self, rows: list[dict]) -> dict[str, Any]:
        train = [r for r in rows if "loss" in r]
        if not train:
            return {}
        return (loss_summary(train, "loss")
                | {"last_loss_palm": train[-1]["loss_palm"], "last_loss_q": train[-1]["loss_q"]}
                | validation_summary(rows, "val_loss"))

    def after_checkpoint(self) -> None:
        plot_log(self.paths.log, self.out / "loss.png")

    def optimise(self) -> dict[str, float]:
        self.model.train()
        losses, n = self.batch_loss(self.step)
        self.opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        if self.cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.grad_clip)
        self.opt.step()
        self.sched.step()
        return {k: float(v.detach()) for k, v in losses.items()} | {"samples": n}

    # ---- one step ---------------------------------------------------------------------------------------
    def batch_loss(self, step: int, fixed_t: float | None = None) -> tuple[dict[str, torch.Tensor], int]:
        cfg = self.cfg
        rng = np.random.default_rng(step_seed(cfg.seed, step))
        gen = torch.Generator().manual_seed(step_seed(cfg.seed + 1, step))
        hand = self.hand_cycle[step % len(self.hand_cycle)]
        return self._loss(hand, self.train_pairs[hand], rng, gen, fixed_t)

    def check_hand_cycle(self, cycle: tuple[str, ...]) -> tuple[str, ...]:
        """The hands of successive steps: ``cycle`` (every training hand in it, no other), or each
        training hand once."""
        if not cycle:
            return tuple(self.train_hands)
        problems = []
        if unknown := sorted(set(cycle) - set(self.train_hands)):
            problems.append(f"{', '.join(unknown)} not among the hands with training grasps "
                            f"({', '.join(self.train_hands)})")
        if left_out := [h for h in self.train_hands if h not in cycle]:
            problems.append(f"{', '.join(left_out)} would never train")
        if problems:
            raise GGNError(f"--hand-cycle {','.join(cycle)}: " + "; ".join(problems))
        return tuple(cycle)

    @torch.no_grad()
    def validation_loss(self, fixed_t: float | None = None) -> dict[str, float]:
        """Mean loss over the held-out objects: the same draws every time, so values compare.

        ``fixed_t``: at that flow time instead of t ~ U(0, 1)."""
        self.model.eval()
        rows = []
        for i, hand in enumerate(h for h in self.train_hands if self.val_pairs.get(h)):
            rng = np.random.default_rng(step_seed(self.cfg.seed + 2, i))
            gen = torch.Generator().manual_seed(step_seed(self.cfg.seed + 3, i))
            losses, _ = self._loss(hand, self.val_pairs[hand], rng, gen, fixed_t)
            rows.append({k: float(v) for k, v in losses.items()})
        self.model.train()
        if not rows:
            return {}
        return {f"val_{k}": float(np.mean([r[k] for r in rows])) for k in ("loss", "loss_palm", "loss_q")}

    @torch.no_grad()
    def validation_endpoint_error(self, steps: int) -> dict[str, float]:
        """Mean squared error between where ``steps`` Euler steps from x0 end and x1, over the
        held-out pairs of :meth:`validation_loss` (same draws): what the sampler is judged on."""
        self.model.eval()
        rows = []
        for i, hand in enumerate(h for h in self.train_hands if self.val_pairs.get(h)):
            rng = np.random.default_rng(step_seed(self.cfg.seed + 2, i))
            gen = torch.Generator().manual_seed(step_seed(self.cfg.seed + 3, i))
            hg, fp, ob = self._batch(hand, self.val_pairs[hand], rng, gen)
            with torch.autocast(device_type=self.device.type, dtype=torch.bfloat16, enabled=self.cfg.bf16):
                x = integrate(self.model, hg, self.model.hand_context(hg), self.model.encode_objects(ob),
                              fp.sample_obj, fp.x0, steps)
            err = (x.float() - fp.x1) ** 2
            rows.append({"palm": float(err[:, :PALM_DIM].mean()), "q": float(err[:, PALM_DIM:].mean())})
        self.model.train()
        return {f"val_endpoint_{k}": float(np.mean([r[k] for r in rows])) for k in ("palm", "q")} if rows else {}

    def _batch(self, hand: str, pairs: list, rng: np.random.Generator, gen: torch.Generator):
        """(hand graph, flow pairs, object batch) of one step: the objects and x0 / x1 draws."""
        cfg = self.cfg
        k = min(cfg.objects_per_batch, len(pairs))
        chosen = [pairs[i] for i in rng.choice(len(pairs), size=k, replace=False)]
        fp = make_pairs(self.graphs_cpu[hand], [self.points[p.object] for p in chosen],
                        [(p.palm_T, p.q) for p in chosen],
                        cfg.grasps_per_object, gen, cfg.model.translation_scale, cfg.cone_deg,
                        tuple(cfg.standoff), cfg.rotation_cost, cfg.start_joint_spread, cfg.joint_cost)
        fp.x0, fp.x1, fp.sample_obj = fp.x0.to(self.device), fp.x1.to(self.device), fp.sample_obj.to(self.device)
        ob = object_batch([self.data.objects[p.object] for p in chosen], self.hier, cfg.model.translation_scale,
                          self.device)
        return self.graphs[hand], fp, ob

    def _loss(self, hand: str, pairs: list, rng: np.random.Generator,
              gen: torch.Generator, fixed_t: float | None = None) -> tuple[dict[str, torch.Tensor], int]:
        cfg = self.cfg
        hg, fp, ob = self._batch(hand, pairs, rng, gen)
        with torch.autocast(device_type=self.device.type, dtype=torch.bfloat16, enabled=cfg.bf16):
            octx = self.model.encode_objects(ob)
            hctx = self.model.hand_context(hg)
            # validation keeps the straight-line objective, so runs with and without rollouts compare
            rollout = cfg.rollout_fraction if self.model.training else 0.0
            t0_fraction = cfg.t0_fraction if self.model.training else 0.0
            losses = flow_matching_loss(self.model, hg, hctx, octx, fp, gen, cfg.lambda_q, fixed_t,
                                        rollout, cfg.rollout_steps, t0_fraction, cfg.rollout_repair,
                                        cfg.repair_at_endpoint)
        return losses, fp.x0.shape[0]


def plot_log(path: Path, png: Path) -> None:
    rows = read_log(path)
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for key in ("loss", "loss_palm", "loss_q", "val_loss", "val_loss_palm"):
        have = [r for r in rows if key in r]
        if have:
            ax.plot([r["step"] for r in have], [r[key] for r in have], label=key, lw=1,
                    ls="--" if key.startswith("val") else "-", marker="o" if key.startswith("val") else None, ms=3)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("flow-matching MSE")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)



def ship_checkpoint(run_dir: Path, dest_dir: Path, state_dir: Path | None = None) -> Path:
    """Copy a run's model with its config, data summary and log summary into ``dest_dir`` (the
    package's ``checkpoints/`` folder, loaded by default).

    The model is ``best.pt`` when the run held out objects (the step they chose), else the
    last exported ``model.pt``; ``state_dir``: where the run kept its state (--state-dir)."""
    import shutil

    run_dir, dest_dir = Path(run_dir), Path(dest_dir)
    state_dir = Path(state_dir) if state_dir is not None else run_dir
    model = next((p for p in (state_dir / "best.pt", run_dir / "model.pt") if p.is_file()), None)
    if model is None:
        raise GGNError(f"{run_dir}: no best.pt or model.pt (train first; they are written at every checkpoint)")
    if model.stat().st_size > SHIP_LIMIT_BYTES:
        raise GGNError(f"{model}: {model.stat().st_size / 2**20:.1f} MiB is over the 20 MiB shipping limit")
    dest_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, dest_dir / "graspgraphnet.pt")
    for folder, name in ((state_dir, "config.json"), (state_dir, "data.json"), (run_dir, "log_summary.json"),
                         (run_dir, "loss.png")):
        if (folder / name).is_file():
            shutil.copyfile(folder / name, dest_dir / name)
    return dest_dir / "graspgraphnet.pt"
