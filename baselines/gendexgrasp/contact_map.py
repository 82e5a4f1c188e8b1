"""GenDexGrasp's contact map and the point sets it is computed on (docs/baselines.md 3.1, 3.3).

For an object point o with outward normal n and hand points h (``CMapAdam.py:160-190``):

* aligned distance a(h, o) = |h - o| exp(gamma (1 - cos)), cos = (h - o).n / (|h - o| + 1e-5);
* d(o) = sqrt(min_h a(h, o));  c(o) = 1 - 2 (sigmoid(10 d(o)) - 0.5), in (0, 1], 1 at contact.

Upstream builds the full (particles, object points, hand points, 3) difference tensor (about 2 GB
at 32 x 2048 x 2500 points).  Here the minimising hand point of each object point is found
without gradients, in cache-sized blocks of pairs, from matrix products (|h|^2 + |o|^2 - 2 h.o and
h.n - o.n), and the aligned distance is then recomputed, with gradients, for that one pair:
min's gradient flows to its argmin alone, so the values and gradients are upstream's (up to ties
and float rounding in the argmin), at bounded memory.  The same holds for the penetration
term's nearest object point (:func:`nearest_object_point`, a k-d tree query).

The hand points follow ``HandModel.py:100-121``: ``points_per_link`` surface samples per link
mesh (64 for the Shadow hand), and for the Barrett palm the points inside its mesh out of 1024
uniform samples of its bounding box (``trimesh.sample.volume_mesh``), seeded here; the object
points are 2048 surface samples with their face normals (``inf_cvae.py:142-147``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree
from torch import Tensor

from ggn_bench.hands.model import HandModel

CHUNK_ELEMENTS = 1 << 18  # pairs per block: 1 MB per float32 temporary (cache-sized)
ALLEGRO_FAMILY = ("allegro",)  # hands whose centre is the palm (root link) points (CMapAdam.py:74-75)


def base_hand(hand: HandModel) -> str:
    """The hand a variant was made from (``allegro_wo_f2`` -> ``allegro``), else its own name."""
    return hand.spec.base_hand or hand.name


def _seed(*parts: object) -> int:
    return int.from_bytes(hashlib.sha256(":".join(map(str, parts)).encode()).digest()[:8], "little")


@dataclass(frozen=True, eq=False)
class HandPoints:
    """Link-attached hand points: ``local`` (P, 3) in the frames of links ``link_index`` (P,)."""

    hand: HandModel
    link_index: Tensor
    local: Tensor  # float64
    palm_mask: Tensor  # (P,) bool: points of the root link (the Allegro family's "palm points")

    @classmethod
    def sample(cls, hand: HandModel, seed: int, points_per_link: int = 128, points_per_link_shadow: int = 64,
               barrett_palm_volume: int = 1024) -> HandPoints:
        """Seeded per link (a link keeps its samples in a finger-removal variant)."""
        family = base_hand(hand)
        per_link = points_per_link_shadow if family == "shadow" else points_per_link
        skip = set(hand.spec.excluded_links)
        idx, pts = [], []
        for name, mesh in hand.collision_meshes.items():
            if name in skip:
                continue
            s = _seed(seed, name)
            if family == "barrett" and name == hand.root_link and mesh.is_watertight:
                p = trimesh.sample.volume_mesh(mesh, barrett_palm_volume, seed=s)
            else:
                p = trimesh.sample.sample_surface(mesh, per_link, seed=s)[0]
            pts.append(np.asarray(p, dtype=np.float64).reshape(-1, 3))
            idx.append(np.full(len(pts[-1]), hand.link_names.index(name)))
        link_index = torch.as_tensor(np.concatenate(idx), dtype=torch.long)
        root = hand.link_names.index(hand.root_link)
        return cls(hand, link_index, torch.as_tensor(np.concatenate(pts)), link_index == root)

    @property
    def n_points(self) -> int:
        return int(self.link_index.shape[0])

    def posed(self, q: Tensor, root_T: Tensor | None = None) -> Tensor:
        """(B, P, 3) at joints q (B, J) and root-link poses root_T (B, 4, 4), in q's dtype."""
        T = self.hand.forward_kinematics(q, root_T)[:, self.link_index]
        p = self.local.to(q.dtype)
        return torch.einsum("bpij,pj->bpi", T[..., :3, :3], p) + T[..., :3, 3]


def sample_object(mesh: trimesh.Trimesh, n: int, seed: int) -> tuple[Tensor, Tensor]:
    """``n`` surface samples (float32) and their face normals, seeded."""
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    normals = np.asarray(mesh.face_normals)[faces]
    return torch.as_tensor(np.asarray(pts), dtype=torch.float32), torch.as_tensor(normals, dtype=torch.float32)


GROUP = 64  # hand points per group of the two-level argmin


def _argmin_last(a: Tensor) -> Tensor:
    """``a.argmin(dim=-1)`` for a last dimension that is a multiple of ``GROUP``, in two levels
    (the group holding the minimum by a vectorised ``amin``, then the index inside it): the same
    first-occurrence index, about 3x faster than torch's scalar argmin on this CPU."""
    v = a.view(*a.shape[:-1], -1, GROUP)
    g = v.amin(dim=-1).argmin(dim=-1)  # (..., ) group index
    inner = torch.gather(v, -2, g[..., None, None].expand(*g.shape, 1, GROUP)).squeeze(-2).argmin(dim=-1)
    return g * GROUP + inner


