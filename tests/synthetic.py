"""Synthetic objects and grasps for the learned methods' tests: no CoACD, no simulator, no files.

One home for the point-cloud and mesh stand-ins (spheres and boxes) and for the "palm facing the
object, random in-limit joints" grasps that GraspGraphNet's, DRO-Grasp's, TRO-Grasp's and
GenDexGrasp's tests train on, so a change to what an object carries reaches all of them.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import trimesh

from ggn_bench.data.training_set import TrainingSet
from ggn_bench.geometry import matrix_to_pose


def point_object(name: str, kind: str, size: float = 0.04, n: int = 512, seed: int = 0) -> SimpleNamespace:
    """A centred sphere (radius ``size``) or box (half-side ``size``) point cloud with outward
    normals and curvature, shaped like an ObjectAsset without a mesh."""
    rng = np.random.default_rng(seed)
    if kind == "sphere":
        d = rng.normal(size=(n, 3))
        normals = d / np.linalg.norm(d, axis=1, keepdims=True)
        points, curv = normals * size, np.full(n, 1.0 / size)
    else:
        face = rng.integers(0, 6, n)
        axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
        points = rng.uniform(-size, size, (n, 3))
        points[np.arange(n), axis] = sign * size
        normals = np.zeros((n, 3))
        normals[np.arange(n), axis] = sign
        curv = np.zeros(n)
    return SimpleNamespace(name=name, points=points.astype(np.float32), normals=normals.astype(np.float32),
                           curvature=curv.astype(np.float32), mesh=None, convex_parts=[])


def mesh_object(name: str, kind: str, size: float = 0.04, n: int = 256) -> SimpleNamespace:
    """A sphere or box mesh with ``n`` surface samples: for methods that need the mesh itself
    (GenDexGrasp's contact maps)."""
    mesh = trimesh.creation.icosphere(2, radius=size) if kind == "sphere" else trimesh.creation.box([2 * size] * 3)
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=0)
    return SimpleNamespace(name=name, mesh=mesh, points=np.asarray(pts, np.float32),
                           normals=np.asarray(mesh.face_normals[faces], np.float32), convex_parts=[mesh])


def facing_grasps(hand, obj, n: int, seed: int) -> pd.DataFrame:
    """``n`` grasps of ``hand`` on ``obj``: palms (+z towards the object centre) 1 cm outside the
    object's bounding radius, random in-limit joints."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    z = -d
    a = rng.normal(size=(n, 3))
    x = a - (a * z).sum(1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, np.cross(z, x), z
    T[:, :3, 3] = d * (np.abs(obj.points).max() + 0.01)
    q = rng.uniform(hand.lower, hand.upper, (n, hand.dof))
    return pd.DataFrame({"hand": hand.name, "object": obj.name, "palm_pose": list(matrix_to_pose(T)), "q": list(q)})


def facing_set(hands: dict, objects: dict, per_pair: int) -> TrainingSet:
    """A training set of :func:`facing_grasps` on every (hand, object) pair, pair ``i`` seeded ``i``."""
    frames = [facing_grasps(h, o, per_pair, seed=i)
              for i, (h, o) in enumerate((h, o) for h in hands.values() for o in objects.values())]
    return TrainingSet.from_frame(pd.concat(frames, ignore_index=True), load=objects.__getitem__)
