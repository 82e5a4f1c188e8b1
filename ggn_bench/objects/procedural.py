"""Procedural object shapes: parametric families whose meshes are identical on every machine.

Each family is a function of a few real-world dimensions (meters) that returns a watertight
mesh; ``generate`` canonicalises the result (vertices rounded to 1 µm, sorted) so the bytes and
hashes do not depend on the order in which a boolean engine emits triangles. Families also
know how to draw random parameters, which is how the training set ``proc-train`` differs from
the fixed parameters of the ``proc40`` manifest.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
from trimesh import creation, transformations

from ggn_bench.errors import ObjectError

SECTIONS = 64  # angular resolution of lathe shapes and cylinders
ROUND_M = 1e-6  # canonical vertex grid: 1 µm


@dataclass(frozen=True)
class Family:
    """A parametric shape: ``build(**params)`` and a sampler of training parameters."""

    name: str
    build: Callable[..., trimesh.Trimesh]
    sample: Callable[[np.random.Generator], dict[str, Any]]


FAMILIES: dict[str, Family] = {}


def family(sample: Callable[[np.random.Generator], dict[str, Any]]):
    """Register the decorated builder under its function name."""

    def register(build: Callable[..., trimesh.Trimesh]) -> Callable[..., trimesh.Trimesh]:
        FAMILIES[build.__name__] = Family(build.__name__, build, sample)
        return build

    return register


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A uniform draw rounded to 0.1 mm, so sampled parameters print and hash cleanly."""
    return round(float(rng.uniform(lo, hi)), 4)


def _translated(mesh: trimesh.Trimesh, xyz: Sequence[float]) -> trimesh.Trimesh:
    mesh.apply_translation(xyz)
    return mesh


def _union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(meshes), engine="manifold")


def _lathe(profile: Sequence[Sequence[float]]) -> trimesh.Trimesh:
    """Revolve an (r, z) outline that starts and ends on the axis into a closed solid."""
    return creation.revolve(np.asarray(profile, dtype=np.float64), sections=SECTIONS)


def _arc(n: int, fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], t0=0.0, t1=1.0):
    t = np.linspace(t0, t1, n)
    r, z = fn(t)
    return list(zip(r.tolist(), z.tolist(), strict=True))


# --- primitives --------------------------------------------------------------------------


@family(lambda g: {"extents": [_u(g, 0.03, 0.16), _u(g, 0.03, 0.16), _u(g, 0.02, 0.12)]})
def box(extents: Sequence[float]) -> trimesh.Trimesh:
    return creation.box(extents=extents)


@family(lambda g: {"radius": _u(g, 0.012, 0.05), "height": _u(g, 0.03, 0.19)})
def cylinder(radius: float, height: float) -> trimesh.Trimesh:
    return creation.cylinder(radius=radius, height=height, sections=SECTIONS)


@family(lambda g: {"radius": _u(g, 0.015, 0.075)})
def sphere(radius: float) -> trimesh.Trimesh:
    return creation.icosphere(subdivisions=4, radius=radius)


