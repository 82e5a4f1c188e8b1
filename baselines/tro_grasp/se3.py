"""Rotation vectors, SE(3) pose vectors and TRO-Grasp's graph edges.

Upstream (``TRO:utils/rotation.py:85-133``) writes a pose as [t, rotvec] and converts with
pytorch3d (``axis_angle_to_matrix`` / ``matrix_to_axis_angle``, the log landing in angles
[0, pi]); the edges are relative poses of the *current noisy* link poses, rebuilt at every
training and sampling step (``model/tro_graph.py:297-308,413-424``):

* robot-robot: ``E_RR[l, m] = vec(T_l^-1 T_m)`` (diagonal and padded links included);
* object-robot: ``E_OR[l, p] = vec(T_l^-1 Trans(c_p))``, a patch having the identity rotation.

Here the same maps in plain torch (Rodrigues for exp, a quaternion route for log), no autograd
needed: the edges are inputs.
"""

from __future__ import annotations

import torch


def so3_exp(rvec: torch.Tensor) -> torch.Tensor:
    """(..., 3) rotation vectors -> (..., 3, 3) matrices (Rodrigues; Taylor terms near 0)."""
    theta2 = (rvec * rvec).sum(-1, keepdim=True)
    theta = theta2.clamp_min(1e-30).sqrt()
    small = theta2 < 1e-8
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / theta2.clamp_min(1e-30))
    x, y, z = rvec.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*rvec.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=rvec.dtype, device=rvec.device).expand_as(K)
    return eye + a[..., None] * K + b[..., None] * (K @ K)


def _matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) wxyz with w >= 0 (the best-conditioned of the four candidates)."""
    m = R.reshape(*R.shape[:-2], 9)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m.unbind(-1)
    q_abs = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                         1 - m00 - m11 + m22], -1).clamp_min(0).sqrt()
    cands = torch.stack([
        torch.stack([q_abs[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01], -1),
        torch.stack([m21 - m12, q_abs[..., 1] ** 2, m10 + m01, m02 + m20], -1),
        torch.stack([m02 - m20, m10 + m01, q_abs[..., 2] ** 2, m12 + m21], -1),
        torch.stack([m10 - m01, m20 + m02, m21 + m12, q_abs[..., 3] ** 2], -1),
    ], -2) / (2 * q_abs.clamp_min(0.1)[..., None])
    best = q_abs.argmax(-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3) rotation vectors with angle in [0, pi] (as pytorch3d)."""
    q = _matrix_to_quaternion(R)
    v = q[..., 1:]
    s = v.norm(dim=-1, keepdim=True)
    half = torch.atan2(s, q[..., :1])
    # rvec = v * angle / sin(angle / 2); angle / sin(angle / 2) -> 2 as angle -> 0
    factor = torch.where(s < 1e-8, 2 / q[..., :1].clamp_min(1e-12), 2 * half / s.clamp_min(1e-30))
    return v * factor


def vec_to_matrix(pose: torch.Tensor) -> torch.Tensor:
    """(..., 6) [t, rotvec] -> (..., 4, 4)."""
    T = torch.zeros(*pose.shape[:-1], 4, 4, dtype=pose.dtype, device=pose.device)
    T[..., :3, :3] = so3_exp(pose[..., 3:])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1
    return T


def matrix_to_vec(T: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) -> (..., 6) [t, rotvec]."""
    return torch.cat([T[..., :3, 3], so3_log(T[..., :3, :3])], -1)


def graph_edges(link_pose: torch.Tensor, patch_xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Edges from noisy link poses (B, L, 6) and patch centres (B, P, 3):
    E_OR (B, L, P, 6) and E_RR (B, L, L, 6), as upstream's ``compute_batch_relative_se3``."""
    R = so3_exp(link_pose[..., 3:])  # (B, L, 3, 3)
    t = link_pose[..., :3]
    Rt = R.mT
    # T_l^-1 T_m: rotation R_l^T R_m, translation R_l^T (t_m - t_l)
    rr_rot = Rt.unsqueeze(2) @ R.unsqueeze(1)  # (B, L, L, 3, 3)
    rr_t = torch.einsum("blij,blmj->blmi", Rt, t.unsqueeze(1) - t.unsqueeze(2))
    e_rr = torch.cat([rr_t, so3_log(rr_rot)], -1)
    # T_l^-1 Trans(c_p): rotation R_l^T for every patch, translation R_l^T (c_p - t_l)
    or_t = torch.einsum("blij,blpj->blpi", Rt, patch_xyz.unsqueeze(1) - t.unsqueeze(2))
    or_r = so3_log(Rt).unsqueeze(2).expand(-1, -1, patch_xyz.shape[1], -1)
    return torch.cat([or_t, or_r], -1), e_rr
