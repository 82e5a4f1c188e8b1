"""Closed-form multilateration: points from their distances to known anchors.

DRO-Grasp predicts the distances D(R, O) between every robot point and every object point and
recovers each robot point as the least-squares solution of sum_j (|x - p_j|^2 - r_j^2)^2 over
the object points p_j (upstream ``utils/multilateration.py:8-54``, after Zhou's closed form as
used by TAX-Pose). Batched over samples, robot points and anchors at once, uniform weights;
exact for noise-free ranges to >= 4 non-coplanar anchors.
"""

from __future__ import annotations

import torch


def multilaterate(anchors: torch.Tensor, ranges: torch.Tensor) -> torch.Tensor:
    """Points (B, N, 3) whose distances to ``anchors`` (B, M, 3) best match ``ranges`` (B, N, M).

    With c = mean p, s_j = p_j^T p_j - r_j^2, P = mean p p^T (docs/baselines.md 1.5 step 2):
    a = mean[s_j p_j], B = mean[-2 p_j p_j^T - s_j I], f = a + B c + 2 c (c^T c),
    H = -2 P + 2 c c^T, x = c - H^-1 f. H depends on the anchors only, so it is solved once
    per sample for all N points.
    """
    if anchors.ndim != 3 or ranges.ndim != 3 or anchors.shape[-1] != 3:
        raise ValueError(f"anchors must be (B, M, 3) and ranges (B, N, M), got "
                         f"{tuple(anchors.shape)}, {tuple(ranges.shape)}")
    if ranges.shape[0] != anchors.shape[0] or ranges.shape[2] != anchors.shape[1]:
        raise ValueError(f"ranges {tuple(ranges.shape)} do not match anchors {tuple(anchors.shape)}")
    M = anchors.shape[1]
    p = anchors.to(ranges.dtype)
    c = p.mean(1)  # (B, 3)
    P = p.mT @ p / M  # (B, 3, 3) mean p p^T
    s = (p * p).sum(-1).unsqueeze(1) - ranges**2  # (B, N, M)
    a = s @ p / M  # (B, N, 3)
    eye = torch.eye(3, dtype=p.dtype, device=p.device)
    Bmat = -2 * P.unsqueeze(1) - s.mean(-1)[..., None, None] * eye  # (B, N, 3, 3)
    cc = (c * c).sum(-1, keepdim=True)  # (B, 1)
    f = a + (Bmat @ c[:, None, :, None]).squeeze(-1) + 2 * (c * cc).unsqueeze(1)  # (B, N, 3)
    H = -2 * P + 2 * c.unsqueeze(-1) * c.unsqueeze(-2)  # (B, 3, 3)
    step = torch.linalg.solve(H, f.mT).mT  # H^-1 f for all N at once
    return c.unsqueeze(1) - step
