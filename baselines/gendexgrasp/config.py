"""Hyper-parameters of the GenDexGrasp re-implementation (upstream values; deviations recorded).

Upstream sources (tengyu-liu/GenDexGrasp @29fe7ef, read via shared/docs/baselines.md section 3):

* ``utils_model/PointNetCVAE.py:9-114,135-136``: encoder 4 -> 64 -> 128 -> 512, decoder pointwise
  3 -> 64 -> 64, global 64 -> 128 -> 512, per point 704 -> 512 -> 64 -> 64 -> 1, latent 128.
* ``train_cvae.py:246-256`` and ``README.md:124``: batch 128, 36 epochs, Adam 1e-4 betas (0.9, 0.999),
  lw_recon 1000, lw_kld 0.05 multiplied by ann_temp 1.5 every 2 epochs, seed 42; the attention
  criterion (``train_cvae_criterion.py:46-93``) with alpha 3; the best epoch by held-out recon.
* ``utils_data/CMapDataset.py:19-21,61-69``: 2048 object points, N(0, 0.001^2) jitter.
* ``inf_cvae.py:35-42``: "sharp_lift" (0.5 gap, 0.4 threshold).
* ``run_grasp_gen.py:21-29`` / ``utils_model/CMapAdam.py``: 32 particles, lr 5e-3, 100 iterations,
  init_rand_scale 0.5, energy align_dist with gamma 2 (``:183``), 100 x penetration.
* ``utils_model/HandModel.py:100-121``: 128 surface samples per link mesh (64 for the Shadow
  hand), 1024 volume samples for the Barrett palm.

``GenDexConfig()`` is upstream; every value that is not (or is UNKNOWN upstream) is listed, with
its reason, in ``deviations``, which every checkpoint stores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ggn_bench.api import RESUME_FREE, GGNError, RunConfig

# Choices the project had to make where upstream is silent or cannot apply; always recorded.
BASE_DEVIATIONS: tuple[str, ...] = (
    "training contact maps use gamma 2 (the gamma of GenDexGrasp's own energy, CMapAdam.py:183): "
    "upstream's dataset builder is not released (UNKNOWN gamma; DRO-Grasp's recomputation uses 1)",
    "training contact maps are computed from the project's training grasps with the hand points of the "
    "particle search (a fixed seed), on a fixed 2048-point surface sample of each object mesh (seed 0); "
    "upstream's CMapDataset is built from its own (Isaac-filtered) grasps",
    "hand points are sampled on the project's collision meshes (visual where a link has none), not "
    "upstream's visual meshes; the hand descriptions are the project's (hands/*/spec.yaml)",
    "palm normal of the particle initialisation = +z of the spec's palm frame in the root-link frame "
    "(the same axes as upstream's table for barrett +z, shadowhand -y, allegro +x; LEAP and the "
    "finger-removal hands, UNKNOWN upstream, get theirs from the spec); distance factor 1.2 for the "
    "Allegro family (upstream allegro), 1.0 otherwise (upstream barrett / shadowhand; LEAP: a choice)",
    "held-out objects via ggn_bench.data.training_set.split_objects (upstream: a fixed JSON split)",
    "all draws come from seeded torch.Generator / numpy Generators (upstream: the global RNGs, seed 42)",
    "the returned joints are clamped into the limits (the benchmark refuses others; upstream's Isaac Gym "
    "test clamps a target at the joint limits); the search itself is unclamped unless clamp_joints",
    "the Barrett palm's volume samples are drawn in its (watertight) collision hull with trimesh's "
    "volume_mesh, seeded; surface samples use trimesh.sample.sample_surface, seeded",
)


@dataclass(frozen=True)
class GenDexConfig:
    """Every knob of the CVAE, its training, the contact map and the particle search."""

    name: str = "upstream"

    # --- CMap-CVAE (PointNetCVAE.py) ---
    latent_dim: int = 128
    encoder_dims: tuple[int, ...] = (4, 64, 128, 512)
    pointwise_dims: tuple[int, ...] = (3, 64, 64)
    global_dims: tuple[int, ...] = (64, 128, 512)
    decoder_dims: tuple[int, ...] = (64 + 512 + 128, 512, 64, 64, 1)

    # --- contact map (docs 3.1) ---
    n_object_points: int = 2048  # inference: fresh surface samples per contact map
    train_points: int = 2048  # training: the fixed cloud per object (CMapDataset.py:19)
    cmap_gamma: float = 2.0  # training maps (UNKNOWN upstream; see BASE_DEVIATIONS)
    cmap_sigmoid_scale: float = 10.0  # c = 1 - 2 (sigmoid(10 sqrt(d)) - 0.5)

    # --- training (train_cvae.py, train_cvae_criterion.py, CMapDataset.py) ---
    batch_size: int = 128
    epochs: int = 36
    lr: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    lw_recon: float = 1000.0
    lw_kld: float = 0.05
    ann_temp: float = 1.5
    ann_per_epochs: int = 2
    attn_alpha: float = 3.0
    jitter_std: float = 0.001
    seed: int = 42

    # --- inference (inf_cvae.py, run_grasp_gen.py, CMapAdam.py) ---
    sharp_gap: float = 0.5
    sharp_threshold: float = 0.4
    particles: int = 32
    iterations: int = 100
    search_lr: float = 5e-3
    init_rand_scale: float = 0.5
    energy_gamma: float = 2.0
    penetration_weight: float = 100.0
    points_per_link: int = 128
    points_per_link_shadow: int = 64
    barrett_palm_volume_samples: int = 1024

    deviations: tuple[str, ...] = field(default=BASE_DEVIATIONS)

    def __post_init__(self) -> None:
        if self.encoder_dims[0] != 4 or self.pointwise_dims[0] != 3 or self.decoder_dims[-1] != 1:
            raise ValueError("the CVAE reads xyz + c (4) in the encoder, xyz (3) in the decoder and outputs 1")
        if self.global_dims[0] != self.pointwise_dims[-1]:
            raise ValueError("global_dims must start at the pointwise feature width")
        if self.decoder_dims[0] != self.pointwise_dims[-1] + self.global_dims[-1] + self.latent_dim:
            raise ValueError("decoder_dims[0] must be pointwise + global + latent widths")
        if (min(self.batch_size, self.epochs, self.particles, self.n_object_points, self.train_points) < 1
                or self.iterations < 0):
            raise ValueError("batch_size, epochs, particles and the point counts must be >= 1, iterations >= 0")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples become lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GenDexConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error, not silently dropped."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown GenDexConfig field(s): {unknown}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

    def replace(self, **changes: Any) -> GenDexConfig:
        return dataclasses.replace(self, **changes)


def upstream() -> GenDexConfig:
    """Upstream's sizes and recipe (plus the recorded project choices)."""
    return GenDexConfig()


