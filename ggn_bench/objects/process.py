"""The processing pipeline: load -> validate -> clean -> centre -> CoACD -> point cloud -> mass.

Each step is a plain function of a mesh and a frozen parameter dataclass; the parameters of
every step (not the preset's name) go into the cache key, so changing any of them, or
``PIPELINE_VERSION`` when a step's code changes meaning, builds a new cache entry.

Object frame: the source mesh, multiplied by ``scale`` when one is given, translated so that
the centre of its axis-aligned bounding box is the origin; axes are those of the source (GSO and
CMapDataset: z up). ``offset`` records the translation: p_object = scale * p_source + offset.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import trimesh

from ggn_bench.errors import ObjectError

PIPELINE_VERSION = "1"


@dataclass(frozen=True)
class ValidateParams:
    """Guards against unit mistakes: a grasp benchmark's objects are 1 cm to 50 cm across."""

    min_extent_m: float = 0.01
    max_extent_m: float = 0.5
    scale: float | None = None  # an explicit scale is the user's statement of units: no size check


@dataclass(frozen=True)
class CoacdParams:
    """Arguments of ``coacd.run_coacd``; the defaults are CoACD's own (the ``paper`` preset)."""

    threshold: float = 0.05
    max_convex_hull: int = -1
    preprocess_mode: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    pca: bool = False
    merge: bool = True
    decimate: bool = False
    max_ch_vertex: int = 256
    extrude: bool = False
    extrude_margin: float = 0.01
    apx_mode: str = "ch"
    seed: int = 0


PRESETS: dict[str, CoacdParams] = {
    # A few seconds per object: coarser concavity threshold, a capped part count, shallower search.
    "fast": CoacdParams(
        threshold=0.1,
        max_convex_hull=16,
        preprocess_resolution=30,
        resolution=1000,
        mcts_nodes=8,
        mcts_iterations=20,
        mcts_max_depth=2,
    ),
    "paper": CoacdParams(),
}


def coacd_preset(name: str) -> CoacdParams:
    try:
        return PRESETS[name]
    except KeyError:
        raise ObjectError(f"unknown CoACD preset '{name}' (known: {', '.join(PRESETS)})") from None


@dataclass(frozen=True)
class PointParams:
    """Surface point cloud: farthest-point subset of ``count * oversample`` seeded area samples."""

    count: int = 1024
    oversample: int = 20
    curvature_radius_m: float = 0.005
    seed: int = 0


@dataclass(frozen=True)
class PipelineParams:
    """Everything that determines a processed object besides its source bytes."""

    validate: ValidateParams = field(default_factory=ValidateParams)
    coacd: CoacdParams = field(default_factory=CoacdParams)
    points: PointParams = field(default_factory=PointParams)

    @classmethod
    def preset(
        cls, name: str = "fast", *, scale: float | None = None, num_points: int = 1024
    ) -> PipelineParams:
        return cls(ValidateParams(scale=scale), coacd_preset(name), PointParams(count=num_points))

    def to_dict(self) -> dict[str, Any]:
        return {"pipeline_version": PIPELINE_VERSION, **asdict(self)}


@dataclass(frozen=True)
class SurfacePoints:
    points: np.ndarray  # (n, 3) float32, on the surface, object frame
    normals: np.ndarray  # (n, 3) float32, unit, outward
    curvature: np.ndarray  # (n,) float32, mean curvature in 1/m (positive on convex regions)


@dataclass(frozen=True)
class MassProperties:
    """At unit density; mass and inertia scale linearly with the density chosen at load time."""

    volume: float  # m^3
    center_of_mass: np.ndarray  # (3,) object frame
    inertia_per_density: np.ndarray  # (3, 3) about the centre of mass, object axes


@dataclass(frozen=True)
class ProcessedObject:
    mesh: trimesh.Trimesh
    offset: np.ndarray
    parts: list[trimesh.Trimesh]
    points: SurfacePoints
    mass: MassProperties


# --- steps -------------------------------------------------------------------------------


