"""The ``graspgraphnet`` method: K Euler steps of the learned flow from open-hand starts.

Per (hand, object): n start states (approach direction uniform on the sphere, uniform roll,
open-hand joints, a stand-off beyond the object's extent), all integrated in one batch with
the object encoded once; the final palm frame (6D orthonormalised) is returned in the object
frame and the joints in radians, clipped to the URDF limits. The runner converts the palm
frame to the robot-native root pose with the spec's palm transform.

Options (``--opt key=value``): ``checkpoint`` (default: the shipped one), ``steps`` (K,
default 3), ``static_world_edges``, ``refine`` (contact refinement of the final grasps,
``ggn_bench/contact/refine.py``; timed with the generation; off in the published method),
``threads`` (torch threads during ``generate``, default 1: intra-op parallelism does not pay at
these sizes and oversubscribes a shared CPU badly; the caller's setting is restored afterwards),
``allow_unseen_hands``, ``standoff`` (``[low, high]`` metres beyond the object's extent where
the flow starts; default: the checkpoint's training value); and ``no_cross_attention`` /
``no_world_edges`` / ``direct_regression``, which must match how the checkpoint was trained
(they select a separately trained ablation checkpoint, they cannot switch a module off in a
trained one).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ggn_bench.api import (
    COUNT,
    ContactRefiner,
    GGNError,
    GraspBatch,
    GraspObject,
    HandModel,
    LearnedGenerator,
    Range,
    hand_key,
    matrix_to_pose,
    object_key,
)
from ggn_bench.graspgraphnet.checkpoint import check_hand, load_checkpoint
from ggn_bench.graspgraphnet.encoders import HandContext
from ggn_bench.graspgraphnet.flow import integrate, start_joints, start_palms
from ggn_bench.graspgraphnet.handgraph import HandGraph
from ggn_bench.graspgraphnet.hierarchy import HierarchyCache, object_batch
from ggn_bench.graspgraphnet.model import grasp_from_state, state_from_grasp

GENERATOR_VERSION = "1"
STANDOFF = Range(0, 0.5, high_open=True, unit="metres")
# option -> (ModelConfig field, value of that field when the option is on)
ARCHITECTURE_OPTIONS = {"no_cross_attention": ("cross_attention", False), "no_world_edges": ("world_edges", False),
                        "direct_regression": ("direct_regression", True)}


def checked_standoff(value: Any) -> tuple[float, float]:
    """The start palms' stand-off range (low, high) in metres beyond the object's extent: two
    numbers, low <= high, each in [0, 0.5) (a third value would be silently ignored)."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise GGNError(f"graspgraphnet: standoff must be two numbers [low, high] in metres, got {value!r}")
    low, high = (STANDOFF.check("graspgraphnet: standoff", v) for v in value)
    if low > high:
        raise GGNError(f"graspgraphnet: standoff [low, high] must have low <= high, got {list(value)}")
    return float(low), float(high)


class GraspGraphNetGenerator(LearnedGenerator):
    name = "graspgraphnet"

    def __init__(self, checkpoint: str | None = None, steps: int = 3, static_world_edges: bool = False,
                 refine: bool = False, threads: int = 1, allow_unseen_hands: bool = False,
                 standoff: tuple[float, float] | None = None,
                 no_cross_attention: bool | None = None, no_world_edges: bool | None = None,
                 direct_regression: bool | None = None) -> None:
        # named options only (no **options): the registry answers a misspelt --opt with these names
        self.refine = bool(refine)
        COUNT.check("graspgraphnet: steps", steps)
        COUNT.check("graspgraphnet: threads", threads)
        self.steps, self.static_world_edges = int(steps), bool(static_world_edges)
        self.allow_unseen = bool(allow_unseen_hands)
        self.threads = int(threads)
        self.model, self.info = load_checkpoint(checkpoint)
        cfg = self.model.cfg
        asked = {"no_cross_attention": no_cross_attention, "no_world_edges": no_world_edges,
                 "direct_regression": direct_regression}
        for opt, value in asked.items():
            if value is None:
                continue
            fld, on = ARCHITECTURE_OPTIONS[opt]
            if (getattr(cfg, fld) == on) != bool(value):
                raise GGNError(f"{self.info.path}: --opt {opt}={str(bool(value)).lower()} asks for a model with "
                               f"{fld}={on if value else not on}, but this checkpoint was trained with "
                               f"{fld}={getattr(cfg, fld)}; pass the matching checkpoint with --opt checkpoint=PATH")
        train_standoff = self.info.train_config.get("standoff", (0.02, 0.06))
        self.standoff = checked_standoff(standoff if standoff is not None else train_standoff)
        # start joints as in training (0: the open hand, the paper's recipe and older checkpoints)
        self.start_joint_spread = float(self.info.train_config.get("start_joint_spread", 0.0))
        self.version = f"{GENERATOR_VERSION}+{self.info.short_hash}"
        self._hier = HierarchyCache(cfg.levels, cfg.knn_within, cfg.knn_group)

    # ---- caches (untimed) ------------------------------------------------------------------------------
    def _graph(self, hand: HandModel) -> tuple[HandGraph, HandContext]:
        """The hand's graph tensors and its state-independent embeddings (link shape codes,
        joint-attribute embeddings): constants of the hand, computed once."""
        def make() -> tuple[HandGraph, HandContext]:
            check_hand(self.info, hand, self.allow_unseen)
            hg = HandGraph.from_hand(hand, self.model.cfg.translation_scale)
            with torch.no_grad():
                return hg, self.model.hand_context(hg)
        return self.cached("hand", hand_key(hand), make)

    def check_hand(self, hand: HandModel) -> None:
        check_hand(self.info, hand, self.allow_unseen)

    def _object(self, obj: GraspObject):
        return self.cached("object", object_key(obj), lambda: (
            object_batch([obj], self._hier, self.model.cfg.translation_scale),
            torch.as_tensor(np.asarray(obj.points), dtype=torch.float64)))

    def _refiner(self, hand: HandModel) -> ContactRefiner:
        return self.cached("refiner", hand_key(hand), lambda: ContactRefiner(hand))

    def _sdf(self, obj: GraspObject):
        return self.object_sdf(obj)

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        """Hand constants and the object's FPS/kNN hierarchy (and, to refine, its SDF); the
        object encoding itself is computed (and timed) in ``generate``."""
        self._graph(hand)
        self._object(obj)
        if self.refine:
            self._refiner(hand)
            self._sdf(obj)

    # ---- generation (timed) -------------------------------------------------------------------------------
    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        hg, hctx = self._graph(hand)
        ob, points = self._object(obj)
        scale = self.model.cfg.translation_scale
        gen = torch.Generator().manual_seed(int(seed))
        T0 = start_palms(points, n, gen, self.standoff)
        x0 = state_from_grasp(hg, T0, start_joints(hg, n, gen, self.start_joint_spread), scale).float()
        octx = self.model.encode_objects(ob)
        sample_obj = torch.zeros(n, dtype=torch.long)
        x = integrate(self.model, hg, hctx, octx, sample_obj, x0, self.steps, self.static_world_edges)
        palm_T, q = grasp_from_state(hg, x.double(), scale, clip=True)
        q = torch.minimum(torch.maximum(q, hg.lower.double()), hg.upper.double())
        palm, joints = palm_T.numpy(), q.numpy()
        if self.refine:
            palm, joints = self._refiner(hand).refine(palm, joints, self._sdf(obj))
        return GraspBatch(hand.name, matrix_to_pose(palm), joints,
                          info={"checkpoint": str(self.info.path), "steps": self.steps, "refine": self.refine})
