"""Initial grasp states for synthesis, after DexGraspNet's initialisation.

Palms are spread over the object's convex hull (farthest-point samples of its surface), each
``distance`` back from its hull point along the approach direction, facing the hull (the palm
normal is the inward hull normal tilted by up to ``max_tilt`` in a random direction) with a
uniform roll about it. Joints start near the open hand, bent a random fraction of the way
towards closing (the squeeze controller's closing direction for an object in front of the
palm), plus a little noise; abduction joints only get the noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.geometry import farthest_point_indices
from ggn_bench.hands.model import HandModel

FRONT_OF_PALM = 0.06  # m: where the squeeze rule's object centre is taken to be


@dataclass(frozen=True)
class InitParams:
    distance: tuple[float, float] = (0.02, 0.05)  # m, palm back from the hull point
    max_tilt: float = np.pi / 6  # rad, of the palm normal from the inward hull normal
    bend: tuple[float, float] = (0.05, 0.3)  # fraction of the way from open to closing
    joint_noise: float = 0.03  # fraction of each joint's range (standard deviation)


def closing_limits(hand: HandModel) -> np.ndarray:
    """(J,) the limit each joint closes towards, as the squeeze controller would decide it."""
    q = hand.open_q[None]
    root = hand.root_pose_from_palm(torch.eye(4, dtype=torch.float64)[None]).numpy()
    _, _, closes_up = squeeze_targets(hand, q, root, 0.0, 0.0, np.array([0.0, 0.0, FRONT_OF_PALM]))
    return np.where(closes_up[0], hand.upper, hand.lower)


def _frames(z: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) with third column ``z`` and a ``roll`` about it."""
    helper = np.where(np.abs(z[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=-1)
    return R @ Rotation.from_rotvec(np.outer(roll, [0.0, 0.0, 1.0])).as_matrix()


def initial_states(hand: HandModel, hull: trimesh.Trimesh, n: int, rng: np.random.Generator,
                   params: InitParams = InitParams()) -> np.ndarray:
    """(n, 9 + J) states [palm translation, palm 6D rotation, q] around ``hull``."""
    dense, faces = trimesh.sample.sample_surface(hull, 20 * n, seed=int(rng.integers(2**31)))
    dense = np.asarray(dense)
    idx = farthest_point_indices(dense, n, start=int(rng.integers(len(dense))))
    p, normal = dense[idx], hull.face_normals[faces[idx]]
    # tilt the approach direction inside a cone around the inward normal
    tilt = rng.uniform(0.0, params.max_tilt, n)
    axis = np.cross(normal, rng.normal(size=(n, 3)))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True).clip(1e-9)
    z = -np.einsum("nij,nj->ni", Rotation.from_rotvec(axis * tilt[:, None]).as_matrix(), normal)
    R = _frames(z, rng.uniform(0.0, 2 * np.pi, n))
    t = p - rng.uniform(*params.distance, n)[:, None] * z
    # joints: open, bent towards closing, plus noise
    closing = closing_limits(hand)
    flex = np.array([j not in hand.spec.abduction_joints for j in hand.actuated_joint_names])
    q = hand.open_q + flex * rng.uniform(*params.bend, (n, 1)) * (closing - hand.open_q)
    q = q + rng.normal(size=q.shape) * params.joint_noise * (hand.upper - hand.lower)
    q = np.clip(q, hand.lower, hand.upper)
    rot6d = np.concatenate([R[:, :, 0], R[:, :, 1]], axis=1)
    return np.concatenate([t, rot6d, q], axis=1)
