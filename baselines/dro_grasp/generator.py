"""The ``dro_grasp`` method: D(R, O) prediction, multilateration, per-link Kabsch, position IK.

Upstream inference (``validate.py:85-115``, docs/baselines.md 1.5), per sample:

1. a random initial state (:func:`~baselines.dro_grasp.initial.inference_start`: root at the
   object origin with Euler-XYZ random orientation, joints 65-85 % of the way to the lower
   limits); the robot cloud posed there and mean-centred; z ~ N(0, I);
2. D = net(robot cloud, object cloud, z);
3. each robot point multilaterated from its predicted distances to all object points;
4. each link's pose by Kabsch from its link-frame points (``RobotCloud.local_points``) to the
   multilaterated ones;
5. position IK from the same initial state to the link origins (links with >= 3 points), up to
   ``ik_iters`` iterations (:class:`baselines.common.ik.PositionIK`, which documents its own
   deviations from upstream's cvxpylayers SOCP); q within the limits; the fitted root pose
   gives the palm pose.

The object cloud is a fixed FPS (from index 0) of ``n_object_points`` of the object's surface
points (upstream: its fixed 512-point file); the robot cloud is built per hand from the hand
model with the cloud settings the checkpoint records, so any hand the RobotCloud supports (LEAP,
finger-removal variants) runs without retraining.  Draws come from generators seeded by
``seed``; samples run ``batch`` at a time (upstream: 25): the draws, multilateration, Kabsch and
IK are batched, the network runs ``NET_CHUNK`` samples at a time (the same values, bit for bit:
eval-mode BN is per sample; at batch 25 the kernel's per-pair tensors would be ~0.5 GB at the
CPU budget, and one sample at a time was 1.4x faster per grasp on this 2-core CPU).

Options (``--opt key=value``): ``checkpoint`` (default: the shipped CPU-budget checkpoint,
``checkpoints/dro_grasp_cpu.pt``; or a project checkpoint from ``ggn-bench train dro_grasp``, or
an upstream ``network.state_dict()`` file, loaded at the full size), ``ik_iters`` (64),
``batch`` (25), ``threads`` (torch threads during ``generate``, 1; the caller's setting is
restored).
"""

from __future__ import annotations

import time
from typing import Any

import torch

from baselines.common.ik import IKConfig, PositionIK
from baselines.common.kabsch import per_link_kabsch
from baselines.common.multilateration import multilaterate
from baselines.common.robot_cloud import RobotCloud
from baselines.dro_grasp.checkpoint import DEFAULT_CHECKPOINT, load_model
from baselines.dro_grasp.data import object_surface
from baselines.dro_grasp.initial import inference_start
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
NET_CHUNK = 1  # samples per network call
NO_CHECKPOINT = (
    f"dro_grasp: the shipped checkpoint {DEFAULT_CHECKPOINT} is missing (an incomplete install?); "
    "train one with `ggn-bench train dro_grasp --data DIR --out runs/dro_grasp` and pass it with "
    "--opt checkpoint=runs/dro_grasp/best.pt (or model.pt), "
    "or pass an upstream DRO-Grasp network state_dict (.pth) with --opt checkpoint=PATH")


class _HandCache:
    """Per hand: its cloud, the IK solver over the cloud's fittable links, the limits."""

    def __init__(self, hand: HandModel, n_points: int, points_per_link: int, seed: int) -> None:
        self.cloud = RobotCloud.from_hand(hand, n_points, points_per_link, seed=seed)
        self.n_links = len(hand.link_names)
        counts = torch.bincount(self.cloud.link_index, minlength=self.n_links)
        self.targets = torch.nonzero(counts >= 3).squeeze(1)  # links Kabsch can fit
        if len(self.targets) == 0:
            raise GGNError(f"dro_grasp: {hand.name}: no link carries 3 or more cloud points")
        self.ik = PositionIK(hand, self.targets.tolist())
        self.lower = torch.as_tensor(hand.lower)
        self.upper = torch.as_tensor(hand.upper)


