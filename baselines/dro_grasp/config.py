"""Hyper-parameters of the DRO-Grasp re-implementation: the upstream full size and a CPU budget.

Upstream sources (zhenyuwei2003/DRO-Grasp @6699d73, read via docs/baselines.md section 1):

* ``configs/model.yaml:2-7``: emb_dim 512, latent_dim 64, pretrain (-> robot encoder detached),
  center_pc True, block_computing True (4 blocks, ``model/network.py:77-95``).
* ``model/encoder.py:40-103``: static DGCNN, k 32 (``:81``), conv widths 64, 64, 128, 256, 512,
  fused 1536 -> emb.
* ``model/encoder.py:106-189``: CVAE point encoder, k 20 (``get_graph_feature`` default),
  dropout 0.5, head 1024 -> 512 -> 256 -> 2*latent.
* ``model/transformer.py:16-24``: 1 block, 4 heads, FFN 1024, dropout 0.
* ``model/mlp.py:14-19``: kernel MLP 2*(emb+latent) -> 300 -> 100 -> 1.
* ``configs/train.yaml``: Adam lr 1e-4, 200 epochs, loss weights KL 0.01, D 1, SE(3) 0.01,
  depth 1, seed 42; gradient-norm clip 0.1 (``train.py:56``); batch of 8 per dataset item
  (``configs/dataset/cmap_dataset.yaml``), 8 GPUs.
* ``configs/pretrain.yaml``: 100 epochs, lr 1e-4, temperature 0.1, batch 32 per GPU.

``DROConfig()`` is the upstream size.  ``cpu_budget()`` shrinks it for a 2-core CPU; every field it
changes is listed, with the reason, in its ``deviations`` tuple, so a run's provenance says what
was not upstream.  ``DROTrainConfig`` is one training run's settings (``ggn-bench train dro_grasp``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ggn_bench.api import RESUME_FREE, GGNError, RunConfig


@dataclass(frozen=True)
class DROConfig:
    """Every knob of the network, the losses and the optimiser (upstream values by default)."""

    name: str = "full"

    # --- network (configs/model.yaml, model/*.py) ---
    emb_dim: int = 512
    latent_dim: int = 64
    n_robot_points: int = 512
    n_object_points: int = 512
    k_encoder: int = 32  # encoder.py:81
    encoder_conv_dims: tuple[int, ...] = (64, 64, 128, 256, 512)  # encoder.py:43-67 (512 hard-coded)
    k_cvae: int = 20  # encoder.py:15 default, :167
    cvae_conv_dims: tuple[int, ...] = (64, 64, 128, 256)  # encoder.py:125-143
    cvae_head_dims: tuple[int, int] = (512, 256)  # encoder.py:149-154
    cvae_dropout: float = 0.5  # encoder.py:151,154
    transformer_blocks: int = 1  # transformer.py:19
    transformer_heads: int = 4  # transformer.py:22
    transformer_ff_dim: int = 1024  # transformer.py:21
    kernel_hidden: tuple[int, ...] = (300, 100)  # mlp.py:18
    center_robot_pc: bool = True  # model.yaml:7, network.py:47-48
    # model.yaml:5 names a pretrained robot encoder, so upstream stage 2 detaches its output
    # (network.py:54-55).  Set False to train the robot encoder end to end (upstream pretrain=null).
    detach_robot_encoder: bool = True
    # Robot points per kernel chunk (upstream: 4x4 blocks of N/4, network.py:77-95).  Numerically
    # irrelevant; bounds the (chunk, M, hidden) pair tensors.
    kernel_chunk: int = 128
    # Recompute each kernel chunk in backward (torch.utils.checkpoint): same gradients, bounded
    # training memory.  Not upstream (a GPU with 80 GB did not need it).
    kernel_checkpoint: bool = False

    # --- losses (configs/train.yaml) ---
    loss_kl_weight: float = 0.01
    loss_d_weight: float = 1.0
    loss_se3_weight: float = 0.01
    loss_depth_weight: float = 1.0

    # --- optimisation (configs/train.yaml, train.py) ---
    lr: float = 1e-4
    grad_clip_norm: float = 0.1
    batch_size: int = 8  # per dataset item; x8 GPUs upstream (effective 64)
    max_epochs: int = 200
    seed: int = 42

    # --- stage 1 pretraining (configs/pretrain.yaml, pretrain_utils.py) ---
    pretrain_temperature: float = 0.1
    pretrain_lr: float = 1e-4
    pretrain_epochs: int = 100
    pretrain_batch_size: int = 32

    deviations: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.emb_dim % self.transformer_heads:
            raise ValueError(f"emb_dim {self.emb_dim} is not divisible by {self.transformer_heads} heads")
        if self.k_encoder > self.n_robot_points or self.k_encoder > self.n_object_points:
            raise ValueError(f"k_encoder {self.k_encoder} exceeds the point count")
        if self.kernel_chunk < 1:
            raise ValueError("kernel_chunk must be >= 1")
        if len(self.cvae_head_dims) != 2:
            raise ValueError("cvae_head_dims must have two entries (upstream linear1, linear2)")

    @property
    def kernel_in_dim(self) -> int:
        """Width of a_i = [robot feature | z] (and of b_j); f takes two of them (mlp.py:17-18)."""
        return self.emb_dim + self.latent_dim

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples become lists)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DROConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error, not silently dropped."""
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ValueError(f"unknown DROConfig field(s): {unknown}")
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**kw)

    def replace(self, **changes: Any) -> DROConfig:
        return dataclasses.replace(self, **changes)


