"""``ggn-bench train graspgraphnet``: flow-matching training (resumable), export and shipping."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ggn_bench.graspgraphnet.config import ModelConfig, TrainConfig

app = typer.Typer(no_args_is_help=True, help="Train learned methods.")
console = Console(stderr=True, highlight=False)


def make_config(data: list[str], hands: str, out: Path, steps: int, objects_per_batch: int, grasps_per_object: int,
                lr: float, seed: int, bf16: bool, max_minutes: float | None, device: str, threads: int,
                checkpoint_every: int, no_cross_attention: bool, no_world_edges: bool,
                direct_regression: bool, log_every: int = 10, cone_deg: float = 30.0,
                init_from: Path | None = None, val_objects: int = 0, rollout_fraction: float = 0.0,
                rollout_steps: int = 3) -> TrainConfig:
    model = ModelConfig(cross_attention=not no_cross_attention, world_edges=not no_world_edges,
                        direct_regression=direct_regression)
    return TrainConfig(data=tuple(data), hands=tuple(h.strip() for h in hands.split(",") if h.strip()), out=str(out),
                       steps=steps, objects_per_batch=objects_per_batch, grasps_per_object=grasps_per_object, lr=lr,
                       seed=seed, bf16=bf16, max_minutes=max_minutes, device=device, threads=threads,
                       checkpoint_every=checkpoint_every, log_every=log_every, cone_deg=cone_deg,
                       init_from=str(init_from) if init_from else None, val_objects=val_objects,
                       rollout_fraction=rollout_fraction, rollout_steps=rollout_steps, model=model)


def train(cfg: TrainConfig, resume: bool, ship: Path | None = None) -> None:
    """Run (or resume) training and print progress; optionally ship the result."""
    from ggn_bench.graspgraphnet.train import Trainer, ship_checkpoint

    trainer = Trainer(cfg)
    n = trainer.model.num_parameters()
    console.print(f"GraspGraphNet: {n / 1e6:.2f} M parameters; device {trainer.device}; data {trainer.data.hash} "
                  f"({trainer.data.num_grasps} grasps, {len(trainer.data.objects)} objects, hands "
                  f"{', '.join(trainer.train_hands)}); out {cfg.out}")

    def show(rec: dict) -> None:
        console.print(f"step {rec['step']:6d}  loss {rec['loss']:.4f}  palm {rec['loss_palm']:.4f}  "
                      f"q {rec['loss_q']:.4f}  lr {rec['lr']:.2e}  {rec['samples_per_s']:.0f} samples/s")

    res = trainer.run(resume=resume, progress=show)
    state = "stopped (time budget); rerun with --resume to continue" if res.stopped_early else "done"
    console.print(f"{state} at step {res.step}/{cfg.steps}; checkpoint {res.out / 'last.pt'}, model {res.out / 'model.pt'}")
    if ship is not None:
        console.print(f"shipped {ship_checkpoint(res.out, ship)}")


@app.command("graspgraphnet")
def graspgraphnet_cmd(
    data: Annotated[list[str] | None, typer.Option("--data", help="Grasp dataset folder or results run (repeatable).")] = None,
    hands: Annotated[str, typer.Option("--hands", help="Comma list of training hands.")] = "barrett,allegro,shadow",
    out: Annotated[Path, typer.Option("--out", help="Run folder (checkpoints, log.jsonl, loss.png).")] = Path("runs/graspgraphnet"),
    steps: Annotated[int, typer.Option("--steps", help="Total optimiser steps (cosine schedule length).")] = 20000,
    objects_per_batch: Annotated[int, typer.Option("--objects-per-batch")] = 8,
    grasps_per_object: Annotated[int, typer.Option("--grasps-per-object")] = 32,
    lr: Annotated[float, typer.Option("--lr")] = 3e-4,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    bf16: Annotated[bool, typer.Option("--bf16", help="bf16 autocast (FK and geometry stay fp32).")] = False,
    max_minutes: Annotated[float | None, typer.Option("--max-minutes", help="Stop and save after this long.")] = None,
    device: Annotated[str, typer.Option("--device", help="auto (CUDA when available), cpu, cuda, ...")] = "auto",
    threads: Annotated[int, typer.Option("--threads", help="CPU threads.")] = 1,
    checkpoint_every: Annotated[int, typer.Option("--checkpoint-every")] = 250,
    log_every: Annotated[int, typer.Option("--log-every", help="Steps per log record.")] = 10,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/last.pt.")] = False,
    no_cross_attention: Annotated[bool, typer.Option("--no-cross-attention", help="Ablation.")] = False,
    no_world_edges: Annotated[bool, typer.Option("--no-world-edges", help="Ablation.")] = False,
    direct_regression: Annotated[bool, typer.Option("--direct-regression", help="Ablation: one-pass x1 - x0.")] = False,
    cone_deg: Annotated[float, typer.Option("--cone-deg", help=(
        "x0 approach within this angle of a target's (180: uniform on the sphere, as at inference)."))] = 30.0,
    val_objects: Annotated[int, typer.Option("--val-objects", help=(
        "Hold out this many objects: validation loss at every checkpoint, best model in OUT/best.pt."))] = 0,
    init_from: Annotated[Path | None, typer.Option("--init-from", help=(
        "Warm start from this checkpoint's weights (same model config; fresh optimiser and schedule)."))] = None,
    rollout_fraction: Annotated[float, typer.Option("--rollout-fraction", min=0.0, max=1.0, help=(
        "Not in the paper: this share of samples starts from the model's own Euler states "
        "(see --rollout-steps) and learns to reach x1 from there."))] = 0.0,
    rollout_steps: Annotated[int, typer.Option("--rollout-steps", min=2, help=(
        "Euler steps of the sampler whose states --rollout-fraction trains on."))] = 3,
    ship: Annotated[Path | None, typer.Option("--ship", help="Copy the result into this checkpoint folder.")] = None,
) -> None:
    """Train GraspGraphNet by conditional flow matching on annotated grasps."""
    cfg = make_config(data or ["data/train"], hands, out, steps, objects_per_batch, grasps_per_object, lr, seed, bf16,
                      max_minutes, device, threads, checkpoint_every, no_cross_attention, no_world_edges,
                      direct_regression, log_every, cone_deg, init_from, val_objects, rollout_fraction, rollout_steps)
    train(cfg, resume, ship)