class DROGraspGenerator(LearnedGenerator):
    name = "dro_grasp"

    def __init__(self, checkpoint: str | None = None, ik_iters: int = 64, batch: int = 25,
                 threads: int = 1) -> None:
        checkpoint = checkpoint_or_shipped(checkpoint, DEFAULT_CHECKPOINT, NO_CHECKPOINT)
        if int(ik_iters) < 1 or int(batch) < 1:
            raise GGNError(f"dro_grasp: ik_iters and batch must be >= 1, got {ik_iters} and {batch}")
        self.ik_iters, self.batch, self.threads = int(ik_iters), int(batch), int(threads)
        self.model, self.info = load_model(checkpoint)
        self.cfg = self.model.cfg
        self.version = f"{GENERATOR_VERSION}+{self.info.short_hash}"

    # ---- caches (untimed) -----------------------------------------------------------------------------
    def _hand(self, hand: HandModel) -> _HandCache:
        c = self.info.cloud
        return self.cached("hand", hand_key(hand), lambda: _HandCache(hand, self.cfg.n_robot_points,
                                                                      c["points_per_link"], c["seed"]))

    def _object(self, obj: GraspObject) -> torch.Tensor:
        return self.cached("object", object_key(obj), lambda: object_surface(obj, self.cfg.n_object_points)[0])

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        """The hand's robot cloud and IK solver, the object's fixed cloud."""
        self._hand(hand)
        self._object(obj)

    # ---- generation (timed) -----------------------------------------------------------------------------
    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        hc = self._hand(hand)
        obj_pc = self._object(obj)
        gen = torch.Generator().manual_seed(int(seed))
        palms, qs, residual = [], [], []
        timing = {"network_s": 0.0, "fit_s": 0.0, "ik_s": 0.0, "ik_iterations": 0}
        for start in range(0, n, self.batch):
            b = min(self.batch, n - start)
            palm, q, res = self._batch(hand, hc, obj_pc, b, gen, timing)
            palms.append(palm)
            qs.append(q)
            residual.append(res)
        palm_T = torch.cat(palms) if palms else torch.empty(0, 4, 4, dtype=torch.float64)
        q = torch.cat(qs) if qs else torch.empty(0, hand.dof, dtype=torch.float64)
        res = torch.cat(residual) if residual else torch.empty(0, dtype=torch.float64)
        info = {"checkpoint": str(self.info.path), "checkpoint_kind": self.info.kind, "ik_iters": self.ik_iters,
                "batch": self.batch, "ik_residual_mean_m": float(res.mean()) if len(res) else float("nan"),
                **{k: round(v, 6) if isinstance(v, float) else v for k, v in timing.items()}}
        return GraspBatch(hand.name, matrix_to_pose(palm_T.numpy()), q.numpy(), info=info)

    def _batch(self, hand: HandModel, hc: _HandCache, obj_pc: torch.Tensor, b: int, gen: torch.Generator,
               timing: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``b`` grasps: (palm poses (b, 4, 4), q (b, J), IK residuals (b,)), float64."""
        t0 = time.perf_counter()
        q0, root0 = inference_start(hc.lower, hc.upper, b, gen)
        robot = hc.cloud.posed(q0, root0)
        robot = (robot - robot.mean(dim=1, keepdim=True)).float()
        z = torch.randn(b, self.cfg.latent_dim, generator=gen)
        objects = obj_pc.unsqueeze(0).expand(b, -1, -1)
        D = torch.cat([self.model(robot[i:i + NET_CHUNK], objects[i:i + NET_CHUNK], z=z[i:i + NET_CHUNK])["D"]
                       for i in range(0, b, NET_CHUNK)])
        t1 = time.perf_counter()
        points = multilaterate(objects.double(), D.double())  # (b, N, 3), object frame
        poses = per_link_kabsch(hc.cloud.local_points, points, hc.cloud.link_index, hc.n_links)
        targets = poses.transforms[:, hc.targets, :3, 3]
        t2 = time.perf_counter()
        res = hc.ik.solve(targets, q0, root0, IKConfig(max_iters=self.ik_iters))
        q = torch.minimum(torch.maximum(res.q, hc.lower), hc.upper)
        palm = hand.palm_from_root_pose(res.root_T)
        timing["network_s"] += t1 - t0
        timing["fit_s"] += t2 - t1
        timing["ik_s"] += time.perf_counter() - t2
        timing["ik_iterations"] += res.iterations
        return palm, q, res.residual