@family(lambda g: {"base": _u(g, 0.04, 0.15), "height": _u(g, 0.03, 0.15)})
def pyramid(base: float, height: float) -> trimesh.Trimesh:
    b = base / 2
    v = [[-b, -b, 0], [b, -b, 0], [b, b, 0], [-b, b, 0], [0, 0, height]]
    f = [[0, 2, 1], [0, 3, 2], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    return trimesh.Trimesh(v, f)


@family(lambda g: {"major_radius": _u(g, 0.02, 0.06), "minor_radius": _u(g, 0.006, 0.018)})
def torus(major_radius: float, minor_radius: float) -> trimesh.Trimesh:
    return creation.torus(major_radius, minor_radius, major_sections=SECTIONS, minor_sections=24)


@family(lambda g: {"radius": _u(g, 0.02, 0.06), "height": _u(g, 0.04, 0.16)})
def cone(radius: float, height: float) -> trimesh.Trimesh:
    return creation.cone(radius=radius, height=height, sections=SECTIONS)


@family(lambda g: {"radius": _u(g, 0.012, 0.04), "length": _u(g, 0.04, 0.12)})
def capsule(radius: float, length: float) -> trimesh.Trimesh:
    """``length`` is that of the cylindrical part; the caps add one radius each."""
    return creation.capsule(height=length, radius=radius, count=[SECTIONS, SECTIONS // 2])


@family(
    lambda g: {
        "radius": _u(g, 0.015, 0.05),
        "height": _u(g, 0.03, 0.15),
        "sides": int(g.integers(3, 9)),
    }
)
def prism(radius: float, height: float, sides: int) -> trimesh.Trimesh:
    return creation.cylinder(radius=radius, height=height, sections=int(sides))


@family(
    lambda g: {"length": _u(g, 0.05, 0.16), "width": _u(g, 0.03, 0.1), "height": _u(g, 0.02, 0.08)}
)
def wedge(length: float, width: float, height: float) -> trimesh.Trimesh:
    y = width / 2
    pts = [[0, -y, 0], [length, -y, 0], [0, -y, height], [0, y, 0], [length, y, 0], [0, y, height]]
    return trimesh.convex.convex_hull(pts)


# --- lathe shapes ------------------------------------------------------------------------


def _mug_sample(g):
    return {"radius": _u(g, 0.03, 0.05), "height": _u(g, 0.07, 0.12), "wall": _u(g, 0.003, 0.006)}


@family(_mug_sample)
def mug(radius: float, height: float, wall: float) -> trimesh.Trimesh:
    """An open cup with a torus-segment handle fused to its side."""
    body = _lathe(
        [
            (0, 0),
            (radius, 0),
            (radius, height),
            (radius - wall, height),
            (radius - wall, 2 * wall),
            (0, 2 * wall),
        ]
    )
    handle = creation.torus(0.3 * height, 1.3 * wall, major_sections=SECTIONS, minor_sections=16)
    handle.apply_transform(transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([radius, 0, height / 2])
    inside = _translated(
        creation.cylinder(radius - wall / 2, height, sections=SECTIONS), [0, 0, height / 2]
    )
    return _union(body, trimesh.boolean.difference([handle, inside], engine="manifold"))


@family(
    lambda g: {
        "radius": _u(g, 0.05, 0.095),
        "height": _u(g, 0.035, 0.08),
        "wall": _u(g, 0.003, 0.006),
    }
)
def bowl(radius: float, height: float, wall: float) -> trimesh.Trimesh:
    foot = 0.45 * radius
    inner = radius - wall
    outer = _arc(16, lambda s: (foot + (radius - foot) * s, height * s**2))
    inside = _arc(16, lambda s: (inner * s, wall + (height - wall) * s**2), 1.0, 0.0)
    return _lathe([(0, 0), *outer, (inner, height), *inside])


@family(
    lambda g: {
        "radius": _u(g, 0.02, 0.045),
        "height": _u(g, 0.12, 0.2),
        "neck_radius": _u(g, 0.009, 0.016),
    }
)
def bottle(radius: float, height: float, neck_radius: float) -> trimesh.Trimesh:
    body, neck = 0.6 * height, 0.85 * height
    shoulder = _arc(
        12,
        lambda s: (
            neck_radius + (radius - neck_radius) * np.cos(s * np.pi / 2),
            body + (neck - body) * np.sin(s * np.pi / 2),
        ),
    )
    cap = neck_radius * 1.15
    return _lathe(
        [
            (0, 0),
            (radius, 0),
            *shoulder,
            (neck_radius, 0.93 * height),
            (cap, 0.93 * height),
            (cap, height),
            (0, height),
        ]
    )


@family(
    lambda g: {"radius": _u(g, 0.03, 0.05), "height": _u(g, 0.13, 0.2), "wall": _u(g, 0.002, 0.004)}
)
def wine_glass(radius: float, height: float, wall: float) -> trimesh.Trimesh:
    foot, stem, stem_top = 0.9 * radius, 0.12 * radius, 0.45 * height
    cup = height - stem_top
    outer = _arc(
        16,
        lambda t: (stem + (radius - stem) * np.sin(t), stem_top + cup * (1 - np.cos(t))),
        0,
        np.pi / 2,
    )
    bottom = stem_top + 2 * wall
    inner = _arc(
        16,
        lambda t: ((radius - wall) * np.sin(t), bottom + (height - bottom) * (1 - np.cos(t))),
        np.pi / 2,
        0,
    )
    return _lathe(
        [(0, 0), (foot, 0), (foot, wall), (stem, 3 * wall), *outer, (radius - wall, height), *inner]
    )


@family(
    lambda g: {
        "radius": _u(g, 0.025, 0.045),
        "base_radius": _u(g, 0.011, 0.016),
        "base_height": _u(g, 0.02, 0.035),
    }
)
def light_bulb(radius: float, base_radius: float, base_height: float) -> trimesh.Trimesh:
    """Glass sphere on a neck and a threaded base (thread as rings of alternating radius)."""
    threads = [
        (base_radius * (0.94 if i % 2 else 1.0), base_height * (0.15 + 0.85 * i / 7))
        for i in range(8)
    ]
    rise = np.sqrt(radius**2 - base_radius**2)
    centre = base_height + 0.4 * radius + rise
    bulb = _arc(
        24,
        lambda t: (radius * np.cos(t), centre + radius * np.sin(t)),
        -np.arcsin(rise / radius),
        np.pi / 2,
    )
    return _lathe([(0, 0), (0.6 * base_radius, 0), *threads, *bulb[:-1], (0, centre + radius)])


@family(
    lambda g: {"radius": _u(g, 0.035, 0.06), "height": _u(g, 0.1, 0.2), "wall": _u(g, 0.003, 0.006)}
)
def vase(radius: float, height: float, wall: float) -> trimesh.Trimesh:
    """A belly, a waist and a flared lip; hollow with a thick bottom."""

    def r(s):
        return radius * (0.62 + 0.33 * np.sin(2 * np.pi * (0.85 * s - 0.05)) + 0.3 * s**4)

    outer = _arc(24, lambda s: (r(s), height * s))
    inner = _arc(24, lambda s: (r(s) - wall, 3 * wall + (height - 3 * wall) * s), 1.0, 0.0)
    return _lathe([(0, 0), *outer, *inner, (0, 3 * wall)])


@family(
    lambda g: {
        "radius": _u(g, 0.012, 0.02),
        "length": _u(g, 0.1, 0.19),
        "head_radius": _u(g, 0.02, 0.03),
    }
)
def flashlight(radius: float, length: float, head_radius: float) -> trimesh.Trimesh:
    body, taper = 0.7 * length, 0.8 * length
    return _lathe(
        [
            (0, 0),
            (radius, 0),
            (radius, body),
            (head_radius, taper),
            (head_radius, length),
            (0, length),
        ]
    )


# --- extrusions and compounds ------------------------------------------------------------


@family(
    lambda g: {
        "length": _u(g, 0.12, 0.19),
        "handle_radius": _u(g, 0.01, 0.016),
        "head_length": _u(g, 0.07, 0.12),
    }
)
def hammer(length: float, handle_radius: float, head_length: float) -> trimesh.Trimesh:
    """A cylindrical handle with a box head across its top end."""
    head = 2.2 * handle_radius
    handle = creation.cylinder(handle_radius, length - head / 2, sections=SECTIONS)
    handle.apply_translation([0, 0, (length - head / 2) / 2])
    return _union(
        handle, _translated(creation.box([head_length, head, head]), [0, 0, length - head / 2])
    )


@family(
    lambda g: {
        "width": _u(g, 0.05, 0.085),
        "length": _u(g, 0.1, 0.17),
        "thickness": _u(g, 0.007, 0.012),
    }
)
def phone(width: float, length: float, thickness: float) -> trimesh.Trimesh:
    """A slab with rounded corners (the hull of four corner circles at two heights)."""
    c = 0.12 * width
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    circle = np.stack([c * np.cos(t), c * np.sin(t)], axis=1)
    corners = [(sx * (width / 2 - c), sy * (length / 2 - c)) for sx in (-1, 1) for sy in (-1, 1)]
    ring = np.concatenate([circle + xy for xy in corners])
    pts = np.concatenate(
        [np.c_[ring, np.full(len(ring), z)] for z in (-thickness / 2, thickness / 2)]
    )
    return trimesh.convex.convex_hull(pts)


def _bars_sample(g):
    return {
        "length": _u(g, 0.08, 0.18),
        "height": _u(g, 0.04, 0.12),
        "width": _u(g, 0.02, 0.05),
        "thickness": _u(g, 0.01, 0.025),
    }


@family(_bars_sample)
def l_shape(length: float, height: float, width: float, thickness: float) -> trimesh.Trimesh:
    """A horizontal bar with an upright at one end (stapler-like)."""
    base = _translated(creation.box([length, width, thickness]), [0, 0, thickness / 2])
    upright = _translated(
        creation.box([thickness, width, height]), [(thickness - length) / 2, 0, height / 2]
    )
    return _union(base, upright)


@family(_bars_sample)
def t_shape(length: float, height: float, width: float, thickness: float) -> trimesh.Trimesh:
    """A bar on top of a centred stem."""
    top = _translated(creation.box([length, width, thickness]), [0, 0, height - thickness / 2])
    stem = _translated(
        creation.box([thickness, width, height - thickness / 2]),
        [0, 0, (height - thickness / 2) / 2],
    )
    return _union(top, stem)


@family(
    lambda g: {
        "length": _u(g, 0.06, 0.18),
        "width": _u(g, 0.015, 0.04),
        "thickness": _u(g, 0.01, 0.03),
    }
)
def cross(length: float, width: float, thickness: float) -> trimesh.Trimesh:
    """Two crossing bars (a plus sign)."""
    return _union(
        creation.box([length, width, thickness]), creation.box([width, length, thickness])
    )


@family(
    lambda g: {
        "length": _u(g, 0.08, 0.14),
        "bar_radius": _u(g, 0.007, 0.014),
        "ball_radius": _u(g, 0.018, 0.03),
    }
)
def dumbbell(length: float, bar_radius: float, ball_radius: float) -> trimesh.Trimesh:
    """A bar with a ball at each end; ``length`` is between the ball centres."""
    bar = creation.cylinder(bar_radius, length, sections=SECTIONS)
    bar.apply_transform(transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    balls = [
        _translated(creation.icosphere(3, ball_radius), [s * length / 2, 0, 0]) for s in (-1, 1)
    ]
    return _union(bar, *balls)


# --- organic -----------------------------------------------------------------------------


def _blob_sample(g):
    return {
        "radius": _u(g, 0.02, 0.07),
        "amplitude": _u(g, 0.1, 0.35),
        "waves": int(g.integers(2, 7)),
        "stretch": [_u(g, 0.7, 1.3), _u(g, 0.7, 1.3), _u(g, 0.7, 1.3)],
        "seed": int(g.integers(0, 2**31)),
    }


@family(_blob_sample)
def blob(
    radius: float, amplitude: float, waves: int, stretch: Sequence[float], seed: int
) -> trimesh.Trimesh:
    """A sphere displaced along its normals by a few smooth plane waves (always star-shaped)."""
    rng = np.random.default_rng(seed)
    sphere_mesh = creation.icosphere(subdivisions=4)
    u = sphere_mesh.vertices
    dirs = rng.normal(size=(waves, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    freq, phase, weight = (
        rng.uniform(1.0, 3.0, waves),
        rng.uniform(0, 2 * np.pi, waves),
        rng.uniform(0.3, 1.0, waves),
    )
    field = (np.sin(u @ dirs.T * freq + phase) * weight).sum(axis=1)
    field /= np.abs(field).max()
    verts = u * (radius * (1 + amplitude * field))[:, None] * np.asarray(stretch, dtype=np.float64)
    return trimesh.Trimesh(verts, sphere_mesh.faces, process=False)


# --- generation --------------------------------------------------------------------------


def canonical(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Round to the 1 µm grid and sort vertices and faces, so equal shapes give equal bytes."""
    verts = (
        np.round(np.asarray(mesh.vertices, dtype=np.float64) / ROUND_M) * ROUND_M + 0.0
    )  # no -0.0
    mesh = trimesh.Trimesh(verts, mesh.faces, process=True)  # merges vertices the grid made equal
    mesh.update_faces(mesh.nondegenerate_faces())
    order = np.lexsort(np.asarray(mesh.vertices).T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = rank[mesh.faces]
    faces = np.array([np.roll(f, -int(np.argmin(f))) for f in faces])  # keeps winding
    faces = faces[np.lexsort(faces.T[::-1])]
    return trimesh.Trimesh(np.asarray(mesh.vertices)[order], faces, process=False)


def generate(family_name: str, params: dict[str, Any]) -> trimesh.Trimesh:
    """Build one shape of a registered family with the given parameters, canonicalised."""
    fam = FAMILIES.get(family_name)
    if fam is None:
        raise ObjectError(
            f"unknown procedural family '{family_name}' (known: {', '.join(sorted(FAMILIES))})"
        )
    try:
        mesh = fam.build(**params)
    except TypeError as exc:
        raise ObjectError(
            f"procedural family '{family_name}': bad parameters {params} ({exc})"
        ) from exc
    return canonical(mesh)


def mesh_bytes(mesh: trimesh.Trimesh) -> bytes:
    """A canonical byte serialisation (little-endian float64 vertices, int64 faces) for hashing."""
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.ascontiguousarray(mesh.faces, dtype="<i8")
    return b"ggn-mesh-v1 %d %d\n" % (len(v), len(f)) + v.tobytes() + f.tobytes()


# --- training parameters -----------------------------------------------------------------

TRAIN_SEED = "proc-train-v1"


def train_family_order() -> list[str]:
    """Families in the order ``proc-train`` cycles through them (alphabetical, so stable)."""
    return sorted(FAMILIES)


def train_params(family_name: str, index: int) -> dict[str, Any]:
    """Parameters of ``proc-train/<family>_<index>``: a function of the name only."""
    if family_name not in FAMILIES:
        raise ObjectError(f"proc-train/{family_name}_{index}: unknown family '{family_name}'")
    digest = hashlib.sha256(f"{TRAIN_SEED}/{family_name}/{index}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    return FAMILIES[family_name].sample(rng)
