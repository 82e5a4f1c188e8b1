"""Each object's point hierarchy: FPS levels, kNN graphs and grouping indices, cached.

The hierarchy depends only on the object's points and the level sizes, never on a grasp, so
it is computed once per object (keyed by ``asset_hash``) and kept in memory and on disk
under ``<GGN_BENCH_CACHE>/graspgraphnet/hierarchy-v1/``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ggn_bench.api import atomic_write, cache_dir, object_key

HIERARCHY_VERSION = 1


@dataclass(frozen=True)
class PointHierarchy:
    """Index arrays of one object; level 0 is the full cloud.

    ``sample[l]`` (n_l,) indexes level l-1's points (``sample[0]`` is arange); ``group[l]``
    (n_l, k) indexes level l-1's points nearest each level-l centre; ``knn[l]`` (n_l, k)
    indexes level l's own points."""

    sample: tuple[np.ndarray, ...]
    group: tuple[np.ndarray, ...]
    knn: tuple[np.ndarray, ...]

    def positions(self, points: np.ndarray) -> list[np.ndarray]:
        out = [points]
        for s in self.sample[1:]:
            out.append(out[-1][s])
        return out


def farthest_point_indices(points: np.ndarray, k: int) -> np.ndarray:
    """Greedy farthest-point sampling from point 0; deterministic."""
    n = len(points)
    if n <= k:
        return np.resize(np.arange(n), k)
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = 0
    dist = ((points - points[0]) ** 2).sum(1)
    for i in range(1, k):
        chosen[i] = int(np.argmax(dist))
        dist = np.minimum(dist, ((points - points[chosen[i]]) ** 2).sum(1))
    return chosen


def knn_indices(queries: np.ndarray, points: np.ndarray, k: int) -> np.ndarray:
    """(len(queries), k) indices of the nearest ``points`` (including a coincident one)."""
    k = min(k, len(points))
    d = ((queries[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    idx = np.argpartition(d, k - 1, axis=1)[:, :k]
    order = np.take_along_axis(d, idx, 1).argsort(1, kind="stable")
    return np.take_along_axis(idx, order, 1).astype(np.int64)


def build_hierarchy(points: np.ndarray, levels: tuple[int, ...], knn_within: tuple[int, ...],
                    knn_group: int) -> PointHierarchy:
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) != levels[0]:
        raise ValueError(f"the object has {len(pts)} points; the model expects {levels[0]}")
    sample, group, knn = [np.arange(len(pts))], [np.zeros((len(pts), 0), np.int64)], []
    level_pts = [pts]
    for n in levels[1:]:
        s = farthest_point_indices(level_pts[-1], n)
        sample.append(s)
        level_pts.append(level_pts[-1][s])
        group.append(knn_indices(level_pts[-1], level_pts[-2], knn_group))
    for p, k in zip(level_pts, knn_within):
        knn.append(knn_indices(p, p, k))
    return PointHierarchy(tuple(sample), tuple(group), tuple(knn))


class HierarchyCache:
    """Memory + disk cache of :class:`PointHierarchy` per (object, level layout)."""

    def __init__(self, levels: tuple[int, ...], knn_within: tuple[int, ...], knn_group: int, disk: bool = True) -> None:
        self.levels, self.knn_within, self.knn_group, self.disk = tuple(levels), tuple(knn_within), knn_group, disk
        self._mem: dict[str, PointHierarchy] = {}
        tag = f"{HIERARCHY_VERSION}|{self.levels}|{self.knn_within}|{knn_group}"
        self._tag = hashlib.sha256(tag.encode()).hexdigest()[:8]

    def _path(self, key: str) -> Path:
        return cache_dir() / "graspgraphnet" / f"hierarchy-v{HIERARCHY_VERSION}" / f"{key}-{self._tag}.npz"

    def get(self, obj) -> PointHierarchy:
        key = object_key(obj)
        if key in self._mem:
            return self._mem[key]
        hier = self._read(key) if self.disk else None
        if hier is None:
            hier = build_hierarchy(obj.points, self.levels, self.knn_within, self.knn_group)
            if self.disk:
                self._write(key, hier)
        self._mem[key] = hier
        return hier

    def _read(self, key: str) -> PointHierarchy | None:
        path = self._path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path) as z:
                L = len(self.levels)
                return PointHierarchy(tuple(z[f"sample{i}"] for i in range(L)),
                                      tuple(z[f"group{i}"] for i in range(L)),
                                      tuple(z[f"knn{i}"] for i in range(L)))
        except (OSError, KeyError, ValueError):
            return None  # a damaged cache entry is rebuilt

    def _write(self, key: str, hier: PointHierarchy) -> None:
        import io

        buf = io.BytesIO()
        arrays = {}
        for i in range(len(self.levels)):
            arrays[f"sample{i}"], arrays[f"group{i}"], arrays[f"knn{i}"] = hier.sample[i], hier.group[i], hier.knn[i]
        np.savez(buf, **arrays)
        try:
            atomic_write(self._path(key), buf.getvalue())
        except OSError:
            pass  # a read-only cache only costs recomputation


@dataclass
class ObjectBatch:
    """Tensors for O objects encoded together (all with the same level sizes)."""

    features: torch.Tensor  # (O, P, 7): xyz (scaled), normal, curvature (squashed)
    positions: list[torch.Tensor]  # per level (O, n_l, 3), scaled units
    group: list[torch.Tensor]  # per level (O, n_l, k) into level l-1 (empty for level 0)
    knn: list[torch.Tensor]  # per level (O, n_l, k)


def object_batch(objs, cache: HierarchyCache, translation_scale: float,
                 device: torch.device | str = "cpu") -> ObjectBatch:
    """Stack O objects' inputs and their hierarchies."""
    feats, pos, grp, knn = [], [], [], []
    for obj in objs:
        h = cache.get(obj)
        p = np.asarray(obj.points, np.float64) * translation_scale
        curv = np.asarray(getattr(obj, "curvature", np.zeros(len(p))), np.float64)
        f = np.concatenate([p, np.asarray(obj.normals, np.float64), np.arcsinh(curv / 20.0)[:, None]], 1)
        feats.append(f)
        pos.append(h.positions(p))
        grp.append(h.group)
        knn.append(h.knn)
    L = len(cache.levels)

    def t(a, dtype=torch.float32):
        return torch.as_tensor(np.stack(a), dtype=dtype, device=device)

    return ObjectBatch(
        features=t(feats),
        positions=[t([p[i] for p in pos]) for i in range(L)],
        group=[t([g[i] for g in grp], torch.long) for i in range(L)],
        knn=[t([k[i] for k in knn], torch.long) for i in range(L)],
    )
