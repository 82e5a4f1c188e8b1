"""Per-grasp metrics of one hand on one object: the values a trial row stores.

Computed from the grasp as generated (palm pose and joint values, before the squeeze), on the
simulator's collision geometry, with the protocol's friction. The runner calls this in its
simulation workers; ``ggn-bench metrics`` calls it for runs made before (backfill.py).
"""

from __future__ import annotations

import numpy as np
import torch

from ggn_bench.geometry import pose_to_matrix
from ggn_bench.hands.model import HandModel
from ggn_bench.metrics.closure import closure_metrics
from ggn_bench.metrics.columns import GraspMetrics
from ggn_bench.metrics.contacts import (
    CONTACT_MARGIN_M,
    SurfaceReading,
    contact_count,
    contact_distance,
    contact_sets,
)
from ggn_bench.metrics.self_penetration import self_penetration
from ggn_bench.metrics.surface import HandSurface, ObjectField
from ggn_bench.metrics.wrench import WrenchFrame

BATCH = 32  # grasps per FK/SDF batch: memory stays near 10 MB whatever n is


def root_poses_from_palm(hand: HandModel, palm_pose: np.ndarray) -> np.ndarray:
    """(n, 4, 4) root-link poses of palm poses (n, 7) xyz + wxyz, as the runner converts them."""
    palm_T = pose_to_matrix(torch.as_tensor(np.asarray(palm_pose, dtype=np.float64).reshape(-1, 7)))
    return hand.root_pose_from_palm(palm_T).numpy()


class GraspMetricsEvaluator:
    """The metrics of grasps of one hand on one object under one friction coefficient."""

    def __init__(self, hand: HandModel, obj, friction: float, *, surface: HandSurface | None = None,
                 field: ObjectField | None = None) -> None:
        """``obj``: an ObjectAsset (its SDF is loaded, or computed and cached); ``surface`` and
        ``field`` replace what is built from the hand and the object."""
        self.hand = hand
        self.surface = surface if surface is not None else HandSurface.of(hand)
        self.field = field if field is not None else ObjectField.of(obj)
        self.frame = WrenchFrame(friction=friction, origin=self.field.centre, length=self.field.radius)

    def evaluate(self, q: np.ndarray, root_T: np.ndarray) -> list[GraspMetrics]:
        """Metrics of grasps ``q`` (n, J) with root-link poses ``root_T`` (n, 4, 4), object frame."""
        q = np.asarray(q, dtype=np.float64).reshape(-1, self.hand.dof)
        root_T = np.asarray(root_T, dtype=np.float64).reshape(-1, 4, 4)
        out: list[GraspMetrics] = []
        for start in range(0, len(q), BATCH):
            out += self._batch(q[start:start + BATCH], root_T[start:start + BATCH])
        return out

    def _batch(self, q: np.ndarray, root_T: np.ndarray) -> list[GraspMetrics]:
        s = self.surface
        with torch.no_grad():
            frames = self.hand.forward_kinematics(torch.as_tensor(q), torch.as_tensor(root_T)).numpy()
        frames = frames[:, s.link_index]  # (B, K, 4, 4)
        points = s.points[None] @ frames[..., :3, :3].transpose(0, 1, 3, 2) + frames[:, :, None, :3, 3]
        distance, normal = self.field.query(points, within=2 * CONTACT_MARGIN_M)  # farther matters to no metric
        reading = SurfaceReading(points, distance, normal)
        counts = contact_count(reading)
        dist_mm = contact_distance(reading, s.finger, s.num_fingers) * 1000.0
        self_mm = self_penetration(frames, points, s) * 1000.0
        out = []
        for b, contacts in enumerate(contact_sets(reading)):
            fc = closure_metrics(contacts, self.frame)
            out.append(GraspMetrics(q1=fc.q1, dfc=fc.dfc, qp_residual=fc.qp_residual, contact_count=int(counts[b]),
                                    contact_distance_mm=float(dist_mm[b]), self_penetration_mm=float(self_mm[b])))
        return out