def validate(mesh: trimesh.Trimesh, where: str, params: ValidateParams) -> trimesh.Trimesh:
    """Reject empty, non-finite or implausibly sized meshes; apply an explicit scale."""
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise ObjectError(f"{where}: mesh is empty (no triangles)")
    if not np.isfinite(mesh.vertices).all():
        raise ObjectError(f"{where}: mesh has non-finite (NaN or infinite) vertex coordinates")
    if params.scale is not None:
        if not params.scale > 0:
            raise ObjectError(f"{where}: scale must be positive, got {params.scale}")
        return trimesh.Trimesh(mesh.vertices * params.scale, mesh.faces, process=False)
    size = float(mesh.extents.max())
    if not params.min_extent_m <= size <= params.max_extent_m:
        hint = " (millimetres? pass --scale 0.001)" if size > params.max_extent_m else ""
        raise ObjectError(
            f"{where}: largest extent is {size:.3g} m, outside {params.min_extent_m * 100:g} cm to "
            f"{params.max_extent_m * 100:g} cm{hint}; pass --scale to state the units explicitly"
        )
    return mesh


def clean(mesh: trimesh.Trimesh, where: str) -> trimesh.Trimesh:
    """Merge duplicate vertices (ignoring UV seams), drop degenerate faces, fix winding and normals."""
    mesh = trimesh.Trimesh(
        mesh.vertices, mesh.faces, process=False
    )  # geometry only: merges across seams
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise ObjectError(f"{where}: no triangles left after removing degenerate faces")
    trimesh.repair.fix_normals(mesh, multibody=True)
    return mesh


def centre(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Move the bounding-box centre to the origin (see the module docstring for the frame)."""
    offset = 0.0 - mesh.bounds.mean(axis=0)  # 0.0 - x: no negative zeros in metadata
    mesh = mesh.copy()
    mesh.apply_translation(offset)
    return mesh, offset


def decompose(
    mesh: trimesh.Trimesh, params: CoacdParams, where: str = "mesh"
) -> list[trimesh.Trimesh]:
    """CoACD approximate convex decomposition; each part re-hulled so it is a closed convex mesh."""
    import coacd  # imported late: workers set their thread count first

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)), **asdict(params)
    )
    if not parts:
        raise ObjectError(f"{where}: CoACD returned no convex parts")
    return [trimesh.Trimesh(v, f, process=False).convex_hull for v, f in parts]


def farthest_point_sampling(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` points chosen greedily to be far from those already chosen."""
    chosen = np.empty(min(count, len(points)), dtype=np.int64)
    chosen[0] = 0
    dist = np.linalg.norm(points - points[0], axis=1)
    for i in range(1, len(chosen)):
        chosen[i] = int(np.argmax(dist))
        np.minimum(dist, np.linalg.norm(points - points[chosen[i]], axis=1), out=dist)
    return chosen


def sample_points(mesh: trimesh.Trimesh, params: PointParams) -> SurfacePoints:
    """Evenly spread surface points with face normals and a ball-based mean-curvature estimate."""
    dense, face_index = trimesh.sample.sample_surface(
        mesh, params.count * params.oversample, seed=params.seed
    )
    keep = farthest_point_sampling(dense, params.count)
    points, normals = dense[keep], mesh.face_normals[face_index[keep]]
    r = params.curvature_radius_m
    curvature = trimesh.curvature.discrete_mean_curvature_measure(mesh, points, r) / (np.pi * r * r)
    return SurfacePoints(
        points.astype(np.float32), normals.astype(np.float32), curvature.astype(np.float32)
    )


def mass_properties(parts: list[trimesh.Trimesh]) -> MassProperties:
    """Mass properties of the union of convex parts, as the simulator builds the body from them."""
    props = trimesh.util.concatenate(
        parts
    ).mass_properties  # density 1; overlaps count twice, as in PhysX
    return MassProperties(
        float(props.volume), np.asarray(props.center_mass), np.asarray(props.inertia)
    )


def run(raw: trimesh.Trimesh, where: str, params: PipelineParams) -> ProcessedObject:
    """The whole pipeline on a raw mesh as read from its source."""
    mesh = clean(validate(raw, where, params.validate), where)
    mesh, offset = centre(mesh)
    parts = decompose(mesh, params.coacd, where)
    return ProcessedObject(
        mesh, offset, parts, sample_points(mesh, params.points), mass_properties(parts)
    )
