"""The training loop: one hand per batch, several objects x grasps, each object encoded once.

Deterministic for a seed: every step draws its batch and its flow times from generators
seeded by (seed, step), so a run that is stopped and resumed (``resume=True``) takes exactly
the steps an uninterrupted run would. Checkpoints (``last.pt``) carry the optimiser,
scheduler, step and RNG states; ``log.jsonl`` and ``loss.png`` hold the loss curves.
"""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ggn_bench.data.training_set import TrainingSet, read_grasps, split_objects
from ggn_bench.errors import GGNError
from ggn_bench.graspgraphnet.checkpoint import export_checkpoint, read_checkpoint, save_checkpoint
from ggn_bench.graspgraphnet.config import TrainConfig
from ggn_bench.graspgraphnet.flow import flow_matching_loss, integrate, make_pairs
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.hierarchy import HierarchyCache, object_batch
from ggn_bench.graspgraphnet.model import PALM_DIM, GraspGraphNet

# settings that may change between the sessions of one resumed run
RESUME_FREE = {"out", "max_minutes", "device", "threads", "checkpoint_every", "log_every", "data"}


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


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


@dataclass
class TrainResult:
    out: Path
    step: int
    last_loss: float
    samples_per_s: float
    stopped_early: bool


class Trainer:
    """Flow-matching training of one GraspGraphNet on several hands."""

    def __init__(self, cfg: TrainConfig, data: TrainingSet | None = None, hands: dict | None = None) -> None:
        from ggn_bench.hands import load_hand

        self.cfg = cfg
        self.device = pick_device(cfg.device)
        if self.device.type == "cpu":
            torch.set_num_threads(cfg.threads)
        self.hands = hands or {h: load_hand(h) for h in cfg.hands}
        if data is None:
            df = read_grasps(cfg.data, hands=cfg.hands, require_success=cfg.require_success,
                             max_penetration_mm=cfg.max_penetration_mm)
            data = TrainingSet.from_frame(df, dofs={h: m.dof for h, m in self.hands.items()})
        self.data = data
        self.train_pairs, self.val_pairs = split_objects(data, cfg.val_objects, cfg.seed)
        self.train_hands = [h for h in cfg.hands if self.train_pairs.get(h)]
        if not self.train_hands:
            raise GGNError(f"no usable training grasps for hands {', '.join(cfg.hands)} in {', '.join(cfg.data)}")
        self.best_val = float("inf")
        mc = cfg.model
        self.graphs = {h: HandGraph.from_hand(self.hands[h], mc.translation_scale, self.device) for h in self.train_hands}
        self.graphs_cpu = (self.graphs if self.device.type == "cpu" else
                           {h: HandGraph.from_hand(self.hands[h], mc.translation_scale) for h in self.train_hands})
        self.hier = HierarchyCache(mc.levels, mc.knn_within, mc.knn_group)
        self.points = {n: torch.as_tensor(np.asarray(o.points), dtype=torch.float64) for n, o in data.objects.items()}
        torch.manual_seed(cfg.seed)
        self.model = GraspGraphNet(mc).to(self.device)
        if cfg.init_from:
            self._warm_start(Path(cfg.init_from))
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, lr_lambda(cfg))
        self.step = 0
        self.out = Path(cfg.out)

    # ---- state ----------------------------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out / "last.pt"

    def _hands_meta(self) -> dict[str, str]:
        return {h: self.hands[h].spec.content_hash() for h in self.train_hands}

    def save(self, log_summary: dict | None = None) -> Path:
        state = {
            "optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
            "rng": {"torch": torch.get_rng_state(), "numpy": _numpy_state(), "python": list(random.getstate()[1])},
        }
        return save_checkpoint(self.checkpoint_path, self.model, hands=self._hands_meta(), data_hash=self.data.hash,
                               step=self.step, train_config=self.cfg.to_dict(), log_summary=log_summary,
                               training_state=state)

    def _warm_start(self, path: Path) -> None:
        """Start from another run's weights (more steps, more data), not from its optimiser."""
        doc = read_checkpoint(path)
        if doc["model_config"] != self.cfg.model.to_dict():
            raise GGNError(f"{path}: --init-from needs a checkpoint of the same model config")
        self.model.load_state_dict(doc["model"])

    def resume(self) -> bool:
        """Continue from ``last.pt`` when it exists; refuses a checkpoint of other data or config."""
        path = self.checkpoint_path
        if not path.is_file():
            return False
        doc = read_checkpoint(path)
        if doc["data_hash"] != self.data.hash:
            raise GGNError(f"{path}: trained on data {doc['data_hash']}, the data now hashes to {self.data.hash}; "
                           f"use a new --out to start over")
        if doc["model_config"] != self.cfg.model.to_dict():
            raise GGNError(f"{path}: was trained with another model config; use a new --out to start over")
        theirs, ours = doc.get("train_config", {}), self.cfg.to_dict()
        differ = sorted(k for k in ours if k not in RESUME_FREE and k != "model" and theirs.get(k) != ours[k])
        if differ:
            raise GGNError(f"{path}: was trained with other settings ({', '.join(f'{k}={theirs.get(k)!r}' for k in differ)}); "
                           f"resume with the same ones or use a new --out")
        self.model.load_state_dict(doc["model"])
        ts = doc["training_state"]
        self.opt.load_state_dict(ts["optimizer"])
        self.sched.load_state_dict(ts["scheduler"])
        torch.set_rng_state(ts["rng"]["torch"])
        self.step = int(doc["step"])
        return True

    # ---- one step ---------------------------------------------------------------------------------------
    def batch_loss(self, step: int, fixed_t: float | None = None) -> tuple[dict[str, torch.Tensor], int]:
        cfg = self.cfg
        rng = np.random.default_rng(step_seed(cfg.seed, step))
        gen = torch.Generator().manual_seed(step_seed(cfg.seed + 1, step))
        hand = self.train_hands[step % len(self.train_hands)]
        return self._loss(hand, self.train_pairs[hand], rng, gen, fixed_t)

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
        return {f"val_{k}": float(np.mean([r[k] for r in rows])) for k in ("loss", "loss_palm", "loss_q")} if rows else {}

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
        fp = make_pairs(self.graphs_cpu[hand], [self.points[p.object] for p in chosen], [(p.palm_T, p.q) for p in chosen],
                        cfg.grasps_per_object, gen, cfg.model.translation_scale, cfg.cone_deg,
                        tuple(cfg.standoff), cfg.rotation_cost)
        fp.x0, fp.x1, fp.sample_obj = fp.x0.to(self.device), fp.x1.to(self.device), fp.sample_obj.to(self.device)
        ob = object_batch([self.data.objects[p.object] for p in chosen], self.hier, cfg.model.translation_scale, self.device)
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
            losses = flow_matching_loss(self.model, hg, hctx, octx, fp, gen, cfg.lambda_q, fixed_t,
                                        rollout, cfg.rollout_steps)
        return losses, fp.x0.shape[0]

    def train_step(self) -> dict[str, float]:
        self.model.train()
        losses, n = self.batch_loss(self.step)
        self.opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        if self.cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.grad_clip)
        self.opt.step()
        self.sched.step()
        self.step += 1
        return {k: float(v.detach()) for k, v in losses.items()} | {"samples": n}

    # ---- the loop ------------------------------------------------------------------------------------------
    def run(self, resume: bool = False, progress: Callable[[dict], None] | None = None,
            until: int | None = None) -> TrainResult:
        """Train to ``cfg.steps`` (or to step ``until``, or until ``max_minutes``), saving on the way."""
        cfg = self.cfg
        end = cfg.steps if until is None else min(until, cfg.steps)
        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.resume()
        (self.out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2, sort_keys=True))
        (self.out / "data.json").write_text(json.dumps(self.data.summary(), indent=2, sort_keys=True))
        log_path = self.out / "log.jsonl"
        self.best_val = min((r["val_loss"] for r in read_log(log_path) if "val_loss" in r), default=float("inf"))
        t_start = time.perf_counter()
        window: list[dict[str, float]] = []
        t_window = time.perf_counter()
        last = {"loss": float("nan")}
        rate = float("nan")
        stopped = False
        while self.step < end:
            last = self.train_step()
            window.append(last)
            if self.step % cfg.log_every == 0 or self.step == end:
                dt = time.perf_counter() - t_window
                rate = sum(w["samples"] for w in window) / max(dt, 1e-9)
                rec = {"step": self.step, "lr": self.sched.get_last_lr()[0], "samples_per_s": round(rate, 1),
                       **{k: float(np.mean([w[k] for w in window])) for k in ("loss", "loss_palm", "loss_q")}}
                with open(log_path, "a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                if progress:
                    progress(rec)
                window, t_window = [], time.perf_counter()
            out_of_time = cfg.max_minutes is not None and time.perf_counter() - t_start > 60 * cfg.max_minutes
            if self.step % cfg.checkpoint_every == 0 or self.step == end or out_of_time:
                self.checkpoint(log_path, new_best=self.validate(log_path))
            if out_of_time and self.step < end:
                stopped = True
                break
        if not stopped and self.step >= cfg.steps and not (self.out / "model.pt").is_file():
            self.checkpoint(log_path)
        return TrainResult(self.out, self.step, last["loss"], rate, stopped)

    def validate(self, log_path: Path) -> bool:
        """Log the held-out loss at this step; True when it is the best so far."""
        val = self.validation_loss() if self.val_pairs else {}
        if not val:
            return False
        with open(log_path, "a") as fh:
            fh.write(json.dumps({"step": self.step, **val}) + "\n")
        best, self.best_val = val["val_loss"] < self.best_val, min(self.best_val, val["val_loss"])
        return best

    def checkpoint(self, log_path: Path, new_best: bool = False) -> None:
        summary = summarize_log(log_path)
        self.save(summary)
        export_checkpoint(self.checkpoint_path, self.out / "model.pt")
        if new_best:
            export_checkpoint(self.checkpoint_path, self.out / "best.pt")
        (self.out / "log_summary.json").write_text(json.dumps(summary, indent=2))
        plot_log(log_path, self.out / "loss.png")


def _numpy_state() -> list:
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return [name, torch.as_tensor(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)]


def read_log(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    # a resumed run may re-log steps after its last checkpoint: keep the latest record per step
    by_step: dict[int, dict] = {}
    for r in rows:  # training and validation records of one step merge
        by_step.setdefault(r["step"], {}).update(r)
    return [by_step[s] for s in sorted(by_step)]


def summarize_log(path: Path) -> dict:
    rows = read_log(path)
    if not rows:
        return {}
    train = [r for r in rows if "loss" in r]
    if not train:
        return {}
    losses = [r["loss"] for r in train]
    k = max(1, len(train) // 10)
    out = {"records": len(train), "last_step": train[-1]["step"], "first_loss": losses[0],
           "first_10pct_mean": float(np.mean(losses[:k])), "last_10pct_mean": float(np.mean(losses[-k:])),
           "min_loss": float(min(losses)), "last_loss_palm": train[-1]["loss_palm"], "last_loss_q": train[-1]["loss_q"],
           "median_samples_per_s": float(np.median([r["samples_per_s"] for r in train]))}
    val = [r for r in rows if "val_loss" in r]
    if val:
        best = min(val, key=lambda r: r["val_loss"])
        out |= {"last_val_loss": val[-1]["val_loss"], "best_val_loss": best["val_loss"], "best_val_step": best["step"]}
    return out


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


SHIP_LIMIT_BYTES = 20 * 1024 * 1024


def ship_checkpoint(run_dir: Path, dest_dir: Path) -> Path:
    """Copy a run's model with its config, data summary and log summary into ``dest_dir`` (the
    package's ``checkpoints/`` folder, loaded by default).

    The model is ``best.pt`` when the run held out objects (the step they chose), else the
    last exported ``model.pt``."""
    import shutil

    run_dir, dest_dir = Path(run_dir), Path(dest_dir)
    model = next((p for p in (run_dir / "best.pt", run_dir / "model.pt") if p.is_file()), None)
    if model is None:
        raise GGNError(f"{run_dir}: no best.pt or model.pt (train first; they are written at every checkpoint)")
    if model.stat().st_size > SHIP_LIMIT_BYTES:
        raise GGNError(f"{model}: {model.stat().st_size / 2**20:.1f} MiB is over the 20 MiB shipping limit")
    dest_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, dest_dir / "graspgraphnet.pt")
    for name in ("config.json", "data.json", "log_summary.json", "loss.png"):
        if (run_dir / name).is_file():
            shutil.copyfile(run_dir / name, dest_dir / name)
    return dest_dir / "graspgraphnet.pt"
