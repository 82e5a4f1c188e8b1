"""Configuration dataclasses: everything that shapes the network or its training.

``ModelConfig`` is stored in every checkpoint and compared on load; ``TrainConfig`` is stored
for provenance and to resume a run with the same settings. Their field defaults are the only
copy of the training defaults: the command line and the scripts read theirs from here.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ggn_bench.hands.names import TRAINING_HANDS

# Translations enter the network in decimetres so that palm, rotation and joint components of
# the state and of the velocity are all O(1) (object and hand extents are ~0.1 m).
TRANSLATION_SCALE = 10.0


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of GraspGraphNet (hidden 128: about 1.5 M parameters)."""

    hidden: int = 128
    # object encoder: point counts per level (FPS), feature width per level, kNN sizes
    levels: tuple[int, ...] = (1024, 256, 64, 32)
    level_width: tuple[int, ...] = (64, 128, 128, 128)
    knn_within: tuple[int, ...] = (8, 16, 16, 16)  # kNN graph inside each level
    knn_group: int = 16  # neighbours of the previous level aggregated by each centre
    fine_level: int = 2  # index into ``levels``: 64 points
    coarse_level: int = 3  # 32 points
    # robot encoder
    link_points: int = 64
    kinematic_layers: int = 3
    max_depth: int = 8  # depth embedding table size (deeper nodes share the last entry)
    # fusion
    attention_heads: int = 4
    world_layers: int = 2
    world_k: int = 8
    time_dim: int = 64
    # ablations that change the trained network
    cross_attention: bool = True
    world_edges: bool = True
    direct_regression: bool = False  # predict x1 - x0 from x0 in one pass (trained at t = 0)
    translation_scale: float = TRANSLATION_SCALE

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ValueError(f"unknown model options: {', '.join(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class TrainConfig:
    """Flow-matching training (defaults: the paper's recipe, sized for a 2-core CPU)."""

    data: tuple[str, ...] = ("data/train",)  # GraspDataset folders or results runs
    hands: tuple[str, ...] = TRAINING_HANDS
    out: str = "runs/graspgraphnet"
    steps: int = 20000  # total optimiser steps (the cosine schedule's length)
    objects_per_batch: int = 8
    grasps_per_object: int = 32
    lr: float = 3e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    lambda_q: float = 1.0
    grad_clip: float = 1.0
    seed: int = 0
    cone_deg: float = 30.0  # x0 approach direction within this cone around the target's
    standoff: tuple[float, float] = (0.02, 0.06)  # x0 palm stand-off beyond the object's extent, m
    rotation_cost: float = 0.5  # x1 = argmin translation (dm) + rotation_cost * angle (rad)
    require_success: bool = True  # keep only grasps that passed the protocol
    max_penetration_mm: float = 5.0
    bf16: bool = False  # autocast the network (FK and geometry stay fp32)
    checkpoint_every: int = 250
    log_every: int = 10
    max_minutes: float | None = None  # stop (and save) after this wall time; resume later
    device: str = "auto"  # auto: CUDA when available
    threads: int = 1
    val_objects: int = 0  # objects held out (all their grasps): validation loss and best.pt
    init_from: str | None = None  # warm start: this checkpoint's weights, fresh optimiser and schedule
    # Not in the paper (0 = its recipe): this share of each batch starts where the model's own
    # ``rollout_steps``-step Euler path is at one of the sampler's grid times, and learns the
    # velocity that reaches x1 from there (the states the sampler visits, not the straight line).
    rollout_fraction: float = 0.0
    rollout_steps: int = 3
    model: ModelConfig = field(default_factory=ModelConfig)

    @classmethod
    def from_cli(cls, *, data: Sequence[str] | None = None, hands: str | None = None,
                 out: str | os.PathLike[str] | None = None, init_from: str | os.PathLike[str] | None = None,
                 no_cross_attention: bool = False, no_world_edges: bool = False,
                 direct_regression: bool = False, **settings: Any) -> TrainConfig:
        """The config of command-line values (a comma list of hands, paths, ablation switches).

        What is left out (``None``, a switch not given) keeps its field default; every other
        setting passes through by its field name, so there is no second list of them to keep
        in step with the fields.
        """
        d = cls()
        model = dataclasses.replace(d.model, cross_attention=d.model.cross_attention and not no_cross_attention,
                                    world_edges=d.model.world_edges and not no_world_edges,
                                    direct_regression=d.model.direct_regression or direct_regression)
        return cls(data=tuple(data) if data else d.data,
                   hands=d.hands if hands is None else tuple(h.strip() for h in hands.split(",") if h.strip()),
                   out=d.out if out is None else os.fspath(out),
                   init_from=os.fspath(init_from) if init_from else d.init_from, model=model, **settings)

    def to_dict(self) -> dict[str, Any]:
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}
        d["model"] = self.model.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = dict(d)
        model = ModelConfig.from_dict(d.pop("model", {}))
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}, model=model)
