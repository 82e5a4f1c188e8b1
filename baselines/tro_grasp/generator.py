"""The ``tro_grasp`` method: graph diffusion over link poses, then Levenberg-Marquardt IK.

Upstream inference (``TRO:test.py:60-107``, ``model/tro_graph.py:369-664``; docs/baselines.md
2.4), per batch of samples:

1. a random initial state as DRO-Grasp's test (``utils/hand_model.py:122-132``): root at the
   object origin with Euler XYZ angles x, y ~ U(+-pi), z ~ U(+-pi/2), every joint at
   ``lower p + upper (1 - p)``, p ~ U(0.65, 0.85);
2. object nodes from the fixed object cloud (normalised, VQ-VAE patches); link nodes from the
   hand's BPS features (:func:`~baselines.tro_grasp.data.hand_graph`), padded to 25;
3. DDIM sampling of the link poses (20 steps, the 0.2-scaled noise;
   :func:`~baselines.tro_grasp.diffusion.sample`); with ``mode=palm_conditioned`` the rotations
   start from the initial state's link rotations and the palm (root link) is steered towards
   the initial palm rotation;
4. LM IK (:class:`baselines.common.lm_ik.LMPositionIK`, 64 iterations) from the initial state to
   the predicted link origins; q clamped into the limits (upstream's limits are a soft cost and
   the benchmark requires q within them); the fitted root pose gives the palm pose.

The object cloud is a fixed FPS (from index 0) of ``n_object_points`` of the object's surface
points (upstream: its fixed 512-point file).  Draws come from one generator seeded by ``seed``.

Options (``--opt key=value``): ``checkpoint`` (a project checkpoint from ``ggn-bench train
tro_grasp``, or an upstream training checkpoint with ``model_state``; default: the shipped
CPU-budget checkpoint), ``mode``
(``unconditioned`` or ``palm_conditioned``), ``batch`` (samples per diffusion batch, 100 as
upstream's ``split_batch_size``), ``ik_iters`` (64), ``threads`` (1, restored after each call).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch

from baselines.common.lm_ik import LMConfig, LMPositionIK
from baselines.common.pointcloud import fps
from baselines.tro_grasp.checkpoint import DEFAULT_CHECKPOINT, load_model
from baselines.tro_grasp.data import HandGraph, hand_graph, pad_nodes
from baselines.tro_grasp.diffusion import GraphBatch, sample
from baselines.tro_grasp.se3 import matrix_to_vec
from ggn_bench.api import (
    GGNError,
    GraspBatch,
    GraspObject,
    HandModel,
    LearnedGenerator,
    checkpoint_or_shipped,
    hand_key,
    matrix_to_pose,
    object_key,
)

GENERATOR_VERSION = "1"
MODES = ("unconditioned", "palm_conditioned")
NO_CHECKPOINT = (
    f"tro_grasp: the shipped checkpoint {DEFAULT_CHECKPOINT} is missing (an incomplete install?); train one "
    "with `ggn-bench train tro_grasp --data DIR --out runs/tro_grasp` and pass it with "
    "--opt checkpoint=runs/tro_grasp/best.pt (or model.pt), or pass an upstream TRO-Grasp training "
    "checkpoint (a dict with model_state) with --opt checkpoint=PATH")


def initial_state(lower: torch.Tensor, upper: torch.Tensor, n: int, gen: torch.Generator
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """(q (n, J), root_T (n, 4, 4)): the test-time ``get_initial_q()`` (R = Rx Ry Rz)."""
    dt = lower.dtype
    ang = (torch.rand(n, 3, generator=gen, dtype=dt) * 2 - 1) * math.pi
    ang[:, 2] /= 2
    c, s = torch.cos(ang), torch.sin(ang)
    one, zero = torch.ones(n, dtype=dt), torch.zeros(n, dtype=dt)
    rx = torch.stack([one, zero, zero, zero, c[:, 0], -s[:, 0], zero, s[:, 0], c[:, 0]], -1).reshape(n, 3, 3)
    ry = torch.stack([c[:, 1], zero, s[:, 1], zero, one, zero, -s[:, 1], zero, c[:, 1]], -1).reshape(n, 3, 3)
    rz = torch.stack([c[:, 2], -s[:, 2], zero, s[:, 2], c[:, 2], zero, zero, zero, one], -1).reshape(n, 3, 3)
    root = torch.eye(4, dtype=dt).repeat(n, 1, 1)
    root[:, :3, :3] = rx @ ry @ rz
    p = 0.65 + 0.2 * torch.rand(n, 1, generator=gen, dtype=dt)
    return lower * p + upper * (1 - p), root


class _HandCache:
    def __init__(self, hand: HandModel, graph: HandGraph) -> None:
        self.graph = graph
        self.ik = LMPositionIK(hand, graph.links.tolist())
        self.lower = torch.as_tensor(hand.lower)
        self.upper = torch.as_tensor(hand.upper)
        self.palm = graph.palm_index()


class TROGraspGenerator(LearnedGenerator):
    name = "tro_grasp"

    def __init__(self, checkpoint: str | None = None, mode: str = "unconditioned", batch: int = 100,
                 ik_iters: int = 64, threads: int = 1) -> None:
        checkpoint = checkpoint_or_shipped(checkpoint, DEFAULT_CHECKPOINT, NO_CHECKPOINT)
        if mode not in MODES:
            raise GGNError(f"tro_grasp: mode {mode!r}: choose one of {', '.join(MODES)}")
        if int(batch) < 1 or int(ik_iters) < 1:
            raise GGNError(f"tro_grasp: batch and ik_iters must be >= 1, got {batch} and {ik_iters}")
        self.mode, self.batch, self.ik_iters, self.threads = mode, int(batch), int(ik_iters), int(threads)
        self.model, self.info = load_model(checkpoint)
        self.cfg = self.model.cfg
        self.version = f"{GENERATOR_VERSION}+{self.info.short_hash}"

    def _hand(self, hand: HandModel) -> _HandCache:
        def make() -> _HandCache:
            c = self.info.cloud
            return _HandCache(hand, hand_graph(hand, self.cfg, seed=c["seed"], points_per_link=c["points_per_link"]))
        return self.cached("hand", hand_key(hand), make)

    def _object(self, obj: GraspObject) -> torch.Tensor:
        def make() -> torch.Tensor:
            pts = torch.as_tensor(np.asarray(obj.points), dtype=torch.float64)
            return pts[fps(pts, min(self.cfg.n_object_points, len(pts)), start=0)].float()
        return self.cached("object", object_key(obj), make)

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        """The hand's link features and IK solver, the object's fixed cloud."""
        self._hand(hand)
        self._object(obj)

    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        hc, pc = self._hand(hand), self._object(obj)
        gen = torch.Generator().manual_seed(int(seed))
        palms, qs, res = [], [], []
        timing = {"diffusion_s": 0.0, "ik_s": 0.0}
        for start in range(0, n, self.batch):
            palm, q, r = self._batch(hand, hc, pc, min(self.batch, n - start), gen, timing)
            palms.append(palm)
            qs.append(q)
            res.append(r)
        palm_T = torch.cat(palms) if palms else torch.empty(0, 4, 4, dtype=torch.float64)
        q = torch.cat(qs) if qs else torch.empty(0, hand.dof, dtype=torch.float64)
        r = torch.cat(res) if res else torch.empty(0, dtype=torch.float64)
        info = {"checkpoint": str(self.info.path), "checkpoint_kind": self.info.kind, "mode": self.mode,
                "batch": self.batch, "ik_iters": self.ik_iters, "link_nodes": hc.graph.n_links,
                "ik_residual_mean_m": float(r.mean()) if len(r) else float("nan"),
                **{k: round(v, 6) for k, v in timing.items()}}
        return GraspBatch(hand.name, matrix_to_pose(palm_T.numpy()), q.numpy(), info=info)

    def _batch(self, hand: HandModel, hc: _HandCache, pc: torch.Tensor, b: int, gen: torch.Generator,
               timing: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``b`` grasps: palm poses (b, 4, 4), q (b, J), IK residuals (b,), float64."""
        t0 = time.perf_counter()
        q0, root0 = initial_state(hc.lower, hc.upper, b, gen)
        feats, mask = pad_nodes(hc.graph, b, self.cfg.max_link_node)
        batch = GraphBatch(object_pc=pc.unsqueeze(0).expand(b, -1, -1), link_feats=feats, mask=mask)
        K = hc.graph.n_links
        if self.mode == "palm_conditioned":
            init = torch.zeros(b, self.cfg.max_link_node, 3)
            init[:, :K] = matrix_to_vec(hc.graph.link_poses(q0, root0))[..., 3:].float()
            poses = sample(self.model, batch, gen, init_rot=init, palm_index=hc.palm)
        else:
            poses = sample(self.model, batch, gen)
        t1 = time.perf_counter()
        targets = poses[:, :K, :3].double()
        out = hc.ik.solve(targets, q0, root0, LMConfig(iterations=self.ik_iters))
        q = torch.minimum(torch.maximum(out.q, hc.lower), hc.upper)
        timing["diffusion_s"] += t1 - t0
        timing["ik_s"] += time.perf_counter() - t1
        return hand.palm_from_root_pose(out.root_T), q, out.residual
