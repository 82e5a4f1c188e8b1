"""A signed distance grid per object, for differentiable contact and penetration energies.

The distance is to the object's convex parts (the simulator's collision geometry), so what the
optimiser avoids is exactly what the simulator and the penetration check see. It is computed
once per asset and cached as ``<cache>/sdf/<asset_hash>-r<res>-v<version>.npz``:

* magnitude: the distance to the nearest of dense surface samples of the union's exterior
  (samples buried inside another part are dropped), so the depth of a point inside
  overlapping parts is its depth in the union;
* sign: negative inside any convex part (the half-space test of
  ``ggn_bench/contact/penetration.py``).

Queries interpolate trilinearly (``torch.nn.functional.grid_sample``, differentiable in the
query points) a grid of (distance, gradient) channels; beyond the grid the distance grows with
the distance to the grid box, so far-away points are pulled back smoothly.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree

from ggn_bench.contact.penetration import HalfSpaces, chunks, part_planes
from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write
from ggn_bench.paths import cache_dir

SDF_VERSION = 1
DEFAULT_RESOLUTION = 64
SURFACE_SAMPLES = 120_000
BURIED_TOLERANCE = 2e-4  # m: CoACD parts meet with small gaps and overlaps


@dataclass(frozen=True)
class SDFGrid:
    """Signed distance (m) on a regular grid of voxel centres, x-major: ``values[i, j, k]``."""

    lo: np.ndarray  # (3,) centre of voxel (0, 0, 0)
    hi: np.ndarray  # (3,) centre of the last voxel
    values: np.ndarray  # (R, R, R) float32
    gradient: np.ndarray  # (3, R, R, R) float32, central differences

    @property
    def resolution(self) -> int:
        return int(self.values.shape[0])

    @property
    def spacing(self) -> np.ndarray:
        return (self.hi - self.lo) / (self.resolution - 1)

    def torch_volume(self, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """(1, 4, R, R, R) channels (d, gx, gy, gz) laid out for ``grid_sample`` (z, y, x)."""
        vol = np.concatenate([self.values[None], self.gradient], axis=0)
        return torch.as_tensor(np.ascontiguousarray(vol.transpose(0, 3, 2, 1)), dtype=dtype)[None]


class SDFQuery:
    """Batched, differentiable queries of one grid (tensors cached per dtype)."""

    def __init__(self, grid: SDFGrid, dtype: torch.dtype = torch.float32) -> None:
        self.grid = grid
        self.volume = grid.torch_volume(dtype)
        self.distance_volume = self.volume[:, :1].contiguous()
        self.lo = torch.as_tensor(grid.lo, dtype=dtype)
        self.hi = torch.as_tensor(grid.hi, dtype=dtype)

    def _unit(self, p: torch.Tensor) -> torch.Tensor:
        return 2 * (p - self.lo) / (self.hi - self.lo) - 1

    def depth(self, points: torch.Tensor) -> torch.Tensor:
        """Depth inside the object, relu(-distance), (...): the cheap query for penetration."""
        pc = torch.minimum(torch.maximum(points.reshape(-1, 3), self.lo), self.hi)
        d = torch.nn.functional.grid_sample(
            self.distance_volume, self._unit(pc).view(1, -1, 1, 1, 3), mode="bilinear",
            padding_mode="border", align_corners=True,
        )
        return torch.relu(-d).view(points.shape[:-1])

    def __call__(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Signed distance (...) and unit outward normal (..., 3) at ``points`` (..., 3)."""
        shape = points.shape[:-1]
        p = points.reshape(-1, 3)
        pc = torch.minimum(torch.maximum(p, self.lo), self.hi)
        outside = p - pc
        s = torch.nn.functional.grid_sample(
            self.volume, self._unit(pc).view(1, -1, 1, 1, 3), mode="bilinear", padding_mode="border", align_corners=True
        ).view(4, -1)
        dist = s[0] + outside.norm(dim=-1)
        # beyond the box: from the (approximate) nearest surface point of the clamped query
        n_c = torch.nn.functional.normalize(s[1:].T, dim=-1, eps=1e-9)
        normal = torch.nn.functional.normalize(n_c * s[0].clamp_min(1e-3)[:, None] + outside, dim=-1, eps=1e-9)
        return dist.view(shape), normal.view(*shape, 3)


def _inside(points: np.ndarray, planes: list[HalfSpaces], skip: np.ndarray | None = None,
            chunk: int = 8192) -> np.ndarray:
    """Whether each point lies inside any part (``skip[i]``: a part index to ignore for point i)."""
    inside = np.zeros(len(points), dtype=bool)
    for k, part in enumerate(planes):
        cand = part.candidates(points)
        cand = cand[~inside[cand]]
        if skip is not None:
            cand = cand[skip[cand] != k]
        for c in chunks(cand, chunk):
            inside[c] = (part.slack(points[c]) >= -1e-9).all(axis=1)
    return inside