def full() -> DROConfig:
    """The upstream size (emb 512, 512 + 512 points)."""
    return DROConfig()


def cpu_budget() -> DROConfig:
    """A reduced size that trains a usable checkpoint on one CPU core in about two hours.

    Every change is a flagged deviation.  Measured on the 2-core development machine (one thread,
    batch 8, synthesis running on the other core; s per optimiser step): the upstream size does
    not fit; 256 + 256 points at emb 256 took 8.6 s, at emb 128 with a (128, 64) kernel 3.9 s;
    192 robot + 192 object points 1.7 s; 128 + 128 points 0.8 s, but then only 12 of Shadow's 26
    links keep the >= 3 points per-link Kabsch needs (17 at 192 and at 256).  The step is
    bound by memory traffic through the (B, N, M, h1) pair tensors of the kernel, so it scales
    with N * M; 192 robot x 128 object points keeps Shadow's 17 links and costs about 1.2 s.
    """
    changes: dict[str, Any] = {
        "n_robot_points": 192,
        "n_object_points": 128,
        "emb_dim": 128,
        "encoder_conv_dims": (64, 64, 128, 128, 128),
        "k_encoder": 12,
        "k_cvae": 8,
        "transformer_ff_dim": 256,
        "kernel_hidden": (128, 64),
        "kernel_chunk": 192,
    }
    reasons = (
        "n_robot_points 512 -> 192 and n_object_points 512 -> 128: the N*M kernel is about 11x "
        "cheaper (CPU budget); 192 robot points still give >= 3 points to every link that 512 "
        "gives them to on Shadow (17 links), so per-link Kabsch fits the same links",
        "emb_dim 512 -> 128: encoder/transformer/CVAE widths and the kernel input "
        "(2*(128+64) = 384 instead of 1152)",
        "encoder_conv_dims 64, 64, 128, 256, 512 -> 64, 64, 128, 128, 128: the last two DGCNN edge "
        "convs are narrower (fused input 64+64+128+128+128+128 = 640 instead of 1536)",
        "k_encoder 32 -> 12 and k_cvae 20 -> 8: scaled with the point density",
        "transformer_ff_dim 1024 -> 256: kept at 2x emb_dim as upstream",
        "kernel_hidden 300, 100 -> 128, 64: the per-pair MLP dominates the step (memory traffic "
        "through the pair tensors)",
        "kernel_chunk 128 -> 192: memory only, numerically identical",
    )
    return DROConfig(name="cpu_budget", deviations=reasons, **changes)


BUDGETS: dict[str, Callable[[], DROConfig]] = {"cpu": cpu_budget, "full": full}
UPSTREAM_BATCH, UPSTREAM_GPUS = 8, 8


@dataclass(frozen=True)
class DROTrainConfig(RunConfig):
    """One training run (the network's sizes come from ``budget``)."""

    out: str = "runs/dro_grasp"
    checkpoint_every: int = 100
    steps: int = 10000  # stage-2 optimiser steps
    budget: str = "cpu"  # cpu (cpu_budget()) or full (upstream sizes)
    batch: int | None = None  # samples per step; None: the budget's batch_size (upstream 8)
    pretrain_steps: int = 0  # stage-1 contrastive steps before stage 2 (0: skipped)
    # free bits (Kingma et al. 2016): nats per sample the KL term does not charge, spread evenly
    # over the latent's dimensions (each dimension's batch-mean KL counts as at least its share);
    # 0 is upstream's loss, whose latent collapses (docs/baselines.md, the v3 retrain)
    kl_free_bits: float = 0.0
    val_batches: int = 4  # held-out batches per validation

    resume_free: ClassVar[frozenset[str]] = RESUME_FREE | {"steps"}

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.steps < 0 or self.pretrain_steps < 0 or (self.batch is not None and self.batch < 1):
            raise GGNError("--steps and --pretrain-steps must be >= 0 and --batch >= 1")
        if not self.kl_free_bits >= 0:
            raise GGNError(f"--kl-free-bits {self.kl_free_bits}: must be >= 0 (nats per sample)")

    def model_config(self, base: DROConfig | None = None) -> DROConfig:
        """The budget's DROConfig (or ``base``) for this run, every departure from upstream listed."""
        return adapt_config(base or BUDGETS[self.budget](), self.batch, self.pretrain_steps, self.seed,
                            self.kl_free_bits)


def adapt_config(base: DROConfig, batch: int | None, pretrain_steps: int, seed: int,
                 kl_free_bits: float = 0.0) -> DROConfig:
    """``base`` with the run's batch, seed and pretraining switch, and their deviations (the
    free bits are the loss's, given to it by the trainer; here only their deviation)."""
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
    if kl_free_bits > 0:
        devs.append(f"KL free bits: {kl_free_bits:g} nats per sample ({kl_free_bits / base.latent_dim:.4g} per latent "
                    f"dimension, on its batch mean) are not charged; upstream charges every nat, and its latent "
                    f"collapses")
    return base.replace(batch_size=b, seed=int(seed), detach_robot_encoder=pretrain_steps > 0,
                        deviations=tuple(devs))
