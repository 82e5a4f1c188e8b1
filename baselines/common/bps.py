"""Basis point sets (Prokudin et al. 2019) as TRO-Grasp uses them for its link embeddings.

TRO-Grasp describes each link by the distances from a fixed random basis to the link's point
cloud (``TRO:model/tro_graph.py:59-65,91-118`` through ``bps_torch``; ``config/train.yaml:27-31``:
``random_uniform``, 124 points, radius 1, 3 dims).  The basis is ``bps_torch``'s
``tools.sample_sphere_uniform``: numpy's legacy generator seeded with 13, ``n`` normal draws
normalised to the unit sphere, each scaled by ``radius * U^(1/dims)`` (uniform in the ball).
``RandomState(seed)`` draws the same stream as ``np.random.seed(seed)`` without touching
numpy's global state.  The ``dists`` feature is each basis point's distance to its nearest
cloud point.
"""

from __future__ import annotations

import numpy as np
import torch

BPS_SEED = 13  # bps_torch tools.sample_sphere_uniform(random_seed=13)


def bps_basis(n_points: int = 124, n_dims: int = 3, radius: float = 1.0, seed: int = BPS_SEED) -> torch.Tensor:
    """(n_points, n_dims) float64 basis, uniform in the ball of ``radius`` (bps_torch's draw order)."""
    if n_points < 1 or n_dims < 1 or radius <= 0:
        raise ValueError(f"bps_basis needs n_points, n_dims >= 1 and radius > 0, got {n_points}, {n_dims}, {radius}")
    rs = np.random.RandomState(seed)
    x = rs.normal(size=[n_points, n_dims])
    x_unit = x / np.sqrt(np.sum(np.square(x), axis=1)).reshape([-1, 1])
    u = np.power(rs.uniform(size=[n_points, 1]), 1.0 / n_dims)
    return torch.as_tensor(radius * x_unit * u, dtype=torch.float64)


def bps_dists(points: torch.Tensor, basis: torch.Tensor) -> torch.Tensor:
    """Distance from every basis point to its nearest point of ``points`` (N, D) or (B, N, D):
    (K,) or (B, K), in ``points``' dtype."""
    squeeze = points.ndim == 2
    x = points.unsqueeze(0) if squeeze else points
    if x.ndim != 3 or x.shape[1] == 0:
        raise ValueError(f"points must be a non-empty (N, D) or (B, N, D), got {tuple(points.shape)}")
    b = basis.to(x.dtype).unsqueeze(0).expand(x.shape[0], -1, -1)
    d = torch.cdist(b, x).amin(dim=-1)
    return d[0] if squeeze else d
