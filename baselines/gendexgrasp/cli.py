"""``ggn-bench train gendexgrasp``: CMap-CVAE training (resumable), mounted through the
``ggn_bench.trainers`` entry-point group, and the run settings it parses (:class:`GenDexTrainConfig`).

Torch-free at import (typer and the dataclass configs only); torch loads when the command runs.
The command first computes (or loads from the cache) the training contact maps, then trains.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from baselines.gendexgrasp.config import GenDexConfig, cpu_budget, upstream
from ggn_bench.errors import GGNError
from ggn_bench.hands.names import TRAINING_HANDS

BUDGETS: dict[str, Callable[[], GenDexConfig]] = {"cpu": cpu_budget, "upstream": upstream}


@dataclass(frozen=True)
class GenDexTrainConfig:
    """One training run (the network and recipe come from ``budget``)."""

    data: tuple[str, ...] = ("data/train",)
    hands: tuple[str, ...] = TRAINING_HANDS
    out: str = "runs/gendexgrasp"
    budget: str = "cpu"  # cpu (cpu_budget(): fewer epochs) or upstream
    epochs: int | None = None  # None: the budget's
    batch: int | None = None  # None: the budget's (upstream 128)
    val_objects: int = 8
    seed: int = 42  # upstream's seed (train_cvae.py:48)
    max_minutes: float | None = None
    threads: int = 1
    checkpoint_every: int = 50  # steps between resumable saves
    log_every: int = 10
    cache_dir: str | None = None  # contact-map cache; None: OUT/cmap_cache
    max_grasps_per_pair: int | None = None  # smoke tests: the first K grasps of every pair
    require_success: bool = True
    max_penetration_mm: float = 5.0

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise GGNError(f"--budget {self.budget!r}: choose one of {', '.join(BUDGETS)}")
        if (self.epochs is not None and self.epochs < 1) or (self.batch is not None and self.batch < 1):
            raise GGNError("--epochs and --batch must be >= 1")
        if self.max_grasps_per_pair is not None and self.max_grasps_per_pair < 1:
            raise GGNError("--max-grasps-per-pair must be >= 1")

    @classmethod
    def from_cli(cls, *, data: Sequence[str] | None = None, hands: str | None = None,
                 out: str | os.PathLike[str] | None = None, **settings: Any) -> GenDexTrainConfig:
        """Command-line values: a comma list of hands, paths; ``None`` keeps a field's default."""
        d = cls()
        nullable = ("epochs", "batch", "max_minutes", "cache_dir", "max_grasps_per_pair")
        return cls(data=tuple(data) if data else d.data,
                   hands=d.hands if hands is None else tuple(h.strip() for h in hands.split(",") if h.strip()),
                   out=d.out if out is None else os.fspath(out),
                   **{k: v for k, v in settings.items() if v is not None or k in nullable})

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @property
    def cache_path(self) -> Path:
        return Path(self.cache_dir) if self.cache_dir else Path(self.out) / "cmap_cache"

    def model_config(self) -> GenDexConfig:
        return adapt_config(BUDGETS[self.budget](), self)


def adapt_config(base: GenDexConfig, run: GenDexTrainConfig) -> GenDexConfig:
    """``base`` with the run's epochs, batch and seed, every change from upstream recorded."""
    up = upstream()
    epochs = base.epochs if run.epochs is None else int(run.epochs)
    batch = base.batch_size if run.batch is None else int(run.batch)
    devs = list(base.deviations)
    if epochs != base.epochs:  # the budget's own epochs entry no longer applies
        devs = [d for d in devs if not d.startswith("epochs ")]
        devs.append(f"epochs {up.epochs} -> {epochs} (set for this run)")
    if batch != up.batch_size:
        devs.append(f"batch {up.batch_size} -> {batch} (set for this run)")
    if run.seed != up.seed:
        devs.append(f"seed {up.seed} -> {run.seed}")
    if run.max_grasps_per_pair is not None:
        devs.append(f"only the first {run.max_grasps_per_pair} grasps of every (hand, object) pair (a smoke run)")
    return base.replace(epochs=epochs, batch_size=batch, seed=int(run.seed), deviations=tuple(devs))


