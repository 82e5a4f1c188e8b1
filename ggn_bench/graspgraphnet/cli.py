"""``ggn-bench train graspgraphnet``: flow-matching training (resumable), export and shipping."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ggn_bench.graspgraphnet.config import TrainConfig

app = typer.Typer(no_args_is_help=True, help="Train learned methods.")
console = Console(stderr=True, highlight=False)

# the option defaults below are read from here, so the CLI and the dataclass cannot disagree
DEFAULTS = TrainConfig()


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
    hands: Annotated[str, typer.Option("--hands", help="Comma list of training hands.")] = ",".join(DEFAULTS.hands),
    out: Annotated[Path, typer.Option("--out", help="Run folder (checkpoints, log.jsonl, loss.png).")] = Path(DEFAULTS.out),
    steps: Annotated[int, typer.Option("--steps", help="Total optimiser steps (cosine schedule length).")] = DEFAULTS.steps,
    objects_per_batch: Annotated[int, typer.Option("--objects-per-batch")] = DEFAULTS.objects_per_batch,
    grasps_per_object: Annotated[int, typer.Option("--grasps-per-object")] = DEFAULTS.grasps_per_object,
    lr: Annotated[float, typer.Option("--lr")] = DEFAULTS.lr,
    seed: Annotated[int, typer.Option("--seed")] = DEFAULTS.seed,
    bf16: Annotated[bool, typer.Option("--bf16", help="bf16 autocast (FK and geometry stay fp32).")] = DEFAULTS.bf16,
    max_minutes: Annotated[float | None, typer.Option("--max-minutes", help="Stop and save after this long.")] = (
        DEFAULTS.max_minutes),
    device: Annotated[str, typer.Option("--device", help="auto (CUDA when available), cpu, cuda, ...")] = DEFAULTS.device,
    threads: Annotated[int, typer.Option("--threads", help="CPU threads.")] = DEFAULTS.threads,
    checkpoint_every: Annotated[int, typer.Option("--checkpoint-every")] = DEFAULTS.checkpoint_every,
    log_every: Annotated[int, typer.Option("--log-every", help="Steps per log record.")] = DEFAULTS.log_every,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/last.pt.")] = False,
    no_cross_attention: Annotated[bool, typer.Option("--no-cross-attention", help="Ablation.")] = False,
    no_world_edges: Annotated[bool, typer.Option("--no-world-edges", help="Ablation.")] = False,
    direct_regression: Annotated[bool, typer.Option("--direct-regression", help="Ablation: one-pass x1 - x0.")] = False,
    cone_deg: Annotated[float, typer.Option("--cone-deg", help=(
        "x0 approach within this angle of a target's (180: uniform on the sphere, as at inference)."))] = DEFAULTS.cone_deg,
    val_objects: Annotated[int, typer.Option("--val-objects", help=(
        "Hold out this many objects: validation loss at every checkpoint, best model in OUT/best.pt."))] = (
        DEFAULTS.val_objects),
    init_from: Annotated[Path | None, typer.Option("--init-from", help=(
        "Warm start from this checkpoint's weights (same model config; fresh optimiser and schedule)."))] = None,
    rollout_fraction: Annotated[float, typer.Option("--rollout-fraction", min=0.0, max=1.0, help=(
        "Not in the paper: this share of samples starts from the model's own Euler states "
        "(see --rollout-steps) and learns to reach x1 from there."))] = DEFAULTS.rollout_fraction,
    rollout_steps: Annotated[int, typer.Option("--rollout-steps", min=2, help=(
        "Euler steps of the sampler whose states --rollout-fraction trains on."))] = DEFAULTS.rollout_steps,
    ship: Annotated[Path | None, typer.Option("--ship", help="Copy the result into this checkpoint folder.")] = None,
) -> None:
    """Train GraspGraphNet by conditional flow matching on annotated grasps."""
    cfg = TrainConfig.from_cli(
        data=data, hands=hands, out=out, init_from=init_from, no_cross_attention=no_cross_attention,
        no_world_edges=no_world_edges, direct_regression=direct_regression, steps=steps,
        objects_per_batch=objects_per_batch, grasps_per_object=grasps_per_object, lr=lr, seed=seed, bf16=bf16,
        max_minutes=max_minutes, device=device, threads=threads, checkpoint_every=checkpoint_every,
        log_every=log_every, cone_deg=cone_deg, val_objects=val_objects, rollout_fraction=rollout_fraction,
        rollout_steps=rollout_steps)
    train(cfg, resume, ship)
