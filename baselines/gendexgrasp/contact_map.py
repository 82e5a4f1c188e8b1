"""GenDexGrasp's contact map and the point sets it is computed on (docs/baselines.md 3.1, 3.3).

For an object point o with outward normal n and hand points h (``CMapAdam.py:160-190``):

* aligned distance a(h, o) = |h - o| exp(gamma (1 - cos)), cos = (h - o).n / (|h - o| + 1e-5);
* d(o) = sqrt(min_h a(h, o));  c(o) = 1 - 2 (sigmoid(10 d(o)) - 0.5), in (0, 1], 1 at contact.

Upstream builds the full (particles, object points, hand points, 3) difference tensor (about 2 GB
at 32 x 2048 x 2500 points).  Here the minimising hand point of each object point is found
without gradients, in cache-sized blocks of pairs, from matrix products (|h|^2 + |o|^2 - 2 h.o and
h.n - o.n) written into preallocated buffers, and the aligned distance is then recomputed, with
gradients, for that one pair: min's gradient flows to its argmin alone, so the values and
gradients are upstream's (up to ties and float rounding in the argmin), at bounded memory.  The
same holds for the penetration term's nearest object point (:func:`nearest_object_point`, a k-d
tree query).  :func:`sdf_penetration` is the search's flagged alternative: the depth of each hand
point in the object's signed distance field (``ggn_bench/contact/sdf.py``).

The hand points follow ``HandModel.py:100-121``: ``points_per_link`` surface samples per link
mesh (64 for the Shadow hand), and for the Barrett palm the points inside its mesh out of 1024
uniform samples of its bounding box (``trimesh.sample.volume_mesh``), seeded here; the object
points are 2048 surface samples with their face normals (``inf_cvae.py:142-147``).
:meth:`HandPoints.stack` puts the (differently seeded) hand points of several grasps into one
batch, padding a link that has fewer samples in one grasp (the Barrett palm) with repeats of
its first point at weight 0.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree
from torch import Tensor

from ggn_bench.api import HandModel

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
    local: Tensor  # float64, (P, 3), or (G, P, 3) for the grasps of a batch (:meth:`stack`)
    palm_mask: Tensor  # (P,) bool: points of the root link (the Allegro family's "palm points")
    weight: Tensor | None = None  # (G, P) float64: 0 for padding (:meth:`stack`); None: all 1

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

    @property
    def groups(self) -> int:
        """Grasps in a stacked batch (1 for a plain sample)."""
        return 1 if self.local.ndim == 2 else int(self.local.shape[0])

    @classmethod
    def stack(cls, samples: list[HandPoints]) -> HandPoints:
        """The samples of one hand for G grasps as one (G, P, 3) batch, links in the same order.

        A link with fewer points in some grasp (the Barrett palm's volume samples) is padded
        with repeats of its first point at weight 0: a repeat never changes a minimum, and the
        weight keeps it out of every mean (the penetration energy, the hand centre)."""
        first = samples[0]
        if any(s.hand is not first.hand for s in samples):
            raise ValueError("HandPoints.stack: every sample must be of the same hand model")
        links = torch.unique_consecutive(first.link_index)
        blocks, index, weight = [[] for _ in samples], [], [[] for _ in samples]
        for link in links.tolist():
            parts = [s.local[s.link_index == link] for s in samples]
            m = max(len(p) for p in parts)
            index.append(torch.full((m,), link, dtype=torch.long))
            for g, p in enumerate(parts):
                if len(p) == 0:
                    raise ValueError(f"HandPoints.stack: link {link} has no points in grasp {g}")
                blocks[g].append(torch.cat([p, p[:1].expand(m - len(p), 3)]))
                weight[g].append(torch.cat([torch.ones(len(p)), torch.zeros(m - len(p))]).double())
        link_index = torch.cat(index)
        root = first.hand.link_names.index(first.hand.root_link)
        w = torch.stack([torch.cat(v) for v in weight])
        return cls(first.hand, link_index, torch.stack([torch.cat(b) for b in blocks]), link_index == root,
                   None if bool((w == 1).all()) else w)

    def posed(self, q: Tensor, root_T: Tensor | None = None) -> Tensor:
        """(B, P, 3) at joints q (B, J) and root-link poses root_T (B, 4, 4), in q's dtype.

        For a stacked batch (G grasps) the B particles are G consecutive groups of B / G."""
        T = self.hand.forward_kinematics(q, root_T)
        if self.local.ndim == 2:
            T = T[:, self.link_index]
            p = self.local.to(q.dtype)
            return torch.einsum("bpij,pj->bpi", T[..., :3, :3], p) + T[..., :3, 3]
        B, G = q.shape[0], self.groups
        if B % G:
            raise ValueError(f"{B} particles do not split into {G} grasps")
        # one small product per link (the points of a link are one block): a gathered (B, P, 3, 3)
        # rotation per point cost more than the rest of an iteration's forward and backward
        p = self.local.to(q.dtype).repeat_interleave(B // G, dim=0)
        out, start = [], 0
        for link, count in zip(*self._blocks()):
            R, t = T[:, link, :3, :3], T[:, link, :3, 3]
            out.append(torch.baddbmm(t.unsqueeze(1), p[:, start:start + count], R.transpose(1, 2)))
            start += count
        return torch.cat(out, dim=1)

    def _blocks(self) -> tuple[list[int], list[int]]:
        links, counts = torch.unique_consecutive(self.link_index, return_counts=True)
        return links.tolist(), counts.tolist()

    def particle_weight(self, B: int, dtype: torch.dtype) -> Tensor | None:
        """(B, P) point weights of B particles (G groups), or None when every weight is 1."""
        if self.weight is None:
            return None
        return self.weight.to(dtype).repeat_interleave(B // self.groups, dim=0)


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

    Blocks of about ``chunk`` pairs (a few particles x a few object points x all hand points),
    computed in two preallocated buffers, -gamma folded into the normal products.  The hand
    points are padded with far-away points (never the minimum) to an *odd* multiple of
    ``GROUP``: with a power-of-two row length (allegro_wo_f2 has 2048 points) the products ran
    3-4x slower (cache-set conflicts; measured 0.7-0.8 against 0.2 ns per pair)."""
    h = hand_pts.detach()
    B, H, _ = h.shape
    N = obj_pts.shape[0]
    pad = -H % GROUP
    if ((H + pad) // GROUP) % 2 == 0:
        pad += GROUP
    if pad:
        h = torch.cat([h, torch.full((B, pad, 3), 1e3, dtype=h.dtype)], dim=1)
    Hp = H + pad
    ones = torch.ones(B, Hp, 1, dtype=h.dtype)
    # |h - o|^2 = [h, |h|^2, 1] . [-2 o, 1, |o|^2] and (h - o).n = [h, 1] . [n, -o.n]: one matmul each
    h_sq = torch.cat([h, (h * h).sum(-1, keepdim=True), ones], -1).transpose(1, 2).contiguous()  # (B, 5, H')
    h_one = torch.cat([h, ones], -1).transpose(1, 2).contiguous()  # (B, 4, H')
    o, n = obj_pts.to(h.dtype), obj_normals.to(h.dtype)
    o_sq = torch.cat([-2 * o, torch.ones(N, 1, dtype=h.dtype), (o * o).sum(-1, keepdim=True)], -1)  # (N, 5)
    n_o = -gamma * torch.cat([n, -(o * n).sum(-1, keepdim=True)], -1)  # (N, 4): -gamma (h - o).n
    C = min(N, max(16, chunk // Hp))
    Bb = max(1, min(B, chunk // (Hp * C)))
    d_buf = torch.empty(Bb * C * Hp, dtype=h.dtype)
    w_buf = torch.empty(Bb * C * Hp, dtype=h.dtype)
    out = torch.empty(B, N, dtype=torch.long)
    for b in range(0, B, Bb):
        bb = min(Bb, B - b)
        for s in range(0, N, C):
            c = min(C, N - s)
            d = torch.matmul(o_sq[s:s + c], h_sq[b:b + bb], out=d_buf[:bb * c * Hp].view(bb, c, Hp))
            w = torch.matmul(n_o[s:s + c], h_one[b:b + bb], out=w_buf[:bb * c * Hp].view(bb, c, Hp))
            d.clamp_(min=0).sqrt_().add_(1e-5)
            w.div_(d).exp_()  # exp(-gamma cos)
            # argmin of dist exp(gamma (1 - cos)) = argmin of dist exp(-gamma cos): exp(gamma) is constant
            out[b:b + bb, s:s + c] = _argmin_last(w.mul_(d.sub_(1e-5)))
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
    """c (B, N) from each object point's minimising hand point ``idx`` (B, N), differentiable;
    the object points (and normals) are (N, 3), or (B, N, 3): each particle's own."""
    h = torch.gather(hand_pts, 1, idx.unsqueeze(-1).expand(-1, -1, 3))  # (B, N, 3)
    o, n = obj_pts.to(h.dtype), obj_normals.to(h.dtype)
    diff = h - o
    dist = diff.norm(dim=-1)
    cos = (diff * n).sum(-1) / (dist + 1e-5)
    d = torch.sqrt(dist * torch.exp(gamma * (1 - cos)))
    return 1 - 2 * (torch.sigmoid(scale * d) - 0.5)


def _weighted_mean(v: Tensor, weight: Tensor | None) -> Tensor:
    """Mean over the last dimension of (B, H) values, with (B, H) point weights (None: all 1)."""
    return v.mean(dim=1) if weight is None else (v * weight).sum(dim=1) / weight.sum(dim=1)


def penetration_from_index(hand_pts: Tensor, idx: Tensor, obj_pts: Tensor, obj_normals: Tensor,
                           weight: Tensor | None = None) -> Tensor:
    """E_pen (B,): mean over hand points of the distance to the nearest object point ``idx`` (B, H)
    where the hand point lies behind that point's normal (``(o - h).n > 0``, ``CMapAdam.py:192-210``).
    Object points (N, 3) or per particle (B, N, 3); ``weight`` (B, H) weighs the mean."""
    if obj_pts.ndim == 2:
        o = obj_pts.to(hand_pts.dtype)[idx]  # (B, H, 3)
        n = obj_normals.to(hand_pts.dtype)[idx]
    else:
        gather = idx.unsqueeze(-1).expand(-1, -1, 3)
        o = torch.gather(obj_pts.to(hand_pts.dtype), 1, gather)
        n = torch.gather(obj_normals.to(hand_pts.dtype), 1, gather)
    inside = (((o - hand_pts) * n).sum(-1) > 0).to(hand_pts.dtype)
    return _weighted_mean(inside * (hand_pts - o).norm(dim=-1), weight)


class SDFPenetration:
    """Mean depth of hand points inside an object, from its signed distance grid (a
    :class:`~ggn_bench.contact.sdf.SDFQuery`): relu(-sdf(h)), trilinear, differentiable.

    Only the points that can be inside are interpolated: a point whose nearest voxel centre
    (after the query's clamping into the grid box) holds a distance above ``margin`` has all
    eight corners of its cell positive (the grid is a distance, 1-Lipschitz up to the surface
    sampling; ``margin`` = 1.5 voxel diagonals + 2 mm), so its depth and gradient are exactly 0.
    The trilinear query of every point cost more than an iteration's contact term at 512 object
    points (11 of 25 ms, forward and backward, for 32 x 2048 points)."""

    def __init__(self, sdf) -> None:
        self.sdf = sdf
        grid = sdf.grid
        self.values = torch.as_tensor(np.ascontiguousarray(grid.values), dtype=torch.float32).reshape(-1)
        self.R = int(grid.resolution)
        spacing = np.asarray(grid.spacing, dtype=np.float64)
        self.lo = torch.as_tensor(grid.lo, dtype=torch.float32)
        self.hi = torch.as_tensor(grid.hi, dtype=torch.float32)
        self.inv_spacing = torch.as_tensor(1.0 / spacing, dtype=torch.float32)
        self.margin = float(1.5 * np.linalg.norm(spacing) + 2e-3)

    @torch.no_grad()
    def candidates(self, points: Tensor) -> Tensor:
        """Indices into ``points`` (M, 3) of those that may lie inside (see the class)."""
        p = torch.minimum(torch.maximum(points.detach().float(), self.lo), self.hi)
        ijk = ((p - self.lo) * self.inv_spacing).round_().long().clamp_(0, self.R - 1)
        flat = (ijk[:, 0] * self.R + ijk[:, 1]) * self.R + ijk[:, 2]
        return (self.values[flat] <= self.margin).nonzero().squeeze(1)

    def __call__(self, hand_pts: Tensor, weight: Tensor | None = None) -> Tensor:
        B, H, _ = hand_pts.shape
        flat = hand_pts.reshape(-1, 3)
        cand = self.candidates(flat)
        depth = self.sdf.depth(flat[cand].to(self.sdf.lo.dtype)).to(hand_pts.dtype)
        if weight is not None:
            depth = depth * weight.reshape(-1)[cand]
            norm = weight.sum(dim=1)
        else:
            norm = torch.full((B,), float(H), dtype=hand_pts.dtype)
        total = torch.zeros(B, dtype=hand_pts.dtype).index_add(0, torch.div(cand, H, rounding_mode="floor"), depth)
        return total / norm


def sdf_penetration(hand_pts: Tensor, sdf, weight: Tensor | None = None) -> Tensor:
    """E_pen (B,) from the object's signed distance field (an :class:`SDFPenetration`, or a
    :class:`~ggn_bench.contact.sdf.SDFQuery`): the mean over hand points of their depth inside
    the object, relu(-sdf(h)) (0 outside), differentiable (trilinear).  The search's flagged
    alternative to :func:`penetration_from_index`: depth below the simulator's collision geometry
    instead of the distance to the nearest object sample behind its normal; no nearest-point query."""
    field = sdf if isinstance(sdf, SDFPenetration) else SDFPenetration(sdf)
    return field(hand_pts, weight)


def contact_values(hand_pts: Tensor, obj_pts: Tensor, obj_normals: Tensor, gamma: float, scale: float = 10.0,
                   chunk: int = CHUNK_ELEMENTS) -> Tensor:
    """c (B, N) of each object point for hand points (B, H, 3), differentiable in the hand points."""
    idx = aligned_argmin(hand_pts, obj_pts, obj_normals, gamma, chunk)
    return contact_from_index(hand_pts, idx, obj_pts, obj_normals, gamma, scale)