def cpu_budget() -> GenDexConfig:
    """Upstream's network, loss, batch and KL schedule, on 512 training points for 12 epochs.

    Measured on the 2-core development machine (one thread, load 4-6 from other jobs): an upstream
    step (batch 128, 2048 points) took 30-53 s (4 steps), so one epoch over the ~26k training maps
    (~205 steps) is about 2 hours and 36 epochs about 3 days.  At 512 points a step took 7-13 s
    (median of 6: 8.8 s): 12 epochs are about 6 hours.  The network is point-wise with a max-pool,
    so it runs on the 2048 fresh inference points unchanged."""
    reasons = ("train_points 2048 -> 512: the training cloud of each object is a fixed 512-point surface "
               "sample (CPU budget: a step is ~4x cheaper); inference still samples 2048 points",
               "epochs 36 -> 12 (CPU budget, about 6 hours on one core); the KL schedule (x1.5 every 2 "
               "epochs) is unchanged, so the KL weight ends at 0.05 * 1.5^5 = 0.38 instead of 0.05 * 1.5^17 = 49")
    return GenDexConfig(name="cpu_budget", train_points=512, epochs=12, deviations=BASE_DEVIATIONS + reasons)


BUDGETS: dict[str, Callable[[], GenDexConfig]] = {"cpu": cpu_budget, "full": upstream}


PENETRATION_MODES = ("points", "sdf")

# every search field away from upstream is recorded with one of these (``SearchConfig.deviations``);
# the measured effect of each on success is in docs/baselines.md (GenDexGrasp, "Search on a CPU")
SEARCH_DEVIATIONS: dict[str, str] = {
    "particles": "particles {up} -> {value}",
    "iterations": "Adam iterations {up} -> {value} (chosen from the measured success-against-iterations curve)",
    "lr": "search learning rate {up} -> {value}",
    "init_rand_scale": "init_rand_scale {up} -> {value}",
    "energy_gamma": "energy gamma {up} -> {value}",
    "penetration_weight": "penetration weight {up} -> {value}",
    "sigmoid_scale": "contact sigmoid scale {up} -> {value}",
    "object_points": "the search's contact energy on the first {value} of the {up} object samples that the "
                     "CVAE map is computed on (i.i.d. surface samples: a {value}-point quadrature of the same map)",
    "points_per_link": "{value} surface samples per hand link (upstream {up})",
    "points_per_link_shadow": "{value} surface samples per Shadow hand link (upstream {up})",
    "barrett_palm_volume_samples": "{value} volume samples for the Barrett palm (upstream {up})",
    "penetration": "penetration energy = mean depth of the hand points inside the object's signed distance "
                   "field (ggn_bench/contact/sdf.py: the simulator's convex parts, trilinear on a 64^3 grid) "
                   "instead of the distance to the nearest object sample when the hand point lies behind its normal",
    "contact_refresh": "each object point's aligned-nearest hand point is searched every {value} iterations; in "
                       "between the last one is kept and its aligned distance and gradient recomputed at the new pose",
}


