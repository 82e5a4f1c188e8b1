"""Meshes made small enough to embed: vertex-clustering decimation and plotly ``mesh3d`` traces.

Vertex clustering (snap vertices to a grid, merge each cell into its mean, drop the faces
that collapse) needs nothing beyond numpy, is deterministic, and keeps the silhouette a
viewer needs; the grid coarsens until the face budget is met.
"""

from __future__ import annotations

import numpy as np

MAX_FACES = 1500  # per mesh in the 3-D viewer: about 40 kB of JSON
DECIMALS = 4  # coordinates in metres rounded to 0.1 mm


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int = MAX_FACES) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` with at most ``max_faces`` faces (unchanged when already below)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) <= max_faces:
        return vertices, faces
    lo = vertices.min(axis=0)
    extent = float(np.ptp(vertices, axis=0).max()) or 1.0
    cells = 96
    while True:
        v, f = _cluster(vertices, faces, lo, extent / cells)
        if len(f) <= max_faces or cells <= 4:
            return v, f
        cells = max(4, int(cells * 0.85))


def _cluster(vertices: np.ndarray, faces: np.ndarray, lo: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    keys = np.floor((vertices - lo) / size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, inverse, vertices)
    merged /= counts[:, None]
    normals = np.zeros((len(counts), 3))  # area-weighted normals of the original faces, per cell
    np.add.at(normals, inverse[faces].reshape(-1), np.repeat(_face_normals(vertices, faces), 3, axis=0))
    f = inverse[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    f = f[np.sort(first)]  # one face per vertex triple, order kept
    # a face folded over by the merge points inwards and would be lit as a dark hole: turn it back
    flipped = np.einsum("ij,ij->i", _face_normals(merged, f), normals[f].sum(axis=1)) < 0
    f[flipped] = f[flipped][:, [0, 2, 1]]
    used, f = np.unique(f, return_inverse=True)
    return merged[used], f.reshape(-1, 3)


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised (area-weighted) face normals."""
    tri = vertices[faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def mesh_trace(vertices: np.ndarray, faces: np.ndarray, colour: str, name: str,
               max_faces: int = MAX_FACES) -> dict[str, object]:
    """A plotly ``mesh3d`` trace of the (decimated) mesh, as plain JSON-ready lists."""
    v, f = decimate(vertices, faces, max_faces)
    v = np.round(v, DECIMALS)
    return {
        "type": "mesh3d", "name": name, "color": colour, "flatshading": True, "hoverinfo": "name",
        "x": v[:, 0].tolist(), "y": v[:, 1].tolist(), "z": v[:, 2].tolist(),
        "i": f[:, 0].tolist(), "j": f[:, 1].tolist(), "k": f[:, 2].tolist(),
        # plotly drops the normal of a face whose (unnormalised) normal is under 1e-6: in metres
        # that is every face under about a square millimetre, which then renders black
        "lighting": {"ambient": 0.45, "diffuse": 0.75, "specular": 0.15, "roughness": 0.8,
                     "facenormalsepsilon": 0.0},
        "lightposition": {"x": 100, "y": 200, "z": 300},
    }
