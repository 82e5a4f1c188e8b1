"""``ObjectAsset``: a processed object as generators and the simulator use it."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ggn_bench.errors import warn_once
from ggn_bench.objects import cache
from ggn_bench.objects.build import ensure_built
from ggn_bench.objects.config import ObjectDirs
from ggn_bench.objects.process import PipelineParams, check_volume, open_shell_warning
from ggn_bench.objects.sources import resolve_source
from ggn_bench.ranges import Range

DEFAULT_DENSITY = 500.0  # kg/m^3, the DRO-Grasp protocol's object density
DENSITY = Range(0, low_open=True, unit="kg/m^3")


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

    @cached_property
    def mass_warning(self) -> str | None:
        """Why ``mass`` is not the object's, when CoACD made a shell of an open mesh
        (:func:`~ggn_bench.objects.process.open_shell_warning`); None otherwise."""
        watertight = bool(self.meta.get("mesh", {}).get("watertight", True))
        return open_shell_warning(self.source, watertight, self.convex_parts, self.volume)

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) kg m^2 about the centre of mass, object axes."""
        return self.density * self.inertia_per_density

    @property
    def scale(self) -> float | None:
        """The ``scale`` it was built with (a mesh file's units), or None when in metres."""
        return self.meta.get("params", {}).get("validate", {}).get("scale")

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


def object_args(preset: str, scale: float | None, obj_name: str) -> dict[str, Any]:
    """Keyword arguments of ``load_object`` for one object of a run: the preset, and the
    run's ``--scale`` for mesh files (registered objects are in metres already)."""
    from ggn_bench.objects.sources import is_mesh_path

    args: dict[str, Any] = {"preset": preset}
    if scale is not None and is_mesh_path(obj_name):
        args["scale"] = scale
    return args


def load_object(
    name: str,
    preset: str = "fast",
    *,
    density: float = DEFAULT_DENSITY,
    scale: float | None = None,
    num_points: int = 1024,
    data: ObjectDirs | None = None,
) -> ObjectAsset:
    """The processed object ``name``, built and cached on first use (see ``sources`` for names).

    ``scale`` (mesh files given by path only) multiplies the file's coordinates to give metres,
    e.g. 0.001 for millimetres, and skips the size check; it is part of the cache key and the
    asset hash, so a scaled and an unscaled build of one file are different objects, and a load
    without ``scale`` never picks up an entry built with one (the size error names that scale).
    """
    DENSITY.check("density", density)
    params = PipelineParams.preset(preset, scale=scale, num_points=num_points)
    source = resolve_source(name, data)
    result = ensure_built(source, params)
    asset = ObjectAsset.from_cache(result.cache_path, density)
    if asset.name != source.name:
        # the cache is keyed by content: two files with the same bytes share an entry, whose
        # meta.json names whichever was built first; the asset is the one asked for
        asset = replace(asset, name=source.name, source=source.location)
    if result.status == "cached":  # an entry written before sheets were rejected
        mesh = asset.meta.get("mesh", {})
        check_volume(
            asset.mesh,
            asset.source,
            watertight=mesh.get("watertight"),
            volume=mesh.get("volume_m3"),
        )
    if asset.mass_warning:
        warn_once(asset.mass_warning)
    return asset
