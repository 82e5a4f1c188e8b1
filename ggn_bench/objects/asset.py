"""``ObjectAsset``: a processed object as generators and the simulator use it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ggn_bench.objects import cache
from ggn_bench.objects.build import ensure_built
from ggn_bench.objects.config import DataDirs
from ggn_bench.objects.process import PipelineParams
from ggn_bench.objects.sources import resolve_source

DEFAULT_DENSITY = 500.0  # kg/m^3, the DRO-Grasp protocol's object density


@dataclass(frozen=True, eq=False)
class ObjectAsset:
    """A cached, processed object in its object frame (meters; see ``process`` for the frame)."""

    name: str
    source: str  # where the mesh came from (path, archive member or procedural call)
    asset_hash: str  # cache key: source bytes + all parameters + pipeline and CoACD versions
    cache_path: Path
    mesh: trimesh.Trimesh = field(repr=False)
    convex_parts: list[trimesh.Trimesh] = field(repr=False)
    points: np.ndarray = field(repr=False)  # (n, 3) float32
    normals: np.ndarray = field(repr=False)  # (n, 3) float32, outward
    curvature: np.ndarray = field(repr=False)  # (n,) float32, mean curvature in 1/m
    density: float
    volume: float  # of the convex parts, m^3
    center_of_mass: np.ndarray  # (3,)
    inertia_per_density: np.ndarray = field(repr=False)  # (3, 3) about the centre of mass
    meta: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def mass(self) -> float:
        """kg, from the convex parts at ``density`` (what the simulator's body gets)."""
        return self.density * self.volume

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) kg m^2 about the centre of mass, object axes."""
        return self.density * self.inertia_per_density

    @property
    def offset(self) -> np.ndarray:
        """Translation from the (scaled) source frame to the object frame."""
        return np.asarray(self.meta["mesh"]["offset_m"])

    @classmethod
    def from_cache(cls, path: Path, density: float = DEFAULT_DENSITY) -> ObjectAsset:
        meta, a = cache.read_entry(path)
        splits = np.cumsum(a["parts/vertex_counts"])[:-1], np.cumsum(a["parts/face_counts"])[:-1]
        parts = [
            trimesh.Trimesh(v, f, process=False)
            for v, f in zip(
                np.split(a["parts/vertices"], splits[0]),
                np.split(a["parts/faces"], splits[1]),
                strict=True,
            )
        ]
        mass = meta["mass"]
        return cls(
            name=meta["name"],
            source=meta["source"]["location"],
            asset_hash=meta["asset_hash"],
            cache_path=path,
            mesh=trimesh.Trimesh(a["mesh/vertices"], a["mesh/faces"], process=False),
            convex_parts=parts,
            points=a["points/points"],
            normals=a["points/normals"],
            curvature=a["points/curvature"],
            density=float(density),
            volume=float(mass["volume_m3"]),
            center_of_mass=np.asarray(mass["center_of_mass_m"]),
            inertia_per_density=np.asarray(mass["inertia_per_density"]),
            meta=meta,
        )


def load_object(
    name: str,
    preset: str = "fast",
    *,
    density: float = DEFAULT_DENSITY,
    scale: float | None = None,
    num_points: int = 1024,
    data: DataDirs | None = None,
) -> ObjectAsset:
    """The processed object ``name``, built and cached on first use (see ``sources`` for names)."""
    params = PipelineParams.preset(preset, scale=scale, num_points=num_points)
    result = ensure_built(resolve_source(name, data), params)
    return ObjectAsset.from_cache(result.cache_path, density)
