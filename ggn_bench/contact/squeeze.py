"""The squeeze controller of the published protocol, as pure kinematics.

For every finger joint except the spec's abduction joints: normal = joint axis x link
direction (world frame); if it points towards the object origin (dot >= 0) closing moves the
joint to its upper limit, else to its lower. The trial starts at ``outer`` (moved 25 % of the
way to the opening limit) and drives to ``inner`` (15 % of the way to the closing limit).
"""

from __future__ import annotations

import numpy as np
import torch

from ggn_bench.hands.model import HandModel


def squeeze_targets(
    hand: HandModel, q: np.ndarray, root_T: np.ndarray, outer_fraction: float, inner_fraction: float,
    object_origin: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(outer, inner, closes_up) for grasps ``q`` (n, J) with root poses (n, 4, 4).

    ``closes_up[i, j]`` is True when closing joint j of grasp i means increasing it."""
    q = np.asarray(q, dtype=np.float64)
    frames = hand.forward_kinematics(torch.as_tensor(q), torch.as_tensor(root_T, dtype=torch.float64)).numpy()
    origin = np.zeros(3) if object_origin is None else np.asarray(object_origin, float)
    lo, hi = hand.lower, hand.upper
    closes_up = np.ones_like(q, dtype=bool)
    squeeze = np.ones(hand.dof, dtype=bool)
    for j, name in enumerate(hand.actuated_joint_names):
        if name in hand.spec.abduction_joints:
            squeeze[j] = False
            continue
        child = hand.joint_child_index(name)
        R, p = frames[:, child, :3, :3], frames[:, child, :3, 3]
        axis = R @ hand.joint_axis(name)
        link_dir = R @ hand.spec.link_dir(name)
        normal = np.cross(axis, link_dir)
        to_obj = origin - p
        to_obj /= np.linalg.norm(to_obj, axis=1, keepdims=True).clip(1e-9)
        closes_up[:, j] = (normal * to_obj).sum(1) >= 0
    closing = np.where(closes_up, hi, lo)
    opening = np.where(closes_up, lo, hi)
    outer = np.where(squeeze, q + outer_fraction * (opening - q), q)
    inner = np.where(squeeze, q + inner_fraction * (closing - q), q)
    return outer, inner, closes_up
