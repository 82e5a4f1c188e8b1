"""Penetration depth of hand surface points into an object made of convex parts.

Each convex part is an intersection of half-spaces n.x <= d; a point inside all of them is
inside the part at depth min(d - n.x). Exact for the collision geometry the simulator uses,
vectorised, and independent of mesh watertightness.
"""

from __future__ import annotations

import numpy as np
import trimesh


def part_planes(parts: list[trimesh.Trimesh]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(normals (F, 3), offsets (F,)) of each convex part's hull faces."""
    planes = []
    for part in parts:
        hull = part if part.is_convex else part.convex_hull
        n = np.asarray(hull.face_normals, dtype=np.float64)
        d = np.einsum("fi,fi->f", n, hull.vertices[hull.faces[:, 0]])
        planes.append((n, d))
    return planes


def penetration_depth(points: np.ndarray, planes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Depth (m) of each point (..., 3) inside the union of parts; 0 outside."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    depth = np.zeros(len(pts))
    for n, d in planes:
        slack = d[None, :] - pts @ n.T  # (P, F) >= 0 inside each half-space
        depth = np.maximum(depth, slack.min(axis=1).clip(min=0.0))
    return depth.reshape(np.shape(points)[:-1])
