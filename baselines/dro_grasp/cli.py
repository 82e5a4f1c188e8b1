"""``ggn-bench train dro_grasp``: DRO-Grasp training (resumable), mounted through the
``ggn_bench.trainers`` entry-point group, and the run settings it parses (:class:`DROTrainConfig`).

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

from baselines.dro_grasp.config import DROConfig, cpu_budget, full
from ggn_bench.errors import GGNError
from ggn_bench.hands.names import TRAINING_HANDS

BUDGETS: dict[str, Callable[[], DROConfig]] = {"cpu": cpu_budget, "full": full}
UPSTREAM_BATCH, UPSTREAM_GPUS = 8, 8


@dataclass(frozen=True)
class DROTrainConfig:
    """One training run (the network's sizes come from ``budget``)."""

    data: tuple[str, ...] = ("data/train",)
    hands: tuple[str, ...] = TRAINING_HANDS
    out: str = "runs/dro_grasp"
    steps: int = 10000  # stage-2 optimiser steps
    budget: str = "cpu"  # cpu (cpu_budget()) or full (upstream sizes)
    batch: int | None = None  # samples per step; None: the budget's batch_size (upstream 8)
    pretrain_steps: int = 0  # stage-1 contrastive steps before stage 2 (0: skipped)
    val_objects: int = 8
    val_batches: int = 4  # held-out batches per validation
    seed: int = 0
    max_minutes: float | None = None
    threads: int = 1
    checkpoint_every: int = 100
    log_every: int = 10
    require_success: bool = True
    max_penetration_mm: float = 5.0

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise GGNError(f"--budget {self.budget!r}: choose one of {', '.join(BUDGETS)}")
        if self.steps < 0 or self.pretrain_steps < 0 or (self.batch is not None and self.batch < 1):
            raise GGNError("--steps and --pretrain-steps must be >= 0 and --batch >= 1")

    @classmethod
    def from_cli(cls, *, data: Sequence[str] | None = None, hands: str | None = None,
                 out: str | os.PathLike[str] | None = None, **settings: Any) -> DROTrainConfig:
        """Command-line values: a comma list of hands, paths; ``None`` keeps a field's default."""
        d = cls()
        return cls(data=tuple(data) if data else d.data,
                   hands=d.hands if hands is None else tuple(h.strip() for h in hands.split(",") if h.strip()),
                   out=d.out if out is None else os.fspath(out),
                   **{k: v for k, v in settings.items() if v is not None or k in ("batch", "max_minutes")})

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def model_config(self) -> DROConfig:
        """The budget's DROConfig for this run, every departure from upstream listed."""
        return adapt_config(BUDGETS[self.budget](), self.batch, self.pretrain_steps, self.seed)


def adapt_config(base: DROConfig, batch: int | None, pretrain_steps: int, seed: int) -> DROConfig:
    """``base`` with the run's batch, seed and pretraining switch, and their deviations."""
    b = base.batch_size if batch is None else int(batch)
    devs = list(base.deviations)
    devs.append(f"one process, effective batch {b} (upstream {UPSTREAM_BATCH} per GPU x {UPSTREAM_GPUS} GPUs "
                f"= {UPSTREAM_BATCH * UPSTREAM_GPUS}); a run is a number of steps, not 200 epochs")
    if pretrain_steps > 0:
        devs.append(f"stage-1 pretraining: {pretrain_steps} steps of batch {base.pretrain_batch_size} on the "
                    f"stage-2 training grasps (upstream: 100 epochs, batch 32 x 8 GPUs, on MultiDex)")
    else:
        devs.append("stage-1 contrastive pretraining skipped: the robot encoder is trained end to end in "
                    "stage 2 (detach_robot_encoder False; upstream pretrains it and detaches its output)")
    return base.replace(batch_size=b, seed=int(seed), detach_robot_encoder=pretrain_steps > 0,
                        deviations=tuple(devs))


# the option defaults below are read from here, so the CLI and the dataclass cannot disagree
DEFAULTS = DROTrainConfig()


def train_command(
    data: Annotated[list[str] | None, typer.Option("--data", help="Grasp dataset folder or results run (repeatable).")] = None,
    hands: Annotated[str, typer.Option("--hands", help="Comma list of training hands.")] = ",".join(DEFAULTS.hands),
    out: Annotated[Path, typer.Option("--out", help="Run folder (last.pt, model.pt, best.pt, log.jsonl).")] = Path(DEFAULTS.out),
    steps: Annotated[int, typer.Option("--steps", min=0, help="Stage-2 optimiser steps.")] = DEFAULTS.steps,
    budget: Annotated[str, typer.Option("--budget", help=(
        "Network size: cpu (reduced, deviations recorded) or full (upstream)."))] = DEFAULTS.budget,
    batch: Annotated[int | None, typer.Option("--batch", min=1, help=(
        "Samples per step (default: the budget's, upstream's 8 per GPU)."))] = None,
    pretrain_steps: Annotated[int, typer.Option("--pretrain-steps", min=0, help=(
        "Stage-1 contrastive steps on the robot encoder first (0: skipped, the encoder trains in stage 2)."))] = (
        DEFAULTS.pretrain_steps),
    val_objects: Annotated[int, typer.Option("--val-objects", min=0, help=(
        "Hold out this many objects: validation loss at every checkpoint, best model in OUT/best.pt."))] = (
        DEFAULTS.val_objects),
    val_batches: Annotated[int, typer.Option("--val-batches", min=1, help="Held-out batches per validation.")] = (
        DEFAULTS.val_batches),
    seed: Annotated[int, typer.Option("--seed")] = DEFAULTS.seed,
    max_minutes: Annotated[float | None, typer.Option("--max-minutes", help="Stop and save after this long.")] = None,
    threads: Annotated[int, typer.Option("--threads", min=1, help="CPU threads.")] = DEFAULTS.threads,
    checkpoint_every: Annotated[int, typer.Option("--checkpoint-every", min=1)] = DEFAULTS.checkpoint_every,
    log_every: Annotated[int, typer.Option("--log-every", min=1, help="Steps per log record.")] = DEFAULTS.log_every,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/last.pt.")] = False,
) -> None:
    """Train the DRO-Grasp baseline (stage 2: KL + D + SE(3) + depth) on annotated grasps."""
    from rich.console import Console

    from baselines.dro_grasp.train import DROTrainer

    console = Console(stderr=True, highlight=False)
    cfg = DROTrainConfig.from_cli(
        data=data, hands=hands, out=out, steps=steps, budget=budget, batch=batch, pretrain_steps=pretrain_steps,
        val_objects=val_objects, val_batches=val_batches, seed=seed, max_minutes=max_minutes, threads=threads,
        checkpoint_every=checkpoint_every, log_every=log_every)
    trainer = DROTrainer(cfg)
    console.print(f"DRO-Grasp ({trainer.budget}): {trainer.num_parameters / 1e6:.2f} M parameters; data "
                  f"{trainer.data.hash} ({trainer.data.num_grasps} grasps, {len(trainer.data.objects)} objects, "
                  f"hands {', '.join(trainer.train_hands)}); batch {trainer.mcfg.batch_size}; out {cfg.out}")

    def show(rec: dict) -> None:
        if "val_total" in rec:
            console.print(f"step {rec['step']:6d}  held-out loss {rec['val_total']:.4f}  D {rec['val_d']:.4f}")
        elif "pretrain_loss" in rec:
            console.print(f"step {rec['step']:6d}  pretrain InfoNCE {rec['pretrain_loss']:.4f}  "
                          f"order {rec['pretrain_order']:.3f}  {rec['s_per_step']:.2f} s/step")
        else:
            console.print(f"step {rec['step']:6d}  loss {rec['total']:.4f}  kl {rec['kl']:.4f}  D {rec['d']:.4f}  "
                          f"se3 {rec['se3']:.4f}  depth {rec['depth']:.4f}  {rec['s_per_step']:.2f} s/step")

    res = trainer.run(resume=resume, progress=show)
    state = "stopped (time budget); rerun with --resume to continue" if res.stopped_early else "done"
    console.print(f"{state} at step {res.step}/{trainer.total_steps}; checkpoint {res.out / 'last.pt'}, "
                  f"model {res.out / 'model.pt'}")
