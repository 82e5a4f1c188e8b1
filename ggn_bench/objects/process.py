"""The processing pipeline: load -> validate -> clean -> centre -> CoACD -> point cloud -> mass.

Each step is a plain function of a mesh and a frozen parameter dataclass; the parameters of
every step (not the preset's name) go into the cache key, so changing any of them, or
``PIPELINE_VERSION`` when a step's code changes meaning, builds a new cache entry.

Object frame: the source mesh, multiplied by ``scale`` when one is given, translated so that
the centre of its axis-aligned bounding box is the origin; axes are those of the source (GSO and
CMapDataset: z up). ``offset`` records the translation: p_object = scale * p_source + offset.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import trimesh

from ggn_bench.errors import ObjectError

PIPELINE_VERSION = "1"

# Thinner than this across its thinnest direction (or, when closed, on average: 2 V / A), a mesh
# is a sheet with no volume, so no mass to simulate (CoACD would thicken it to its voxel size and
# invent one). 10 um: above the rounding noise of mesh files, far below any real object. Not a
# parameter of the cache key: it only rejects, it never changes an accepted object.
MIN_THICKNESS_M = 1e-5

# An open (not watertight) mesh whose convex parts enclose less than this share of its convex
# hull is a shell: CoACD thickened the open surface to its voxel size, so the body's mass is
# CoACD's, not the object's (an open box, one face off: 0.2). The open scans of the shipped sets
# are closed enough for CoACD to fill them: 0.55 to 1.25 of their hull.
MIN_OPEN_FILL = 1 / 3

# Unit factors to metres tried, in this order, to suggest a --scale for an implausibly sized mesh.
UNIT_SCALES = ((0.001, "millimetres"), (0.01, "centimetres"), (0.0254, "inches"))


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


class ExtentError(ObjectError):
    """A mesh whose largest extent is outside the plausible range (often a unit mistake).

    ``problem`` is the bare statement; the message adds a generic hint. ``build.ensure_built``
    replaces the hint by the exact commands for the kind of source (see ``build.extent_message``).
    """

    def __init__(self, where: str, size: float, params: ValidateParams) -> None:
        self.where, self.size = where, size
        self.too_large = size > params.max_extent_m
        self.suggested = suggest_scale(size, params)
        self.problem = (
            f"{where}: largest extent is {size:.3g} m, outside {params.min_extent_m * 100:g} cm to "
            f"{params.max_extent_m * 100:g} cm"
        )
        hint = (
            f" ({self.suggested[1]}? pass --scale {self.suggested[0]:g})" if self.suggested else ""
        )
        super().__init__(
            f"{self.problem}{hint}; pass --scale S (the factor from the file's units to metres) to "
            f"state the units explicitly"
        )


def suggest_scale(size: float, params: ValidateParams) -> tuple[float, str] | None:
    """The first unit of ``UNIT_SCALES`` that makes a too-large mesh a plausible size, if any."""
    if size <= params.max_extent_m:
        return None
    for factor, unit in UNIT_SCALES:
        if params.min_extent_m <= size * factor <= params.max_extent_m:
            return factor, unit
    return None


# --- steps -------------------------------------------------------------------------------


def validate(mesh: trimesh.Trimesh, where: str, params: ValidateParams) -> trimesh.Trimesh:
    """Reject empty, non-finite or implausibly sized meshes; apply an explicit scale."""
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise ObjectError(f"{where}: mesh is empty (no triangles)")
    if not np.isfinite(mesh.vertices).all():
        raise ObjectError(f"{where}: mesh has non-finite (NaN or infinite) vertex coordinates")
    if params.scale is not None:
        if not (params.scale > 0 and math.isfinite(params.scale)):
            raise ObjectError(f"{where}: scale must be a positive number, got {params.scale}")
        return trimesh.Trimesh(mesh.vertices * params.scale, mesh.faces, process=False)
    size = float(mesh.extents.max())
    if not params.min_extent_m <= size <= params.max_extent_m:
        raise ExtentError(where, size, params)
    return mesh


def thickness(vertices: np.ndarray) -> float:
    """Extent of the vertices along their least principal axis (0 for any flat mesh, tilted too)."""
    v = np.asarray(vertices, dtype=np.float64)
    v = v - v.mean(axis=0)
    axis = np.linalg.eigh(v.T @ v)[1][:, 0]  # eigenvector of the smallest eigenvalue
    proj = v @ axis
    return float(proj.max() - proj.min())


def check_volume(
    mesh: trimesh.Trimesh,
    where: str,
    *,
    watertight: bool | None = None,
    volume: float | None = None,
) -> None:
    """Reject a mesh with no volume: a flat sheet, or a closed surface that encloses (almost) none.

    A sheet has no mass to simulate; without this, CoACD thickens it to its voxel size and the
    body gets an invented mass. An open but not flat surface cannot be told from a scan with
    holes (some bench40 meshes are open), so it is accepted. ``watertight`` and ``volume`` may
    come from a cache entry's metadata instead of being recomputed.
    """
    extents = " x ".join(f"{e * 100:.3g}" for e in mesh.extents)
    flat = thickness(mesh.vertices)
    if flat < MIN_THICKNESS_M:
        raise ObjectError(
            f"{where}: mesh has no volume: it is flat (zero thickness: {flat * 1e3:.2g} mm across, "
            f"extents {extents} cm), so there is no mass to simulate; model the object as a "
            f"closed solid with a thickness"
        )
    watertight = mesh.is_watertight if watertight is None else watertight
    if watertight:
        volume = abs(float(mesh.volume)) if volume is None else abs(volume)
        area = float(mesh.area)
        if area > 0 and 2 * volume / area < MIN_THICKNESS_M:
            raise ObjectError(
                f"{where}: mesh has no volume: it is closed but encloses {volume * 1e6:.2g} cm^3 "
                f"for {area * 1e4:.3g} cm^2 of surface (mean thickness {2e3 * volume / area:.2g} mm, "
                f"a collapsed or double-sided sheet), so there is no mass to simulate; model the "
                f"object as a closed solid with a thickness"
            )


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


def mass_properties(parts: list[trimesh.Trimesh], where: str = "mesh") -> MassProperties:
    """Mass properties of the union of convex parts, as the simulator builds the body from them."""
    with np.errstate(invalid="ignore", divide="ignore"):  # zero volume: checked just below
        props = trimesh.util.concatenate(
            parts
        ).mass_properties  # density 1; overlaps count twice, as in PhysX
    volume = float(props.volume)
    if not (volume > 0 and np.isfinite(props.center_mass).all()):
        raise ObjectError(
            f"{where}: the convex parts have no volume ({volume:.3g} m^3), so there is no mass "
            f"to simulate; model the object as a closed solid with a thickness"
        )
    return MassProperties(volume, np.asarray(props.center_mass), np.asarray(props.inertia))


def open_shell_warning(where: str, watertight: bool, parts: list[trimesh.Trimesh], volume: float) -> str | None:
    """What to tell the user about an open mesh that CoACD made a shell of (see
    :data:`MIN_OPEN_FILL`), else None. The mass stays the parts' (the simulator's body is the
    parts, as in the reference protocol); the warning says that it is not the object's."""
    if watertight or not parts:
        return None
    hull = float(trimesh.convex.convex_hull(np.concatenate([p.vertices for p in parts])).volume)
    if not volume < MIN_OPEN_FILL * hull:
        return None
    return (f"{where}: the mesh is open (not watertight) and its convex parts enclose {volume * 1e6:.3g} cm^3, "
            f"{hull / volume:.1f}x less than their convex hull ({hull * 1e6:.3g} cm^3): CoACD made a shell of the "
            f"open surface, so the simulated mass is set by CoACD's voxel size, not by the object; close the "
            f"mesh (fill its holes) to simulate a solid (docs/objects.md, mass properties)")


def run(raw: trimesh.Trimesh, where: str, params: PipelineParams) -> ProcessedObject:
    """The whole pipeline on a raw mesh as read from its source."""
    mesh = clean(validate(raw, where, params.validate), where)
    check_volume(mesh, where)
    mesh, offset = centre(mesh)
    parts = decompose(mesh, params.coacd, where)
    return ProcessedObject(
        mesh, offset, parts, sample_points(mesh, params.points), mass_properties(parts, where)
    )
