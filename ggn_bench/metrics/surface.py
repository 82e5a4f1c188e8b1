"""What the metrics need of a hand and an object, built once per hand or object.

* :class:`HandSurface`: dense, seeded surface samples of every link that has collision
  geometry (the simulator's shapes), the finger each link belongs to, each link's convex parts
  (for self-penetration) and the pairs of links that touch by construction, which
  self-penetration leaves out: a link and its parent (MuJoCo and PhysX do not collide them
  either), and pairs whose shapes already overlap in the open hand (Allegro's palm and the
  thumb's second link, by 4.7 mm), an overlap of the model, not of the grasp.
* :class:`ObjectField`: the object's signed distance field (``contact/sdf.py``, the
  collision geometry of the simulator), its centre of mass and its radius about it, which set
  the torque origin and length of the wrenches.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from ggn_bench.contact.penetration import HalfSpaces, part_planes, penetration_depth
from ggn_bench.contact.sdf import DEFAULT_RESOLUTION, SDFQuery, load_sdf
from ggn_bench.hands.model import HandModel, farthest_point_sample

POINTS_PER_LINK = 256  # surface samples per link: about 4 mm apart on an Allegro phalanx
DENSE_FACTOR = 10  # candidates per kept sample for farthest-point sampling
REST_OVERLAP_M = 1e-4  # pairs deeper than this in each other at the open hand overlap by design
_BUILT: dict[tuple[str, str, str, int], HandSurface] = {}  # one per hand and process (see HandSurface.of)


@dataclass(frozen=True)
class HandSurface:
    """A hand's links as the metrics see them (K links with geometry, P points each)."""

    names: tuple[str, ...]  # (K,) link names
    link_index: np.ndarray  # (K,) index into hand.link_names (the FK frames)
    points: np.ndarray  # (K, P, 3) surface samples in the link frames
    finger: np.ndarray  # (K,) index into hand.spec.fingers; -1 for the palm and links off any finger
    parts: tuple[tuple[HalfSpaces, ...], ...]  # (K,) each link's convex parts, link frame
    skip_pairs: np.ndarray  # (K, K) bool: pairs self-penetration ignores (itself, parent and child)

    @property
    def num_fingers(self) -> int:
        return int(self.finger.max()) + 1 if len(self.finger) else 0

    @classmethod
    def of(cls, hand: HandModel, points_per_link: int = POINTS_PER_LINK) -> HandSurface:
        """The hand's surface, built once per process (a worker tests one hand on many objects)."""
        key = (hand.name, hand.spec.content_hash(), str(hand.urdf_path), points_per_link)
        if key not in _BUILT:
            _BUILT.clear()  # one hand at a time keeps a worker's memory flat
            _BUILT[key] = cls.build(hand, points_per_link)
        return _BUILT[key]

    @classmethod
    def build(cls, hand: HandModel, points_per_link: int = POINTS_PER_LINK) -> HandSurface:
        meshes = hand.collision_meshes
        names = tuple(n for n in hand.graph.node_names if n in meshes)
        finger = np.full(len(names), -1)
        for fi, f in enumerate(hand.spec.fingers):
            members = hand.finger_links(f.id)
            finger[[k for k, n in enumerate(names) if n in members]] = fi
        link_index = np.array([hand.link_names.index(n) for n in names], dtype=int)
        points = np.stack([_samples(n, meshes[n], points_per_link) for n in names])
        parts = tuple(tuple(part_planes(_convex_parts(meshes[n]))) for n in names)
        rest = hand.forward_kinematics(torch.as_tensor(hand.open_q[None], dtype=torch.float64))[0, link_index]
        skip = _touching_pairs(hand, names) | (_pair_depths(rest.numpy(), points, parts) > REST_OVERLAP_M)
        return cls(names, link_index, points, finger, parts, skip | skip.T)


def _samples(name: str, mesh: trimesh.Trimesh, k: int) -> np.ndarray:
    """``k`` evenly spread surface points of a link, seeded by its name (deterministic)."""
    seed = int.from_bytes(hashlib.sha256(f"metrics:{name}".encode()).digest()[:4], "little")
    dense, _ = trimesh.sample.sample_surface(mesh, DENSE_FACTOR * k, seed=seed)
    return farthest_point_sample(np.asarray(dense, dtype=np.float64), k)


def _convex_parts(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """A link's collision shapes: its mesh is the concatenation of convex primitives or hulls
    (``HandModel.collision_meshes``), so its connected pieces are those shapes."""
    pieces = mesh.split(only_watertight=False) if len(mesh.faces) else []
    return list(pieces) or [mesh]


def _pair_depths(frames: np.ndarray, points: np.ndarray, parts: tuple[tuple[HalfSpaces, ...], ...]) -> np.ndarray:
    """(K, K) depth of link j's deepest sample inside link i's shapes, links at ``frames`` (K, 4, 4)."""
    R, t = frames[:, :3, :3], frames[:, :3, 3]
    world = points @ R.transpose(0, 2, 1) + t[:, None, :]  # (K, P, 3)
    depths = np.zeros((len(points), len(points)))
    for i in range(len(points)):
        local = (world - t[i]) @ R[i]
        depths[i] = penetration_depth(local, list(parts[i])).max(axis=1)
    return depths


def _touching_pairs(hand: HandModel, names: tuple[str, ...]) -> np.ndarray:
    """(K, K) True for a link with itself and with its nearest ancestor that has geometry."""
    parent = dict(zip(hand.chain.child.tolist(), hand.chain.parent.tolist()))
    index = {hand.link_names.index(n): k for k, n in enumerate(names)}
    skip = np.eye(len(names), dtype=bool)
    for frame, k in index.items():
        up = parent.get(frame)
        while up is not None and up not in index:
            up = parent.get(up)
        if up is not None:
            skip[k, index[up]] = skip[index[up], k] = True
    return skip


@dataclass(frozen=True, eq=False)
class ObjectField:
    """An object's signed distance field and the wrench frame it sets (centre, radius)."""

    sdf: SDFQuery
    centre: np.ndarray  # (3,) centre of mass, object frame
    radius: float  # m: the farthest collision-geometry vertex from the centre

    @classmethod
    def of(cls, obj, resolution: int = DEFAULT_RESOLUTION) -> ObjectField:
        """From an ObjectAsset (its cached SDF, computed and cached on first use)."""
        centre = np.asarray(obj.center_of_mass, dtype=np.float64)
        verts = np.concatenate([np.asarray(p.vertices, dtype=np.float64) for p in obj.convex_parts])
        return cls(SDFQuery(load_sdf(obj, resolution)), centre, float(np.linalg.norm(verts - centre, axis=1).max()))

    def query(self, points: np.ndarray, within: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (...) in m (negative inside) and outward unit normal (..., 3).

        Only points that can lie within ``within`` of the surface are looked up (those in the
        ball of radius ``radius + within`` about the centre, which holds the whole surface
        grown by ``within``); the others get distance +inf and normal 0, which every use
        here treats alike ("farther than ``within``"). It halves the cost of a posed hand."""
        pts = np.asarray(points, dtype=np.float64)
        flat = pts.reshape(-1, 3)
        near = np.linalg.norm(flat - self.centre, axis=1) <= self.radius + within
        d, n = np.full(len(flat), np.inf), np.zeros((len(flat), 3))
        if near.any():
            with torch.no_grad():
                dn, nn = self.sdf(torch.as_tensor(flat[near], dtype=torch.float32))
            d[near], n[near] = dn.numpy(), nn.numpy()
        return d.reshape(pts.shape[:-1]), n.reshape(pts.shape)
