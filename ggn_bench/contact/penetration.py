"""Penetration depth of hand surface points into an object made of convex parts.

Each convex part is an intersection of half-spaces n.x <= d; a point inside all of them is
inside the part at depth min(d - n.x). Exact for the collision geometry the simulator uses,
vectorised, and independent of mesh watertightness. Only points inside a part's bounding box
are tested against its faces, in bounded chunks: memory stays flat however many grasps are
checked at once (100 grasps x 64 points per link against a part of a few thousand faces would
otherwise need gigabytes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

CHUNK_POINTS = 4096
BOX_TOLERANCE = 1e-9  # m


@dataclass(frozen=True)
class HalfSpaces:
    """One convex part as n.x <= d for each hull face, with its bounding box."""

    normals: np.ndarray  # (F, 3)
    offsets: np.ndarray  # (F,)
    lo: np.ndarray  # (3,)
    hi: np.ndarray  # (3,)

    def candidates(self, points: np.ndarray) -> np.ndarray:
        """Indices of the points (P, 3) in the bounding box: the only ones that can be inside."""
        inside_box = (points >= self.lo - BOX_TOLERANCE) & (points <= self.hi + BOX_TOLERANCE)
        return np.flatnonzero(inside_box.all(axis=1))

    def slack(self, points: np.ndarray) -> np.ndarray:
        """(P, F) d - n.x: all >= 0 exactly when a point is inside."""
        return self.offsets[None, :] - points @ self.normals.T


def part_planes(parts: list[trimesh.Trimesh]) -> list[HalfSpaces]:
    """The half-spaces of each convex part's hull (a non-convex part is replaced by its hull)."""
    planes = []
    for part in parts:
        hull = part if part.is_convex else part.convex_hull
        n = np.asarray(hull.face_normals, dtype=np.float64)
        d = np.einsum("fi,fi->f", n, hull.vertices[hull.faces[:, 0]])
        lo, hi = np.asarray(hull.bounds, dtype=np.float64)
        planes.append(HalfSpaces(n, d, lo, hi))
    return planes


def chunks(indices: np.ndarray, size: int | None = None) -> list[np.ndarray]:
    """Consecutive slices of at most ``size`` (default ``CHUNK_POINTS``) indices."""
    size = size or CHUNK_POINTS
    return [indices[i:i + size] for i in range(0, len(indices), size)]


def penetration_depth(points: np.ndarray, planes: list[HalfSpaces]) -> np.ndarray:
    """Depth (m) of each point (..., 3) inside the union of parts; 0 outside."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    depth = np.zeros(len(pts))
    for part in planes:
        for c in chunks(part.candidates(pts)):
            depth[c] = np.maximum(depth[c], part.slack(pts[c]).min(axis=1).clip(min=0.0))
    return depth.reshape(np.shape(points)[:-1])
