"""Hyper-parameters of the TRO-Grasp re-implementation: the upstream full size and a CPU budget.

Upstream sources (Barrybarry-Smith/TRO-Grasp @8ccfba5; docs/baselines.md section 2 of the shared
method notes):

* ``config/train.yaml``: VQ-VAE (1024 x 16 codebook, 25 patches of 64 dims, 40 decoded points
  per patch, beta 0.25); 25 object patches, 25 link nodes; BPS 124 points, radius 1; N_t 10;
  linear betas 1e-4 .. 0.02, M 1000, eta 1, lambda 0.2; denoiser t_embed 200, V_object_dims
  [3, 1, 64], **V_robot_dims [3, 3, 64]** (so only the first 64 of the 128 link-embedding
  channels reach the denoiser, ``model/denoiser.py:312-325``), width 384, 6 layers, groups of 32
  channels, readout hidden [256, 128]; loss weights 1, 1; Adam 1e-4, StepLR every 20 epochs
  x0.8, 300 epochs; batch 16.
* ``config/test_palm_*.yaml``: 20 DDIM steps; palm-conditioned rotation error 90 deg,
  interpolation rate 0.5, clip 75 deg (computed, unused).
* ``model/vqvae/pn2.py:16-20``: set abstraction (256, 0.2, 32, [64, 64, 128]),
  (128, 0.4, 64, [128, 128, 256]), (25, 0.8, 64, [256, 256, 512]); conv 512 -> 64; decoder
  64 -> 256 -> 512 -> 40 * 3.  Pretraining (``fracture_ae.py:83-89``): AdamW 5e-4, betas
  (0.95, 0.999), weight decay 1e-6, Chamfer to 1000 points.

``TROConfig()`` is the upstream size.  ``cpu_budget()`` shrinks it for a 2-core CPU; every field it
changes is listed, with the reason, in its ``deviations`` tuple.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ggn_bench.api import RESUME_FREE, GGNError, RunConfig


@dataclass(frozen=True)
class TROConfig:
    """Every knob of the VQ-VAE, the denoiser, the diffusion and the optimiser (upstream values)."""

    name: str = "full"

    # --- object cloud and VQ-VAE (train.yaml model.vqvae_cfg, pn2.py) ---
    n_object_points: int = 512  # CMapDataset.py:26
    sa_npoints: tuple[int, ...] = (256, 128, 25)  # the last level gives the object patches
    sa_radii: tuple[float, ...] = (0.2, 0.4, 0.8)
    sa_nsamples: tuple[int, ...] = (32, 64, 64)
    sa_mlps: tuple[tuple[int, ...], ...] = ((64, 64, 128), (128, 128, 256), (256, 256, 512))
    vq_dim: int = 64  # num_dim: conv6 output, the patch feature
    vq_embedding_dim: int = 16  # each feature is vq_dim / vq_embedding_dim = 4 tokens
    vq_codebook: int = 1024  # n_embeddings
    vq_beta: float = 0.25
    decode_points: int = 40  # local_decode_pts
    decoder_hidden: tuple[int, int] = (256, 512)  # pn2.py fc1, fc2
    vqvae_lr: float = 5e-4
    vqvae_betas: tuple[float, float] = (0.95, 0.999)
    vqvae_weight_decay: float = 1e-6
    vqvae_batch_size: int = 16  # UNKNOWN upstream (vqvae.ckpt's script is not published)
    vqvae_target_points: int = 1000  # the Chamfer target (vq_vae.py loss: reshape(-1, 1000, 3))

    # --- link nodes (train.yaml, tro_graph.py:59-65,91-118) ---
    max_link_node: int = 25
    n_bps_points: int = 124
    bps_radius: float = 1.0
    link_cloud_points: int = 512  # the robot cloud whose per-link subsets are links_pc

    # --- diffusion (train.yaml diffusion_config, test configs) ---
    diffusion_steps: int = 1000  # M
    beta_min: float = 1e-4
    beta_max: float = 0.02
    ddim_steps: int = 20  # test_palm_*.yaml (train.yaml's 100 is not used at test)
    ddim_eta: float = 1.0
    noise_lambda: float = 0.2
    n_t_training: int = 10

    # --- denoiser (train.yaml denoiser_config, denoiser.py) ---
    t_embed_dim: int = 200
    robot_embed_in: int = 64  # V_robot_dims[2]: channels of the link embedding the denoiser reads
    width: int = 384  # v_conv_dim = e_conv_dim
    num_layers: int = 6
    c_atten_head: int = 32  # channels per attention group
    out_hidden: tuple[int, int] = (256, 128)

    # --- palm-conditioned sampling (test_palm_conditioned.yaml) ---
    palm_rotation_error_deg: float = 90.0
    palm_mu: float = 1.596  # get_start_timestamp(mu=1.596)
    interpolation_rate: float = 0.5

    # --- optimisation (train.yaml train, train.py:55-106) ---
    lr: float = 1e-4
    lr_step_epochs: int = 20
    lr_gamma: float = 0.8
    epochs: int = 300
    batch_size: int = 16
    trans_weight: float = 1.0
    rot_weight: float = 1.0
    seed: int = 0

    deviations: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.width % self.c_atten_head:
            raise ValueError(f"width {self.width} is not a multiple of c_atten_head {self.c_atten_head}")
        if self.vq_dim % self.vq_embedding_dim:
            raise ValueError(f"vq_dim {self.vq_dim} is not a multiple of vq_embedding_dim {self.vq_embedding_dim}")
        if not (len(self.sa_npoints) == len(self.sa_radii) == len(self.sa_nsamples) == len(self.sa_mlps)):
            raise ValueError("sa_npoints, sa_radii, sa_nsamples and sa_mlps need one entry per level")
        if self.sa_npoints[0] > self.n_object_points:
            raise ValueError(f"sa_npoints[0] {self.sa_npoints[0]} exceeds n_object_points {self.n_object_points}")
        if self.robot_embed_in > self.link_embed_dim:
            raise ValueError(f"robot_embed_in {self.robot_embed_in} exceeds the link embedding {self.link_embed_dim}")
        if self.diffusion_steps % self.ddim_steps:
            raise ValueError("diffusion_steps must be a multiple of ddim_steps")

    @property
    def object_patch(self) -> int:
        return self.sa_npoints[-1]

    @property
    def link_embed_dim(self) -> int:
        """BPS distances + link centroid (3) + radius (1) (tro_graph.py:59)."""
        return self.n_bps_points + 4

    @property
    def vq_tokens(self) -> int:
        return self.vq_dim // self.vq_embedding_dim

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples become lists)."""
        def plain(v: Any) -> Any:
            return [plain(x) for x in v] if isinstance(v, tuple) else v
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TROConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error, not silently dropped."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown TROConfig field(s): {unknown}")

        def tup(v: Any) -> Any:
            return tuple(tup(x) for x in v) if isinstance(v, list) else v
        return cls(**{k: tup(v) for k, v in d.items()})

    def replace(self, **changes: Any) -> TROConfig:
        return dataclasses.replace(self, **changes)


