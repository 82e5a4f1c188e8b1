"""Training contact maps for the CMap-CVAE, from the project's training grasps (docs 3.1, 3.2).

Upstream trains on ``cmap_dataset.pt`` (one (2048, 1) map per grasp over a fixed 2048-point
cloud per object, ``utils_data/CMapDataset.py:19-21,61-69``); its builder is not released.  Here
each map is the aligned-distance contact map (:mod:`.contact_map`, gamma ``cmap_gamma``) of the
grasp's hand points (:class:`~.contact_map.HandPoints`, seed ``HAND_SEED``) on the object's fixed
cloud: ``train_points`` (upstream 2048) surface samples of its mesh with face normals (seed ``OBJECT_SEED``).

Maps are cached on disk, one file per (hand, object), named by a hash of everything they depend
on (the grasps, the hand spec, the object's points, the contact-map settings and this module's
version), so a rerun or a resumed run computes only what is missing, and any change recomputes.

A batch is drawn as upstream's DataLoader draws it (``train_cvae.py:205-214``): a shuffled pass
over all training grasps of all hands per epoch, ``batch_size`` at a time (the last batch
shorter); each sample is the object's cloud plus N(0, jitter^2) noise, with the map's values.
"""

from __future__ import annotations

import hashlib
import io
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from baselines.gendexgrasp.config import GenDexConfig
from baselines.gendexgrasp.contact_map import HandPoints, contact_values, sample_object
from ggn_bench.api import GGNError, HandModel, PairGrasps, atomic_write

CMAP_VERSION = "1"
HAND_SEED = 0
OBJECT_SEED = 0
GRASPS_PER_CALL = 8


def object_cloud(obj, cfg: GenDexConfig) -> tuple[Tensor, Tensor]:
    """The object's fixed training cloud and normals (``train_points``, seed ``OBJECT_SEED``)."""
    mesh = getattr(obj, "mesh", None)
    if mesh is None:
        raise GGNError(f"gendexgrasp: object {getattr(obj, 'name', '?')!r} has no mesh to sample 2048 points from")
    return sample_object(mesh, cfg.train_points, OBJECT_SEED)


def hand_points(hand: HandModel, cfg: GenDexConfig, seed: int) -> HandPoints:
    return HandPoints.sample(hand, seed, cfg.points_per_link, cfg.points_per_link_shadow,
                             cfg.barrett_palm_volume_samples)


def grasp_maps(hand: HandModel, hp: HandPoints, pair: PairGrasps, cloud: tuple[Tensor, Tensor],
               cfg: GenDexConfig) -> Tensor:
    """(m, N) float32 contact maps of a pair's grasps."""
    pts, nrm = cloud
    out = []
    with torch.no_grad():
        for s in range(0, len(pair.q), GRASPS_PER_CALL):
            root = hand.root_pose_from_palm(pair.palm_T[s:s + GRASPS_PER_CALL].to(torch.float64))
            h = hp.posed(pair.q[s:s + GRASPS_PER_CALL].to(torch.float64), root).float()
            out.append(contact_values(h, pts, nrm, cfg.cmap_gamma, cfg.cmap_sigmoid_scale))
    return torch.cat(out) if out else torch.empty(0, pts.shape[0])


def _pair_key(hand: HandModel, pair: PairGrasps, cloud: tuple[Tensor, Tensor], cfg: GenDexConfig) -> str:
    h = hashlib.sha256(f"{CMAP_VERSION}|{hand.spec.content_hash()}|{pair.object}|".encode())
    for k in ("train_points", "cmap_gamma", "cmap_sigmoid_scale", "points_per_link", "points_per_link_shadow",
              "barrett_palm_volume_samples"):
        h.update(f"{k}={getattr(cfg, k)}|".encode())
    for t in (pair.palm_T, pair.q, *cloud):
        h.update(np.ascontiguousarray(t.numpy()).tobytes())
    return h.hexdigest()[:16]


