"""GraspBatch: what a generator returns, and the checks the runner applies to it.

A grasp is the canonical palm frame's pose in the object frame (xyz + wxyz) plus the hand's
actuated joint angles. Generators never see the simulator; the runner converts the palm pose
to the robot-native root pose with the hand spec's palm transform.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ggn_bench.geometry import pose_to_matrix
from ggn_bench.hands.model import HandModel


@dataclass(frozen=True)
class GraspBatch:
    """n grasps of one hand on one object."""

    hand: str
    palm_pose: np.ndarray  # (n, 7) xyz + wxyz: palm frame in the object frame
    q: np.ndarray  # (n, J) radians, the hand's actuated-joint order
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.palm_pose)

    def root_poses(self, hand: HandModel) -> np.ndarray:
        """(n, 4, 4) robot-native root-link poses in the object frame."""
        palm_T = pose_to_matrix(torch.as_tensor(self.palm_pose, dtype=torch.float64))
        return hand.root_pose_from_palm(palm_T).numpy()


def problems(batch: GraspBatch, hand: HandModel, n: int, limit_tol: float = 1e-3) -> list[str | None]:
    """Per grasp: None if usable, else why not. A wrong overall shape fails every grasp."""
    pp, q = np.asarray(batch.palm_pose), np.asarray(batch.q)
    if batch.hand != hand.name:
        return [f"generator returned grasps for hand '{batch.hand}', expected '{hand.name}'"] * n
    if pp.shape != (n, 7) or q.shape != (n, hand.dof):
        return [f"generator returned palm_pose {pp.shape} and q {q.shape}, expected ({n}, 7) and ({n}, {hand.dof})"] * n
    out: list[str | None] = []
    for i in range(n):
        if not (np.isfinite(pp[i]).all() and np.isfinite(q[i]).all()):
            out.append("non-finite grasp (NaN or inf)")
        elif np.linalg.norm(pp[i, 3:]) < 1e-6:
            out.append("zero quaternion")
        elif ((q[i] < hand.lower - limit_tol) | (q[i] > hand.upper + limit_tol)).any():
            j = int(np.argmax((hand.lower - q[i]).clip(0) + (q[i] - hand.upper).clip(0)))
            out.append(f"joint {hand.actuated_joint_names[j]} = {q[i, j]:.3f} "
                       f"outside [{hand.lower[j]:.3f}, {hand.upper[j]:.3f}]")
        else:
            out.append(None)
    return out