def full() -> TROConfig:
    """The upstream size (width 384, 6 layers, N_t 10, batch 16)."""
    return TROConfig()


def cpu_budget() -> TROConfig:
    """A reduced size whose training step stays well under a second on one CPU thread.

    The step cost is the (B * N_t) graphs x 25 x 25 edges x width^2 of the edge MLPs, plus the
    frozen VQ-VAE's set abstraction on every batch; the measured s/step is in docs/baselines.md.
    """
    changes: dict[str, Any] = {
        "width": 64,
        "num_layers": 4,
        "out_hidden": (128, 64),
        "n_t_training": 2,
        "batch_size": 8,
        "sa_mlps": ((32, 32, 64), (64, 64, 128), (128, 128, 256)),
        "sa_nsamples": (16, 32, 32),
        "vqvae_batch_size": 8,
    }
    reasons = (
        "width 384 -> 64 (12 -> 2 attention groups of 32 channels): the edge MLPs dominate and "
        "scale with width^2 (width 128 measured about 1.3 s per step, 96 about 0.8 s, 64 about 0.5 s)",
        "num_layers 6 -> 4 graph layers",
        "out_hidden 256, 128 -> 128, 64: readout MLPs scaled down with the width",
        "n_t_training 10 -> 2 timesteps per sample and batch_size 16 -> 8: 16 graphs per step instead "
        "of 160",
        "VQ-VAE set-abstraction MLPs halved (32-32-64, 64-64-128, 128-128-256) and nsample 32, 64, 64 "
        "-> 16, 32, 32: the frozen encoder runs on every training batch and every generation",
        "vqvae_batch_size 16 -> 8 (the pretraining batch)",
    )
    return TROConfig(name="cpu_budget", deviations=reasons, **changes)


BUDGETS: dict[str, Callable[[], TROConfig]] = {"cpu": cpu_budget, "full": full}


@dataclass(frozen=True)
class TROTrainConfig(RunConfig):
    """One training run (``ggn-bench train tro_grasp``; the network's sizes come from ``budget``)."""

    out: str = "runs/tro_grasp"
    log_every: int = 25
    steps: int = 20000  # diffusion optimiser steps
    vqvae_steps: int = 2000  # VQ-VAE pretraining steps first (upstream weights are not published)
    budget: str = "cpu"  # cpu (cpu_budget()) or full (upstream sizes)
    batch: int | None = None  # samples per step; None: the budget's batch_size (upstream 16)
    val_batches: int = 4
    device: str = "cpu"  # cpu, cuda or auto (cuda when available)
    # not upstream: a code no token picked for this many VQ-VAE steps is moved onto an encoder
    # output (random restart); 0 keeps upstream's plain quantiser
    vq_restart_after: int = 0

    resume_free: ClassVar[frozenset[str]] = RESUME_FREE | {"steps"}

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.steps < 0 or self.vqvae_steps < 0 or (self.batch is not None and self.batch < 1):
            raise GGNError("--steps and --vqvae-steps must be >= 0 and --batch >= 1")
        if self.vq_restart_after < 0:
            raise GGNError("--vq-restart-after must be >= 0 (0: no restarts, as upstream)")
        if self.device not in ("cpu", "cuda", "auto") and not self.device.startswith("cuda:"):
            raise GGNError(f"--device {self.device!r}: choose cpu, cuda, cuda:N or auto")

    def model_config(self, base: TROConfig | None = None) -> TROConfig:
        """The budget's TROConfig (or ``base``) for this run, every departure from upstream listed."""
        return adapt_config(base or BUDGETS[self.budget](), self.batch, self.vqvae_steps, self.seed,
                            self.vq_restart_after)


def adapt_config(base: TROConfig, batch: int | None, vqvae_steps: int, seed: int,
                 vq_restart_after: int = 0) -> TROConfig:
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
    if vq_restart_after:
        devs.append(f"VQ-VAE codes unused for {vq_restart_after} pretraining steps restart at a random encoder "
                    f"output of the batch (Jukebox's random restarts; upstream's quantiser has none)")
    return base.replace(batch_size=b, seed=int(seed), deviations=tuple(devs))
