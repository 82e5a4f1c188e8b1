"""Diversity as DexGraspBench reports it: cumulative explained variance of a PCA of the grasps.

DexGraspBench (``src/task/statistic.py``, ``get_diversity``) fits a PCA to its grasp vectors
and reports the cumulative explained-variance ratio of the first five components: the lower,
the more the grasps spread over many directions (more diverse). Here the vectors are the joint
angles (docs/metrics.md says why); the ratio does not depend on their units or scale.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

COMPONENTS = 5  # as DexGraspBench


def cumulative_explained_variance(vectors: Sequence[Sequence[float]] | np.ndarray,
                                  components: int = COMPONENTS) -> np.ndarray:
    """(components,) share of the total variance in the first 1, 2, ... principal components.

    NaN when fewer than two vectors or no variance at all; 1 once the components exhaust the
    data (there are at most ``min(n - 1, dim)``)."""
    x = np.asarray(vectors, dtype=float)
    if x.ndim != 2 or len(x) < 2 or x.shape[1] == 0:
        return np.full(components, np.nan)
    sv = np.linalg.svd(x - x.mean(axis=0), compute_uv=False)
    var = sv**2
    total = var.sum()
    if not total > 0:
        return np.full(components, np.nan)
    share = np.cumsum(var / total)
    out = np.ones(components)
    out[:min(components, len(share))] = share[:components]
    return np.minimum(out, 1.0)
