"""Point-cloud index utilities shared by the baselines: farthest-point sampling and kNN.

Both return indices (not points), so callers can gather features or link labels alongside.
Deterministic: FPS starts at a fixed index and breaks ties at the lowest index, as upstream
DRO-Grasp ``utils/func_utils.py:39-58`` (start 0, Euclidean distances, ``argmax``).
"""

from __future__ import annotations

import torch


def fps(points: torch.Tensor, k: int, start: int = 0) -> torch.Tensor:
    """Greedy farthest-point sample of ``points`` (N, 3) or (B, N, 3): indices (k,) or (B, k).

    The first index is ``start``; each next one maximises the distance to those chosen
    (the lowest index on ties). The same greedy order as DRO-Grasp
    ``utils/func_utils.py:39-58`` and :func:`ggn_bench.geometry.farthest_point_indices`.
    """
    squeeze = points.ndim == 2
    x = points.unsqueeze(0) if squeeze else points
    if x.ndim != 3:
        raise ValueError(f"points must be (N, D) or (B, N, D), got {tuple(points.shape)}")
    B, N, _ = x.shape
    if not 0 < k <= N:
        raise ValueError(f"k must be in 1..{N} (the number of points), got {k}")
    if not 0 <= start < N:
        raise ValueError(f"start must be in 0..{N - 1}, got {start}")
    chosen = torch.empty(B, k, dtype=torch.long, device=x.device)
    batch = torch.arange(B, device=x.device)
    idx = torch.full((B,), start, dtype=torch.long, device=x.device)
    dist = torch.full((B, N), float("inf"), dtype=x.dtype, device=x.device)
    for i in range(k):
        chosen[:, i] = idx
        d = (x - x[batch, idx].unsqueeze(1)).norm(dim=-1)
        dist = torch.minimum(dist, d)
        idx = dist.argmax(dim=1)  # first maximum on ties
    return chosen[0] if squeeze else chosen


def knn(x: torch.Tensor, k: int, include_self: bool = True) -> torch.Tensor:
    """Indices (B, N, k) of each point's k nearest neighbours in ``x`` (B, N, D), nearest first.

    With ``include_self`` the point itself is always neighbour 0 (even among duplicates), as
    the DGCNN graphs of DRO-Grasp ``model/encoder.py:81`` expect; without it, it is never listed.
    """
    if x.ndim != 3:
        raise ValueError(f"x must be (B, N, D), got {tuple(x.shape)}")
    N = x.shape[1]
    limit = N if include_self else N - 1
    if not 0 < k <= limit:
        raise ValueError(f"k must be in 1..{limit}, got {k}")
    d = torch.cdist(x, x)
    eye = torch.eye(N, dtype=torch.bool, device=x.device)
    d = d.masked_fill(eye, -1.0 if include_self else float("inf"))
    return d.topk(k, dim=-1, largest=False, sorted=True).indices