@dataclass(frozen=True)
class SearchConfig:
    """The particle search (inference only, never part of a CVAE checkpoint). ``SearchConfig()`` is
    upstream's search (``run_grasp_gen.py:21-29``, ``CMapAdam.py``, ``HandModel.py:100-121``);
    :meth:`deviations` lists every field away from it.  ``batch`` (grasps whose particles are
    searched together) changes speed only: a batched search gives each grasp the result it gets
    alone (tested), so it is no deviation."""

    name: str = "exact"
    particles: int = 32
    iterations: int = 100
    lr: float = 5e-3
    init_rand_scale: float = 0.5
    energy_gamma: float = 2.0
    penetration_weight: float = 100.0
    sigmoid_scale: float = 10.0
    object_points: int = 2048  # of the n_object_points samples (and map values) of a grasp
    points_per_link: int = 128
    points_per_link_shadow: int = 64
    barrett_palm_volume_samples: int = 1024
    penetration: str = "points"  # "points" (upstream: nearest object sample) or "sdf"
    contact_refresh: int = 1  # aligned argmin every k iterations (1: every iteration, upstream)
    batch: int = 10

    def __post_init__(self) -> None:
        if self.penetration not in PENETRATION_MODES:
            raise ValueError(f"penetration must be one of {PENETRATION_MODES}, got {self.penetration!r}")
        if min(self.particles, self.object_points, self.points_per_link, self.points_per_link_shadow,
               self.contact_refresh, self.batch) < 1 or self.iterations < 0:
            raise ValueError("particles, object_points, points per link, contact_refresh and batch must be >= 1, "
                             "iterations >= 0")

    def deviations(self) -> tuple[str, ...]:
        """One line per field away from upstream's search."""
        up = SearchConfig()
        return tuple(text.format(up=getattr(up, f), value=getattr(self, f)) for f, text in SEARCH_DEVIATIONS.items()
                     if getattr(self, f) != getattr(up, f))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> SearchConfig:
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_model(cls, cfg: GenDexConfig, **changes: Any) -> SearchConfig:
        """The search fields a :class:`GenDexConfig` carries (upstream's in every budget)."""
        return cls(particles=cfg.particles, iterations=cfg.iterations, lr=cfg.search_lr,
                   init_rand_scale=cfg.init_rand_scale, energy_gamma=cfg.energy_gamma,
                   penetration_weight=cfg.penetration_weight, sigmoid_scale=cfg.cmap_sigmoid_scale,
                   object_points=cfg.n_object_points, points_per_link=cfg.points_per_link,
                   points_per_link_shadow=cfg.points_per_link_shadow,
                   barrett_palm_volume_samples=cfg.barrett_palm_volume_samples).replace(**changes)


def as_search_config(cfg: SearchConfig | GenDexConfig) -> SearchConfig:
    return cfg if isinstance(cfg, SearchConfig) else SearchConfig.from_model(cfg)


def exact_search() -> SearchConfig:
    """Upstream's search: 32 particles, 100 iterations, exact point distances."""
    return SearchConfig()


def fast_search() -> SearchConfig:
    """The CPU search (``gendexgrasp``'s default): upstream's 32 particles and 100 iterations, the
    contact energy on 512 of the map's 2048 points with the aligned argmin searched every 16th
    iteration, the SDF penetration energy.  About 2 CPU s per grasp on allegro_wo_f2 against 40 s;
    docs/baselines.md ("Search on a CPU") has the measured cost, energy and success of each change
    against :func:`exact_search` (fewer iterations or particles cost the most success: not used)."""
    return SearchConfig(name="fast", penetration="sdf", object_points=512, contact_refresh=16)


SEARCHES: dict[str, Callable[[], SearchConfig]] = {"fast": fast_search, "exact": exact_search}


@dataclass(frozen=True)
class GenDexTrainConfig(RunConfig):
    """One training run (``ggn-bench train gendexgrasp``; network and recipe from ``budget``)."""

    out: str = "runs/gendexgrasp"
    seed: int = 42  # upstream's seed (train_cvae.py:48)
    checkpoint_every: int = 50  # steps between resumable saves
    budget: str = "cpu"  # cpu (cpu_budget(): fewer epochs) or full (upstream's 36 epochs)
    epochs: int | None = None  # None: the budget's
    batch: int | None = None  # None: the budget's (upstream 128)
    cache_dir: str | None = None  # contact-map cache; None: OUT/cmap_cache
    max_grasps_per_pair: int | None = None  # smoke tests: the first K grasps of every pair

    resume_free: ClassVar[frozenset[str]] = RESUME_FREE | {"cache_dir"}
    budget_aliases: ClassVar[dict[str, str]] = {"upstream": "full"}  # its name before the budgets were one

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.epochs is not None and self.epochs < 1) or (self.batch is not None and self.batch < 1):
            raise GGNError("--epochs and --batch must be >= 1")
        if self.max_grasps_per_pair is not None and self.max_grasps_per_pair < 1:
            raise GGNError("--max-grasps-per-pair must be >= 1")

    @property
    def cache_path(self) -> Path:
        return Path(self.cache_dir) if self.cache_dir else Path(self.out) / "cmap_cache"

    def model_config(self, base: GenDexConfig | None = None) -> GenDexConfig:
        """The budget's GenDexConfig (or ``base``) for this run, every change from upstream recorded."""
        return adapt_config(base or BUDGETS[self.budget](), self)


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