def _nearest(samples: np.ndarray, queries: np.ndarray, near: float = 0.015, coarse: int = 10):
    """Nearest-sample distance and index; beyond ``near`` against every ``coarse``-th sample.

    Exact nearest-neighbour queries far from a surface visit most of the tree (seconds per
    grid); far away the sparser samples are as good (error well under a millimetre)."""
    dist, idx = cKDTree(samples).query(queries, distance_upper_bound=near, workers=1)
    far = ~np.isfinite(dist)
    if far.any():
        d_far, i_far = cKDTree(samples[::coarse]).query(queries[far], workers=1)
        dist[far], idx[far] = d_far, i_far * coarse
    return dist, idx


def compute_sdf(parts: list[trimesh.Trimesh], resolution: int = DEFAULT_RESOLUTION,
                padding: float = 0.02, seed: int = 0) -> SDFGrid:
    """The grid over the parts' bounding box grown by ``padding`` (m, at least 10 % of the size).

    Magnitude: distance to the nearest exterior surface sample. Sign: the side of the nearest
    sample's face normal where that is conclusive (exact for one convex part), else the exact
    point-in-part test (much cheaper than testing every voxel)."""
    if not parts:
        raise GGNError("cannot compute a signed distance field of an object without convex parts")
    parts = [p if p.is_convex else p.convex_hull for p in parts]
    verts = np.concatenate([np.asarray(p.vertices) for p in parts])
    bmin, bmax = verts.min(0), verts.max(0)
    pad = max(padding, 0.1 * float((bmax - bmin).max()))
    lo, hi = bmin - pad, bmax + pad
    axes = [np.linspace(lo[d], hi[d], resolution) for d in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    spacing = (hi - lo) / (resolution - 1)

    planes = part_planes(parts)
    # exterior surface samples: a face of one part buried in another part is not surface
    areas = np.array([p.area for p in parts])
    counts = np.maximum(1, np.round(SURFACE_SAMPLES * areas / areas.sum()).astype(int))
    pts, nrm, owner = [], [], []
    for k, (part, m) in enumerate(zip(parts, counts)):
        x, f = trimesh.sample.sample_surface(part, int(m), seed=seed + k)
        pts.append(np.asarray(x))
        nrm.append(part.face_normals[f])
        owner.append(np.full(len(f), k))
    pts, nrm, owner = np.concatenate(pts), np.concatenate(nrm), np.concatenate(owner)
    if len(parts) > 1:
        # a sample that, nudged outwards, enters another part is on a shared or buried face
        keep = ~_inside(pts + BURIED_TOLERANCE * nrm, planes, skip=owner)
        pts, nrm = pts[keep], nrm[keep]
    dist, idx = _nearest(pts, grid)
    side = np.einsum("ij,ij->i", grid - pts[idx], nrm[idx])
    inside = side < 0
    # exact test where the nearest normal is not conclusive: near the surface (several parts),
    # and wherever the query is nearly in the plane of the nearest sample's face (edges)
    unsure = np.abs(side) < 0.5 * dist
    if len(parts) > 1:
        unsure |= dist < 2.0 * float(np.linalg.norm(spacing))
    inside[unsure] = _inside(grid[unsure], planes)
    values = np.where(inside, -dist, dist).reshape((resolution,) * 3)
    gradient = np.stack(np.gradient(values, *spacing, edge_order=1))
    return SDFGrid(lo, hi, values.astype(np.float32), gradient.astype(np.float32))


def sdf_cache_path(asset_hash: str, resolution: int = DEFAULT_RESOLUTION) -> Path:
    return cache_dir() / "sdf" / f"{asset_hash}-r{resolution}-v{SDF_VERSION}.npz"


def load_sdf(obj, resolution: int = DEFAULT_RESOLUTION) -> SDFGrid:
    """The object's grid, from the cache or computed (about a second) and cached atomically."""
    path = sdf_cache_path(obj.asset_hash, resolution)
    if path.is_file():
        try:
            with np.load(path) as z:
                return SDFGrid(z["lo"], z["hi"], z["values"], z["gradient"])
        except Exception:  # a damaged cache entry is recomputed, never trusted
            path.unlink(missing_ok=True)
    grid = compute_sdf(list(obj.convex_parts), resolution)
    buf = io.BytesIO()
    np.savez(buf, lo=grid.lo, hi=grid.hi, values=grid.values, gradient=grid.gradient)
    atomic_write(path, buf.getvalue())
    return grid