@torch.no_grad()
def aligned_argmin(hand_pts: Tensor, obj_pts: Tensor, obj_normals: Tensor, gamma: float,
                   chunk: int = CHUNK_ELEMENTS) -> Tensor:
    """Index (B, N) of the hand point (of ``hand_pts`` (B, H, 3)) with the smallest aligned
    distance to each object point (``obj_pts``, ``obj_normals`` (N, 3)).

    Blocks of about ``chunk`` pairs (a few particles x a few object points x all hand points):
    cache-sized blocks were about 2x faster than 4M-pair blocks.  The hand points are padded to a
    multiple of ``GROUP`` with far-away points, which are never the minimum."""
    h = hand_pts.detach()
    B, H, _ = h.shape
    N = obj_pts.shape[0]
    pad = -H % GROUP
    if pad:
        h = torch.cat([h, torch.full((B, pad, 3), 1e3, dtype=h.dtype)], dim=1)
    ones = torch.ones(B, H + pad, 1, dtype=h.dtype)
    # |h - o|^2 = [h, |h|^2, 1] . [-2 o, 1, |o|^2] and (h - o).n = [h, 1] . [n, -o.n]: one matmul each
    h_sq = torch.cat([h, (h * h).sum(-1, keepdim=True), ones], -1).transpose(1, 2).contiguous()  # (B, 5, H')
    h_one = torch.cat([h, ones], -1).transpose(1, 2).contiguous()  # (B, 4, H')
    o, n = obj_pts.to(h.dtype), obj_normals.to(h.dtype)
    o_sq = torch.cat([-2 * o, torch.ones(N, 1, dtype=h.dtype), (o * o).sum(-1, keepdim=True)], -1)  # (N, 5)
    n_o = torch.cat([n, -(o * n).sum(-1, keepdim=True)], -1)  # (N, 4)
    C = min(N, max(16, chunk // (H + pad)))
    Bb = max(1, chunk // ((H + pad) * C))
    out = torch.empty(B, N, dtype=torch.long)
    for b in range(0, B, Bb):
        for s in range(0, N, C):
            d = torch.matmul(o_sq[s:s + C], h_sq[b:b + Bb]).clamp_(min=0).sqrt_().add_(1e-5)  # (Bb, C, H')
            w = torch.matmul(n_o[s:s + C], h_one[b:b + Bb]).div_(d).mul_(-gamma).exp_()  # exp(-gamma cos)
            # argmin of dist exp(gamma (1 - cos)) = argmin of dist exp(-gamma cos): exp(gamma) is constant
            out[b:b + Bb, s:s + C] = _argmin_last(w.mul_(d.sub_(1e-5)))
    return out


@torch.no_grad()
def nearest_object_point(hand_pts: Tensor, obj_pts: Tensor, tree: cKDTree | None = None) -> Tensor:
    """Index (B, H) of the nearest (Euclidean) object point to each hand point (a k-d tree over
    the object points: exact, and no (B, H, N) tensor)."""
    tree = tree if tree is not None else object_tree(obj_pts)
    B, H, _ = hand_pts.shape
    _, idx = tree.query(hand_pts.detach().reshape(-1, 3).double().numpy())
    return torch.as_tensor(idx, dtype=torch.long).view(B, H)


def object_tree(obj_pts: Tensor) -> cKDTree:
    return cKDTree(obj_pts.detach().double().numpy())


def pair_argmins(hand_pts: Tensor, obj_pts: Tensor, obj_normals: Tensor, gamma: float,
                 chunk: int = CHUNK_ELEMENTS, tree: cKDTree | None = None) -> tuple[Tensor, Tensor]:
    """(:func:`aligned_argmin`, :func:`nearest_object_point`): what the energy needs."""
    return aligned_argmin(hand_pts, obj_pts, obj_normals, gamma, chunk), nearest_object_point(hand_pts, obj_pts, tree)


def contact_from_index(hand_pts: Tensor, idx: Tensor, obj_pts: Tensor, obj_normals: Tensor, gamma: float,
                       scale: float = 10.0) -> Tensor:
    """c (B, N) from each object point's minimising hand point ``idx`` (B, N), differentiable."""
    h = torch.gather(hand_pts, 1, idx.unsqueeze(-1).expand(-1, -1, 3))  # (B, N, 3)
    o, n = obj_pts.to(h.dtype), obj_normals.to(h.dtype)
    diff = h - o
    dist = diff.norm(dim=-1)
    cos = (diff * n).sum(-1) / (dist + 1e-5)
    d = torch.sqrt(dist * torch.exp(gamma * (1 - cos)))
    return 1 - 2 * (torch.sigmoid(scale * d) - 0.5)


def penetration_from_index(hand_pts: Tensor, idx: Tensor, obj_pts: Tensor, obj_normals: Tensor) -> Tensor:
    """E_pen (B,): mean over hand points of the distance to the nearest object point ``idx`` (B, H)
    where the hand point lies behind that point's normal (``(o - h).n > 0``, ``CMapAdam.py:192-210``)."""
    o = obj_pts.to(hand_pts.dtype)[idx]  # (B, H, 3)
    n = obj_normals.to(hand_pts.dtype)[idx]
    inside = (((o - hand_pts) * n).sum(-1) > 0).to(hand_pts.dtype)
    return (inside * (hand_pts - o).norm(dim=-1)).mean(dim=1)


def contact_values(hand_pts: Tensor, obj_pts: Tensor, obj_normals: Tensor, gamma: float, scale: float = 10.0,
                   chunk: int = CHUNK_ELEMENTS) -> Tensor:
    """c (B, N) of each object point for hand points (B, H, 3), differentiable in the hand points."""
    idx = aligned_argmin(hand_pts, obj_pts, obj_normals, gamma, chunk)
    return contact_from_index(hand_pts, idx, obj_pts, obj_normals, gamma, scale)
