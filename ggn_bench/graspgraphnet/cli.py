"""``ggn-bench train graspgraphnet``: flow-matching training (resumable), export and shipping.

Registered in the ``train`` group through the ``ggn_bench.trainers`` entry points like every
trainer; the shared options come from :mod:`ggn_bench.training.options`. Torch-free at import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ggn_bench.api import COUNT, FRACTION, POSITIVE, Range, TrainOptions, comma_list, number_option, train_options
from ggn_bench.graspgraphnet.config import TrainConfig

# the option defaults below are read from here, so the CLI and the dataclass cannot disagree
DEFAULTS = TrainConfig()
SHIPPED = Path(__file__).resolve().parent / "checkpoints" / "graspgraphnet.pt"


# one progress line per log record: held-out or training
PROGRESS = {"val_loss": "step {step:6d}  held-out loss {val_loss:.4f}",
            "": "step {step:6d}  loss {loss:.4f}  palm {loss_palm:.4f}  q {loss_q:.4f}  lr {lr:.2e}  "
                "{samples_per_s:.0f} samples/s"}


def train(cfg: TrainConfig, resume: bool, ship: Path | None = None) -> None:
    """Run (or resume) training and print progress; optionally ship the result."""
    from ggn_bench.api import progress_lines, run_and_report
    from ggn_bench.graspgraphnet.train import Trainer, ship_checkpoint

    trainer = Trainer(cfg)
    res = run_and_report(trainer, resume, progress_lines(PROGRESS), f"GraspGraphNet (device {trainer.device})")
    if ship is not None:
        Console(stderr=True, highlight=False).print(f"shipped {ship_checkpoint(res.out, ship, trainer.paths.state)}")


@train_options(DEFAULTS, omit=("budget",), help={"steps": "Total optimiser steps (cosine schedule length)."})
def train_command(
    opts: TrainOptions,
    objects_per_batch: Annotated[int, number_option("--objects-per-batch", range=COUNT)] = DEFAULTS.objects_per_batch,
    grasps_per_object: Annotated[int, number_option("--grasps-per-object", range=COUNT)] = DEFAULTS.grasps_per_object,
    lr: Annotated[float, number_option("--lr", range=POSITIVE, help="Peak learning rate.")] = DEFAULTS.lr,
    lambda_q: Annotated[float, number_option("--lambda-q", range=POSITIVE, help=(
        "Weight of the joint velocities' MSE against the palm's (the paper's lambda; below 1 the palm "
        "gets more of the fit)."))] = DEFAULTS.lambda_q,
    bf16: Annotated[bool, typer.Option("--bf16", help="bf16 autocast (FK and geometry stay fp32).")] = DEFAULTS.bf16,
    device: Annotated[str, typer.Option("--device", help=(
        "auto (CUDA when available), cpu, cuda, ..."))] = DEFAULTS.device,
    no_cross_attention: Annotated[bool, typer.Option("--no-cross-attention", help="Ablation.")] = False,
    no_world_edges: Annotated[bool, typer.Option("--no-world-edges", help="Ablation.")] = False,
    direct_regression: Annotated[bool, typer.Option("--direct-regression", help="Ablation: one-pass x1 - x0.")] = False,
    cone_deg: Annotated[float, number_option("--cone-deg", range=Range(0, 180, unit="degrees"), help=(
        "x0 approach within this angle of a target's (180: uniform on the sphere, as at inference)."
    ))] = DEFAULTS.cone_deg,
    rollout_fraction: Annotated[float, number_option("--rollout-fraction", range=FRACTION, help=(
        "Not in the paper: this share of samples starts from the model's own Euler states "
        "(see --rollout-steps) and learns to reach x1 from there."))] = DEFAULTS.rollout_fraction,
    rollout_steps: Annotated[int, number_option("--rollout-steps", range=Range(2), help=(
        "Euler steps of the sampler whose states --rollout-fraction trains on."))] = DEFAULTS.rollout_steps,
    start_joint_spread: Annotated[float, number_option("--start-joint-spread", range=FRACTION, help=(
        "Not in the paper: start joints drawn within this share of each joint's half-range around "
        "the open hand (in training and at inference)."))] = DEFAULTS.start_joint_spread,
    joint_cost: Annotated[float, number_option("--joint-cost", range=Range(0), help=(
        "Not in the paper: the x0 -> x1 pairing's weight on the RMS normalised joint difference."
    ))] = DEFAULTS.joint_cost,
    t0_fraction: Annotated[float, number_option("--t0-fraction", range=FRACTION, help=(
        "Not in the paper: this share of each batch is trained at flow time 0."))] = DEFAULTS.t0_fraction,
    rollout_repair: Annotated[bool, typer.Option("--rollout-repair", help=(
        "Not in the paper: pair each rollout state (--rollout-fraction) again with its nearest annotated "
        "grasp."))] = DEFAULTS.rollout_repair,
    repair_at_endpoint: Annotated[bool, typer.Option("--repair-at-endpoint", help=(
        "Not in the paper: pair each rollout state (--rollout-fraction) with the grasp nearest to the end "
        "point the model's own velocity predicts from it (a form of --rollout-repair)."
    ))] = DEFAULTS.repair_at_endpoint,
    hand_cycle: Annotated[str | None, typer.Option("--hand-cycle", help=(
        "Not in the paper: the hands of successive steps as a comma list, repeated (a hand named twice "
        "trains twice as often); default each hand in turn."))] = None,
    ship: Annotated[Path | None, typer.Option("--ship", help="Copy the result into this checkpoint folder.")] = None,
) -> None:
    """Train GraspGraphNet by conditional flow matching on annotated grasps."""
    cfg = TrainConfig.from_cli(
        **opts.settings, no_cross_attention=no_cross_attention, no_world_edges=no_world_edges,
        direct_regression=direct_regression, objects_per_batch=objects_per_batch,
        grasps_per_object=grasps_per_object, lr=lr, lambda_q=lambda_q, bf16=bf16, device=device, cone_deg=cone_deg,
        rollout_fraction=rollout_fraction, rollout_steps=rollout_steps, start_joint_spread=start_joint_spread,
        joint_cost=joint_cost, t0_fraction=t0_fraction, rollout_repair=rollout_repair,
        repair_at_endpoint=repair_at_endpoint,
        hand_cycle=None if hand_cycle is None else comma_list(hand_cycle))
    train(cfg, opts.resume, ship)


train_command.shipped_checkpoint = SHIPPED
