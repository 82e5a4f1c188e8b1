"""Configuration dataclasses: everything that shapes the network or its training.

``ModelConfig`` is stored in every checkpoint and compared on load; ``TrainConfig`` (the shared
:class:`~ggn_bench.training.config.RunConfig` and this method's settings) is stored
for provenance and to resume a run with the same settings. Their field defaults are the only
copy of the training defaults: the command line and the scripts read theirs from here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ggn_bench.api import RESUME_FREE, RunConfig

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
class TrainConfig(RunConfig):
    """Flow-matching training (defaults: the paper's recipe, sized for a 2-core CPU)."""

    out: str = "runs/graspgraphnet"
    val_objects: int = 0
    steps: int = 20000  # total optimiser steps (the cosine schedule's length)
    objects_per_batch: int = 8
    grasps_per_object: int = 32
    lr: float = 3e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 200
    lambda_q: float = 1.0
    grad_clip: float = 1.0
    cone_deg: float = 30.0  # x0 approach direction within this cone around the target's
    standoff: tuple[float, float] = (0.02, 0.06)  # x0 palm stand-off beyond the object's extent, m
    rotation_cost: float = 0.5  # x1 = argmin translation (dm) + rotation_cost * angle (rad)
    bf16: bool = False  # autocast the network (FK and geometry stay fp32)
    device: str = "auto"  # auto: CUDA when available
    # Not in the paper (0 = its recipe): this share of each batch starts where the model's own
    # ``rollout_steps``-step Euler path is at one of the sampler's grid times, and learns the
    # velocity that reaches x1 from there (the states the sampler visits, not the straight line).
    rollout_fraction: float = 0.0
    rollout_steps: int = 3
    # Not in the paper (0 = its recipe), the rung-A levers (docs/graspgraphnet.md): start joints
    # drawn within this share of each joint's half-range around the open hand (at inference too),
    # the pairing's weight on the RMS normalised joint difference, and the share of each batch
    # trained at t = 0.
    start_joint_spread: float = 0.0
    joint_cost: float = 0.0
    t0_fraction: float = 0.0
    # Not in the paper: rollout states (``rollout_fraction``) are paired again with their nearest
    # annotated grasp rather than keeping x0's
    rollout_repair: bool = False
    # Not in the paper: pair a rollout state with the grasp nearest to the end point the model's
    # own velocity predicts from it, rather than nearest to the state (a form of rollout_repair)
    repair_at_endpoint: bool = False
    # Not in the paper (empty = each hand in turn): the hands of successive steps, repeated; a
    # hand named twice gets twice the steps (the batches of one step are all one hand's)
    hand_cycle: tuple[str, ...] = ()
    model: ModelConfig = field(default_factory=ModelConfig)

    # the model is compared on its own; bf16 is, like the device, a choice of what the hardware
    # runs fast (a CPU without bf16 units emulates it, measured 6x slower than fp32 on an AVX2
    # EPYC), so a stretch may change it: the run then differs from an uninterrupted one in the
    # last bits, as it does across devices
    resume_free: ClassVar[frozenset[str]] = RESUME_FREE | {"model", "bf16"}

    @classmethod
    def from_cli(cls, *, no_cross_attention: bool = False, no_world_edges: bool = False,
                 direct_regression: bool = False, **settings: Any) -> TrainConfig:
        """The config of command-line values (a comma list of hands, paths, ablation switches).

        What is left out (``None``, a switch not given) keeps its field default; every other
        setting passes through by its field name, so there is no second list of them to keep
        in step with the fields.
        """
        d = cls().model
        model = dataclasses.replace(d, cross_attention=d.cross_attention and not no_cross_attention,
                                    world_edges=d.world_edges and not no_world_edges,
                                    direct_regression=d.direct_regression or direct_regression)
        return super().from_cli(model=model, **settings)

    def to_dict(self) -> dict[str, Any]:
        return super().to_dict() | {"model": self.model.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = dict(d)
        model = ModelConfig.from_dict(d.pop("model", {}))
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}, model=model)