DEFAULTS = GenDexTrainConfig()


def train_command(
    data: Annotated[list[str] | None, typer.Option("--data", help="Grasp dataset folder or results run (repeatable).")] = None,
    hands: Annotated[str, typer.Option("--hands", help="Comma list of training hands.")] = ",".join(DEFAULTS.hands),
    out: Annotated[Path, typer.Option("--out", help="Run folder (last.pt, model.pt, best.pt, log.jsonl).")] = Path(DEFAULTS.out),
    budget: Annotated[str, typer.Option("--budget", help="cpu (fewer epochs, recorded) or upstream (36 epochs).")] = (
        DEFAULTS.budget),
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Epochs (default: the budget's).")] = None,
    batch: Annotated[int | None, typer.Option("--batch", min=1, help="Batch size (default: upstream's 128).")] = None,
    val_objects: Annotated[int, typer.Option("--val-objects", min=0, help=(
        "Hold out this many objects: held-out recon after every epoch, best epoch in OUT/best.pt."))] = (
        DEFAULTS.val_objects),
    seed: Annotated[int, typer.Option("--seed")] = DEFAULTS.seed,
    max_minutes: Annotated[float | None, typer.Option("--max-minutes", help="Stop and save after this long.")] = None,
    threads: Annotated[int, typer.Option("--threads", min=1, help="CPU threads.")] = DEFAULTS.threads,
    checkpoint_every: Annotated[int, typer.Option("--checkpoint-every", min=1, help="Steps between saves.")] = (
        DEFAULTS.checkpoint_every),
    log_every: Annotated[int, typer.Option("--log-every", min=1, help="Steps per log record.")] = DEFAULTS.log_every,
    cache_dir: Annotated[Path | None, typer.Option("--cache-dir", help=(
        "Contact-map cache (default OUT/cmap_cache); shareable between runs."))] = None,
    max_grasps_per_pair: Annotated[int | None, typer.Option("--max-grasps-per-pair", min=1, help=(
        "Use only the first K grasps of every (hand, object) pair (smoke runs)."))] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/last.pt.")] = False,
) -> None:
    """Train the GenDexGrasp CMap-CVAE on contact maps of annotated grasps."""
    from rich.console import Console

    from baselines.gendexgrasp.train import GenDexTrainer

    console = Console(stderr=True, highlight=False)
    cfg = GenDexTrainConfig.from_cli(
        data=data, hands=hands, out=out, budget=budget, epochs=epochs, batch=batch, val_objects=val_objects,
        seed=seed, max_minutes=max_minutes, threads=threads, checkpoint_every=checkpoint_every, log_every=log_every,
        cache_dir=None if cache_dir is None else os.fspath(cache_dir), max_grasps_per_pair=max_grasps_per_pair)
    trainer = GenDexTrainer(cfg)
    console.print(f"GenDexGrasp CVAE ({trainer.budget}): {trainer.num_parameters / 1e6:.2f} M parameters; data "
                  f"{trainer.data.hash} ({trainer.data.num_grasps} grasps, {len(trainer.data.objects)} objects); "
                  f"batch {trainer.mcfg.batch_size}, {trainer.mcfg.epochs} epochs; out {cfg.out}")

    def show(rec: dict) -> None:
        if "message" in rec:
            console.print(rec["message"])
        elif "val_recon" in rec:
            console.print(f"epoch {rec['epoch']:3d}  held-out recon {rec['val_recon']:.4f}  kld {rec['val_kld']:.3f}")
        else:
            console.print(f"epoch {rec['epoch']:3d} step {rec['step']:6d}  loss {rec['total']:.3f}  recon "
                          f"{rec['recon']:.4f}  kld {rec['kld']:.3f}  {rec['s_per_step']:.2f} s/step")

    res = trainer.run(resume=resume, progress=show)
    state = "stopped (time budget); rerun with --resume to continue" if res.stopped_early else "done"
    console.print(f"{state} at epoch {res.epoch}/{trainer.mcfg.epochs}, step {res.step}; checkpoint "
                  f"{res.out / 'last.pt'}, best {res.out / 'best.pt'}")
