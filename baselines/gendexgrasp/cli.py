"""``ggn-bench train gendexgrasp``: CMap-CVAE training (resumable), mounted through the
``ggn_bench.trainers`` entry-point group; the shared options come from
:mod:`ggn_bench.training.options`, the run settings from :class:`~.config.GenDexTrainConfig`.

Torch-free at import (typer and the dataclass configs only); torch loads when the command runs.
The command first computes (or loads from the cache) the training contact maps, then trains.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from baselines.gendexgrasp.config import GenDexTrainConfig
from ggn_bench.api import COUNT, TrainOptions, number_option, train_options

__all__ = ["DEFAULTS", "GenDexTrainConfig", "train_command"]

DEFAULTS = GenDexTrainConfig()


# one progress line per log record: a note (contact maps), held-out, training
PROGRESS = {"message": "{message}",
            "val_recon": "epoch {epoch:3d}  held-out recon {val_recon:.4f}  kld {val_kld:.3f}",
            "": "epoch {epoch:3d} step {step:6d}  loss {total:.3f}  recon {recon:.4f}  kld {kld:.3f}  "
                "{s_per_step:.2f} s/step"}


@train_options(DEFAULTS, omit=("steps",), help={
    "budget": "cpu (fewer epochs, recorded) or full (upstream's 36 epochs; 'upstream' is a deprecated alias).",
    "val_objects": "Hold out this many objects: held-out recon after every epoch, best epoch in best.pt."})
def train_command(
    opts: TrainOptions,
    epochs: Annotated[int | None, number_option("--epochs", range=COUNT, help=(
        "Epochs (default: the budget's)."))] = None,
    batch: Annotated[int | None, number_option("--batch", range=COUNT, help=(
        "Batch size (default: upstream's 128)."))] = None,
    cache_dir: Annotated[Path | None, typer.Option("--cache-dir", help=(
        "Contact-map cache (default OUT/cmap_cache); shareable between runs."))] = None,
    max_grasps_per_pair: Annotated[int | None, number_option("--max-grasps-per-pair", range=COUNT, help=(
        "Use only the first K grasps of every (hand, object) pair (smoke runs)."))] = None,
) -> None:
    """Train the GenDexGrasp CMap-CVAE on contact maps of annotated grasps."""
    from baselines.gendexgrasp.train import GenDexTrainer
    from ggn_bench.api import progress_lines, run_and_report

    cfg = GenDexTrainConfig.from_cli(**opts.settings, epochs=epochs, batch=batch, cache_dir=cache_dir,
                                     max_grasps_per_pair=max_grasps_per_pair)
    trainer = GenDexTrainer(cfg)
    run_and_report(trainer, opts.resume, progress_lines(PROGRESS), f"GenDexGrasp CVAE ({trainer.budget}); batch "
                                               f"{trainer.mcfg.batch_size}, {trainer.mcfg.epochs} epochs")


train_command.shipped_checkpoint = Path(__file__).resolve().parent / "checkpoints" / "gendexgrasp_cpu.pt"