@dataclass
class MapSet:
    """Every training map: per (hand, object) pair, (m, N) values; clouds per object."""

    maps: dict[tuple[str, str], Tensor]
    clouds: dict[str, tuple[Tensor, Tensor]]
    seconds: float  # spent computing (not loading) maps
    computed: int  # grasps whose maps were computed now

    @property
    def num_grasps(self) -> int:
        return int(sum(len(v) for v in self.maps.values()))


def build_maps(pairs: Mapping[str, Sequence[PairGrasps]], objects: Mapping[str, object],
               hands: Mapping[str, HandModel], cfg: GenDexConfig, cache_dir: Path,
               deadline: float | None = None, progress: Callable[[str], None] | None = None) -> MapSet | None:
    """Load or compute the maps of every pair (cached in ``cache_dir``); ``None`` when
    ``deadline`` (a ``time.perf_counter()`` value) passed first (what was done stays cached)."""
    cache_dir = Path(cache_dir)
    clouds = {o: object_cloud(objects[o], cfg) for o in sorted({p.object for ps in pairs.values() for p in ps})}
    maps: dict[tuple[str, str], Tensor] = {}
    spent, computed = 0.0, 0
    for hname in sorted(pairs):
        hand, hp = hands[hname], None
        for pair in pairs[hname]:
            path = cache_dir / hname / f"{pair.object}-{_pair_key(hand, pair, clouds[pair.object], cfg)}.pt"
            if path.is_file():
                maps[(hname, pair.object)] = _load(path)
                continue
            if deadline is not None and time.perf_counter() > deadline:
                return None
            t0 = time.perf_counter()
            hp = hp or hand_points(hand, cfg, HAND_SEED)
            values = grasp_maps(hand, hp, pair, clouds[pair.object], cfg)
            buf = io.BytesIO()
            torch.save(values, buf)
            atomic_write(path, buf.getvalue())
            maps[(hname, pair.object)] = values
            spent += time.perf_counter() - t0
            computed += len(values)
            if progress:
                progress(f"contact maps: {hname} / {pair.object}: {len(values)} grasps "
                         f"({(time.perf_counter() - t0) / max(1, len(values)) * 1e3:.0f} ms per grasp)")
    return MapSet(maps, clouds, spent, computed)


def _load(path: Path) -> Tensor:
    try:
        t = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a damaged cache file
        raise GGNError(f"{path}: unreadable contact-map cache file ({type(exc).__name__}); delete it") from None
    if not isinstance(t, Tensor) or t.ndim != 2:
        raise GGNError(f"{path}: not a contact-map cache file (expected an (m, N) tensor); delete it")
    return t


class CMapBatches:
    """Batches over the maps of some pairs, in upstream's order: a shuffled pass per epoch."""

    def __init__(self, maps: MapSet, keys: Sequence[tuple[str, str]], jitter_std: float) -> None:
        self.maps = maps
        self.jitter_std = float(jitter_std)
        self.items = [(k, i) for k in sorted(keys) for i in range(len(maps.maps[k]))]

    def __len__(self) -> int:
        return len(self.items)

    def num_batches(self, batch: int) -> int:
        return -(-len(self.items) // batch)

    def order(self, gen: torch.Generator) -> Tensor:
        return torch.randperm(len(self.items), generator=gen)

    def batch(self, index: Tensor, gen: torch.Generator) -> tuple[Tensor, list[str]]:
        """(B, N, 4) = jittered cloud + values, and the objects' names."""
        rows, names = [], []
        for i in index.tolist():
            (hand, obj), g = self.items[i]
            pts = self.maps.clouds[obj][0]
            noisy = pts + torch.randn(pts.shape, generator=gen) * self.jitter_std
            rows.append(torch.cat([noisy, self.maps.maps[(hand, obj)][g].unsqueeze(1)], dim=1))
            names.append(obj)
        return torch.stack(rows), names
