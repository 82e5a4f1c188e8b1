"""``ggn-bench train dro_grasp``: DRO-Grasp training (resumable), mounted through the
``ggn_bench.trainers`` entry-point group; the shared options come from
:mod:`ggn_bench.training.options`, the run settings from :class:`~.config.DROTrainConfig`.

Torch-free at import (typer and the dataclass configs only): the ``train`` group lists this
command without loading the model; torch loads when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from baselines.dro_grasp.config import DROTrainConfig
from ggn_bench.api import COUNT, STEPS, Range, TrainOptions, number_option, train_options

__all__ = ["DEFAULTS", "DROTrainConfig", "train_command"]

# the option defaults below are read from here, so the CLI and the dataclass cannot disagree
DEFAULTS = DROTrainConfig()
NATS = Range(0, unit="nats")


# one progress line per log record: held-out, stage 1 or stage 2
PROGRESS = {"val_total": "step {step:6d}  held-out loss {val_total:.4f}  D {val_d:.4f} (prior z: {val_d_prior:.4f})",
            "pretrain_loss": "step {step:6d}  pretrain InfoNCE {pretrain_loss:.4f}  order {pretrain_order:.3f}  "
                             "{s_per_step:.2f} s/step",
            "": "step {step:6d}  loss {total:.4f}  kl {kl:.4f}  D {d:.4f}  se3 {se3:.4f}  depth {depth:.4f}  "
                "{s_per_step:.2f} s/step"}


@train_options(DEFAULTS, help={"steps": "Stage-2 optimiser steps."})
def train_command(
    opts: TrainOptions,
    batch: Annotated[int | None, number_option("--batch", range=COUNT, help=(
        "Samples per step (default: the budget's, upstream's 8 per GPU)."))] = None,
    pretrain_steps: Annotated[int, number_option("--pretrain-steps", range=STEPS, help=(
        "Stage-1 contrastive steps on the robot encoder first (0: skipped, the encoder trains in stage 2)."))] = (
        DEFAULTS.pretrain_steps),
    val_batches: Annotated[int, number_option("--val-batches", range=COUNT, help=(
        "Held-out batches per validation."))] = DEFAULTS.val_batches,
    kl_free_bits: Annotated[float, number_option("--kl-free-bits", range=NATS, help=(
        "Nats per sample the KL term leaves uncharged (free bits; 0: upstream's loss, whose latent collapses)."))] = (
        DEFAULTS.kl_free_bits),
) -> None:
    """Train the DRO-Grasp baseline (stage 2: KL + D + SE(3) + depth) on annotated grasps."""
    from baselines.dro_grasp.train import DROTrainer
    from ggn_bench.api import progress_lines, run_and_report

    cfg = DROTrainConfig.from_cli(**opts.settings, batch=batch, pretrain_steps=pretrain_steps, val_batches=val_batches,
                                  kl_free_bits=kl_free_bits)
    trainer = DROTrainer(cfg)
    run_and_report(trainer, opts.resume, progress_lines(PROGRESS),
                   f"DRO-Grasp ({trainer.budget}); batch {trainer.mcfg.batch_size}")


train_command.shipped_checkpoint = Path(__file__).resolve().parent / "checkpoints" / "dro_grasp_cpu.pt"
