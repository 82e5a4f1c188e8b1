"""Rigid fits: batched weighted Kabsch, and one fit per hand link from a labelled cloud.

DRO-Grasp turns predicted robot points into link poses this way (upstream
``utils/se3_transform.py:4-52`` for the SVD fit with its reflection fix, ``:68-115`` for the
per-link loop). Here the per-link fits run as one batched SVD over (B, L) instead of a Python
loop over links, and links with fewer than 3 points are reported invalid rather than fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def kabsch(src: torch.Tensor, dst: torch.Tensor, weights: torch.Tensor | None = None
           ) -> tuple[torch.Tensor, torch.Tensor]:
    """The rotation R (..., 3, 3) and translation t (..., 3) minimising
    sum_i w_i |R src_i + t - dst_i|^2, for ``src``, ``dst`` (..., N, 3), ``weights`` (..., N).

    R is always a proper rotation (det +1): when the best orthogonal fit is a reflection the
    last singular direction is flipped (upstream ``utils/se3_transform.py:22-25,38-42``).
    """
    if src.shape != dst.shape or src.shape[-1] != 3:
        raise ValueError(f"src and dst must be equal (..., N, 3), got {tuple(src.shape)}, {tuple(dst.shape)}")
    if weights is None:
        weights = src.new_ones(src.shape[:-1])
    w = weights / weights.sum(-1, keepdim=True).clamp_min(torch.finfo(src.dtype).tiny)
    cs = (w.unsqueeze(-1) * src).sum(-2)
    cd = (w.unsqueeze(-1) * dst).sum(-2)
    H = torch.einsum("...n,...ni,...nj->...ij", w, src, dst) - cs.unsqueeze(-1) * cd.unsqueeze(-2)
    return _rotation_from_covariance(H, cs, cd)


def _rotation_from_covariance(H: torch.Tensor, cs: torch.Tensor, cd: torch.Tensor
                              ) -> tuple[torch.Tensor, torch.Tensor]:
    """R = V diag(1, 1, d) U^T for H = U S V^T, d = sign det(V U^T); t = cd - R cs."""
    U, _, Vh = torch.linalg.svd(H)
    V = Vh.mT
    d = torch.linalg.det(V @ U.mT)
    flip = torch.ones_like(cs)
    flip[..., 2] = torch.where(d < 0, -1.0, 1.0).to(cs.dtype)
    R = (V * flip.unsqueeze(-2)) @ U.mT
    t = cd - (R @ cs.unsqueeze(-1)).squeeze(-1)
    return R, t


@dataclass(frozen=True)
class LinkPoses:
    """Per-link rigid fits: ``transforms`` (B, L, 4, 4) link frame -> world, and ``valid`` (L,),
    True where the link had at least 3 points (an invalid link's transform is the identity)."""

    transforms: torch.Tensor
    valid: torch.Tensor


def per_link_kabsch(src_link_frame_pts: torch.Tensor, dst_world_pts: torch.Tensor,
                    link_index: torch.Tensor, n_links: int) -> LinkPoses:
    """Fit each link's pose from its points: ``src_link_frame_pts`` (N, 3) or (B, N, 3) in their
    link frames, ``dst_world_pts`` (B, N, 3) the same points in the world, ``link_index`` (N,)
    each point's link in 0..n_links-1 (DRO-Grasp ``utils/se3_transform.py:68-115``).

    One batched SVD over all (sample, link) pairs; a link with < 3 points cannot fix a rotation
    (collinear points are the caller's concern) and is marked invalid.
    """
    B, N, _ = dst_world_pts.shape
    src = src_link_frame_pts.to(dst_world_pts.dtype).expand(B, N, 3)
    link_index = link_index.to(device=dst_world_pts.device, dtype=torch.long)
    onehot = torch.nn.functional.one_hot(link_index, n_links).to(dst_world_pts.dtype).T  # (L, N)
    count = onehot.sum(-1)  # (L,)
    w = onehot / count.clamp_min(1).unsqueeze(-1)
    cs = torch.einsum("ln,bni->bli", w, src)
    cd = torch.einsum("ln,bni->bli", w, dst_world_pts)
    H = torch.einsum("ln,bni,bnj->blij", w, src, dst_world_pts) - cs.unsqueeze(-1) * cd.unsqueeze(-2)
    valid = count >= 3
    eye = torch.eye(3, dtype=H.dtype, device=H.device)
    H = torch.where(valid[None, :, None, None], H, eye)  # identity fit for invalid links
    R, t = _rotation_from_covariance(H, cs, cd)
    T = torch.eye(4, dtype=H.dtype, device=H.device).repeat(B, n_links, 1, 1)
    T[..., :3, :3] = torch.where(valid[None, :, None, None], R, eye)
    T[..., :3, 3] = torch.where(valid[None, :, None], t, torch.zeros_like(t))
    return LinkPoses(transforms=T, valid=valid)
