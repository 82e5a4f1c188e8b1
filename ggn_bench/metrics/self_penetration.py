"""Self-penetration: how deep the hand's links sit inside one another at a grasp.

Defined as the largest depth of any link's surface sample inside the collision geometry (the
convex parts) of another link, over the pairs the simulator would collide: a link and its
parent (nearest ancestor with geometry) are left out, since their shapes meet at the joint
by construction (MuJoCo and PhysX articulations do not collide them either). DexGraspBench
reports the deepest MuJoCo contact between two hand bodies; sampling gives a lower bound of
that depth, exact where a sample sits at the deepest point.
"""

from __future__ import annotations

import numpy as np

from ggn_bench.contact.penetration import penetration_depth
from ggn_bench.metrics.surface import HandSurface

SAMPLES = 64  # per link: the first samples of the farthest-point order are themselves evenly spread


def self_penetration(frames: np.ndarray, world: np.ndarray, surface: HandSurface) -> np.ndarray:
    """(B,) self-penetration depth in m of B grasps, given the links' frames (B, K, 4, 4) and
    their surface samples posed in one common frame (B, K, P, 3)."""
    B, K = frames.shape[:2]
    R, t = frames[..., :3, :3], frames[..., :3, 3]
    world = world[:, :, :SAMPLES]
    deepest = np.zeros(B)
    for k in range(K):
        others = ~surface.skip_pairs[k]
        if not others.any():
            continue
        pts = world[:, others].reshape(B, -1, 3)
        local = (pts - t[:, k, None, :]) @ R[:, k]  # R^T (p - t), as rows: link k's frame
        depth = penetration_depth(local, list(surface.parts[k]))  # (B, M)
        deepest = np.maximum(deepest, depth.max(axis=1))
    return deepest
