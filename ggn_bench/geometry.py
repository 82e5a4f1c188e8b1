"""Rigid-body helpers shared by hands, grasps and the simulator (numpy and torch).

Conventions: quaternions are wxyz, poses are xyz + wxyz (7 numbers), rotations act on column
vectors, and the 6D rotation representation is the first two columns of the matrix
(Zhou et al. 2019), stacked as [c0, c1].
"""

from __future__ import annotations

import numpy as np
import torch


def rpy_to_matrix(rpy: np.ndarray | list[float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) to a 3x3 rotation matrix."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def make_transform(xyz: np.ndarray | list[float], rot: np.ndarray | None = None) -> np.ndarray:
    """4x4 homogeneous transform from a translation and an optional 3x3 rotation."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    if rot is not None:
        T[:3, :3] = rot
    return T


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) wxyz quaternions (normalised here) to (..., 3, 3) rotation matrices."""
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices to (..., 4) wxyz quaternions with w >= 0."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    xyzw = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    wxyz *= np.where(wxyz[:, :1] < 0, -1.0, 1.0)
    return wxyz.reshape(*R.shape[:-2], 4)


def pose_to_matrix(pose: torch.Tensor) -> torch.Tensor:
    """(..., 7) xyz + wxyz poses to (..., 4, 4) transforms."""
    T = torch.zeros(*pose.shape[:-1], 4, 4, dtype=pose.dtype, device=pose.device)
    T[..., :3, :3] = quat_to_matrix(pose[..., 3:7])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1
    return T


def matrix_to_pose(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms to (..., 7) xyz + wxyz poses."""
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[..., :3, 3], matrix_to_quat(T[..., :3, :3])], axis=-1)


def axis_angle_to_matrix(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues: unit axes (..., 3) and angles (...) to rotations (..., 3, 3)."""
    x, y, z = axis.unbind(-1)
    c, s = torch.cos(angle), torch.sin(angle)
    C = 1 - c
    return torch.stack(
        [
            c + x * x * C, x * y * C - z * s, x * z * C + y * s,
            y * x * C + z * s, c + y * y * C, y * z * C - x * s,
            z * x * C - y * s, z * y * C + x * s, c + z * z * C,
        ],
        dim=-1,
    ).reshape(*angle.shape, 3, 3)


def rot6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """(..., 6) 6D rotations to (..., 3, 3) matrices by Gram-Schmidt (columns)."""
    a1, a2 = d6[..., :3], d6[..., 3:6]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_rot6d(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) matrices to (..., 6): the first two columns."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def farthest_point_indices(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices (k,) of a greedy farthest-point subsample of ``points`` (n, 3), n >= k; deterministic."""
    chosen = np.empty(k, dtype=int)
    chosen[0] = start
    dist = np.linalg.norm(points - points[start], axis=1)
    for i in range(1, k):
        chosen[i] = int(np.argmax(dist))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[i]], axis=1))
    return chosen
