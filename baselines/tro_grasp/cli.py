"""``ggn-bench train tro_grasp``: TRO-Grasp training (VQ-VAE pretraining, then the diffusion
model; resumable), mounted through the ``ggn_bench.trainers`` entry points; the shared options
come from :mod:`ggn_bench.training.options`, the run settings from :class:`~.config.TROTrainConfig`.

Torch-free at import (typer and the dataclass configs only): the ``train`` group lists this
command without loading the model; torch loads when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from baselines.tro_grasp.config import TROTrainConfig
from ggn_bench.api import COUNT, STEPS, TrainOptions, number_option, train_options

__all__ = ["DEFAULTS", "TROTrainConfig", "train_command"]

DEFAULTS = TROTrainConfig()


# one progress line per log record: held-out, the VQ-VAE stage or diffusion
PROGRESS = {"val_total": "step {step:6d}  held-out loss {val_total:.4f}",
            "vq_total": "step {step:6d}  VQ-VAE chamfer {vq_chamfer:.4f}  codebook {vq_embedding:.4f}  "
                        "perplexity {vq_perplexity:.1f}  {s_per_step:.2f} s/step",
            "": "step {step:6d}  loss {total:.4f}  trans {trans:.4f}  rot {rot:.4f}  lr {lr:.2e}  "
                "{s_per_step:.2f} s/step"}


@train_options(DEFAULTS, help={"steps": "Diffusion optimiser steps."})
def train_command(
    opts: TrainOptions,
    vqvae_steps: Annotated[int, number_option("--vqvae-steps", range=STEPS, help=(
        "VQ-VAE pretraining steps, run first (upstream's vqvae.ckpt is not published)."))] = DEFAULTS.vqvae_steps,
    batch: Annotated[int | None, number_option("--batch", range=COUNT, help=(
        "Samples per step (default: the budget's)."))] = None,
    val_batches: Annotated[int, number_option("--val-batches", range=COUNT, help=(
        "Held-out batches per validation."))] = DEFAULTS.val_batches,
    vq_restart_after: Annotated[int, number_option("--vq-restart-after", range=STEPS, help=(
        "Not upstream: move a VQ-VAE code no token used for this many pretraining steps onto an encoder "
        "output (0: never, as upstream)."))] = DEFAULTS.vq_restart_after,
    device: Annotated[str, typer.Option("--device", help=(
        "cpu, cuda[:N] or auto (training only; the draws stay on the CPU generator)."))] = DEFAULTS.device,
) -> None:
    """Train the TRO-Grasp baseline (VQ-VAE, then graph diffusion on link poses) on annotated grasps."""
    from baselines.tro_grasp.train import TROTrainer
    from ggn_bench.api import progress_lines, run_and_report

    cfg = TROTrainConfig.from_cli(**opts.settings, vqvae_steps=vqvae_steps, batch=batch, val_batches=val_batches,
                                  device=device, vq_restart_after=vq_restart_after)
    trainer = TROTrainer(cfg)
    run_and_report(trainer, opts.resume, progress_lines(PROGRESS),
                   f"TRO-Grasp ({trainer.budget}); batch {trainer.mcfg.batch_size}")


train_command.shipped_checkpoint = Path(__file__).resolve().parent / "checkpoints" / "tro_grasp_cpu.pt"
