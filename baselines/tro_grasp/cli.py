"""``ggn-bench train tro_grasp``: TRO-Grasp training (VQ-VAE pretraining, then the diffusion
model; resumable), mounted through the ``ggn_bench.trainers`` entry points, and the run settings
it parses (:class:`TROTrainConfig`).

Torch-free at import (typer and the dataclass configs only): the ``train`` group lists this
command without loading the model; torch loads when the command runs.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from baselines.tro_grasp.config import TROConfig, cpu_budget, full
from ggn_bench.errors import GGNError
from ggn_bench.hands.names import TRAINING_HANDS

BUDGETS: dict[str, Callable[[], TROConfig]] = {"cpu": cpu_budget, "full": full}


@dataclass(frozen=True)
class TROTrainConfig:
    """One training run (the network's sizes come from ``budget``)."""

    data: tuple[str, ...] = ("data/train",)
    hands: tuple[str, ...] = TRAINING_HANDS
    out: str = "runs/tro_grasp"
    steps: int = 20000  # diffusion optimiser steps
    vqvae_steps: int = 2000  # VQ-VAE pretraining steps first (upstream weights are not published)
    budget: str = "cpu"  # cpu (cpu_budget()) or full (upstream sizes)
    batch: int | None = None  # samples per step; None: the budget's batch_size (upstream 16)
    val_objects: int = 8
    val_batches: int = 4
    seed: int = 0
    max_minutes: float | None = None
    threads: int = 1
    device: str = "cpu"  # cpu, cuda or auto (cuda when available)
    checkpoint_every: int = 250
    log_every: int = 25
    require_success: bool = True
    max_penetration_mm: float = 5.0

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise GGNError(f"--budget {self.budget!r}: choose one of {', '.join(BUDGETS)}")
        if self.steps < 0 or self.vqvae_steps < 0 or (self.batch is not None and self.batch < 1):
            raise GGNError("--steps and --vqvae-steps must be >= 0 and --batch >= 1")
        if self.device not in ("cpu", "cuda", "auto") and not self.device.startswith("cuda:"):
            raise GGNError(f"--device {self.device!r}: choose cpu, cuda, cuda:N or auto")

    @classmethod
    def from_cli(cls, *, data: Sequence[str] | None = None, hands: str | None = None,
                 out: str | os.PathLike[str] | None = None, **settings: Any) -> TROTrainConfig:
        """Command-line values: a comma list of hands, paths; ``None`` keeps a field's default."""
        d = cls()
        return cls(data=tuple(data) if data else d.data,
                   hands=d.hands if hands is None else tuple(h.strip() for h in hands.split(",") if h.strip()),
                   out=d.out if out is None else os.fspath(out),
                   **{k: v for k, v in settings.items() if v is not None or k in ("batch", "max_minutes")})

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def model_config(self) -> TROConfig:
        """The budget's TROConfig for this run, every departure from upstream listed."""
        return adapt_config(BUDGETS[self.budget](), self.batch, self.vqvae_steps, self.seed)


def adapt_config(base: TROConfig, batch: int | None, vqvae_steps: int, seed: int) -> TROConfig:
    """``base`` with the run's batch and seed, and the run-level deviations."""
    b = base.batch_size if batch is None else int(batch)
    devs = list(base.deviations)
    devs.append(f"one process, batch {b} (upstream 16 on one GPU); a run is a number of steps, not 300 "
                f"epochs; StepLR x{base.lr_gamma} every {base.lr_step_epochs} epochs of this data "
                f"(ceil(grasps / batch) steps each)")
    devs.append(f"VQ-VAE pretrained here ({vqvae_steps} AdamW steps on the training objects' surface points, "
                f"normalised as downstream): upstream's vqvae.ckpt and its training data and script are not "
                f"published")
    devs.append("the frozen VQ-VAE runs in eval mode during diffusion training (upstream leaves it in train "
                "mode, so its BatchNorm running statistics keep updating)")
    return base.replace(batch_size=b, seed=int(seed), deviations=tuple(devs))


DEFAULTS = TROTrainConfig()


def train_command(
    data: Annotated[list[str] | None, typer.Option("--data", help="Grasp dataset folder or results run (repeatable).")] = None,
    hands: Annotated[str, typer.Option("--hands", help="Comma list of training hands.")] = ",".join(DEFAULTS.hands),
    out: Annotated[Path, typer.Option("--out", help="Run folder (last.pt, model.pt, best.pt, log.jsonl).")] = Path(DEFAULTS.out),
    steps: Annotated[int, typer.Option("--steps", min=0, help="Diffusion optimiser steps.")] = DEFAULTS.steps,
    vqvae_steps: Annotated[int, typer.Option("--vqvae-steps", min=0, help=(
        "VQ-VAE pretraining steps, run first (upstream's vqvae.ckpt is not published)."))] = DEFAULTS.vqvae_steps,
    budget: Annotated[str, typer.Option("--budget", help=(
        "Network size: cpu (reduced, deviations recorded) or full (upstream)."))] = DEFAULTS.budget,
    batch: Annotated[int | None, typer.Option("--batch", min=1, help="Samples per step (default: the budget's).")] = None,
    val_objects: Annotated[int, typer.Option("--val-objects", min=0, help=(
        "Hold out this many objects: held-out loss at every checkpoint, best model in OUT/best.pt."))] = (
        DEFAULTS.val_objects),
    val_batches: Annotated[int, typer.Option("--val-batches", min=1, help="Held-out batches per validation.")] = (
        DEFAULTS.val_batches),
    seed: Annotated[int, typer.Option("--seed")] = DEFAULTS.seed,
    max_minutes: Annotated[float | None, typer.Option("--max-minutes", help="Stop and save after this long.")] = None,
    threads: Annotated[int, typer.Option("--threads", min=1, help="CPU threads.")] = DEFAULTS.threads,
    device: Annotated[str, typer.Option("--device", help=(
        "cpu, cuda[:N] or auto (training only; the draws stay on the CPU generator)."))] = DEFAULTS.device,
    checkpoint_every: Annotated[int, typer.Option("--checkpoint-every", min=1)] = DEFAULTS.checkpoint_every,
    log_every: Annotated[int, typer.Option("--log-every", min=1, help="Steps per log record.")] = DEFAULTS.log_every,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/last.pt.")] = False,
) -> None:
    """Train the TRO-Grasp baseline (VQ-VAE, then graph diffusion on link poses) on annotated grasps."""
    from rich.console import Console

    from baselines.tro_grasp.train import TROTrainer

    console = Console(stderr=True, highlight=False)
    cfg = TROTrainConfig.from_cli(
        data=data, hands=hands, out=out, steps=steps, vqvae_steps=vqvae_steps, budget=budget, batch=batch,
        val_objects=val_objects, val_batches=val_batches, seed=seed, max_minutes=max_minutes, threads=threads,
        device=device, checkpoint_every=checkpoint_every, log_every=log_every)
    trainer = TROTrainer(cfg)
    console.print(f"TRO-Grasp ({trainer.budget}): {trainer.num_parameters / 1e6:.2f} M parameters; data "
                  f"{trainer.data.hash} ({trainer.data.num_grasps} grasps, {len(trainer.data.objects)} objects, "
                  f"hands {', '.join(trainer.train_hands)}); batch {trainer.mcfg.batch_size}; out {cfg.out}")

    def show(rec: dict) -> None:
        if "val_total" in rec:
            console.print(f"step {rec['step']:6d}  held-out loss {rec['val_total']:.4f}")
        elif "vq_total" in rec:
            console.print(f"step {rec['step']:6d}  VQ-VAE chamfer {rec['vq_chamfer']:.4f}  codebook "
                          f"{rec['vq_embedding']:.4f}  perplexity {rec['vq_perplexity']:.1f}  {rec['s_per_step']:.2f} s/step")
        else:
            console.print(f"step {rec['step']:6d}  loss {rec['total']:.4f}  trans {rec['trans']:.4f}  "
                          f"rot {rec['rot']:.4f}  lr {rec['lr']:.2e}  {rec['s_per_step']:.2f} s/step")

    res = trainer.run(resume=resume, progress=show)
    state = "stopped (time budget); rerun with --resume to continue" if res.stopped_early else "done"
    console.print(f"{state} at step {res.step}/{trainer.total_steps}; checkpoint {res.out / 'last.pt'}, "
                  f"model {res.out / 'model.pt'}")
