"""The grasp energy of DexGraspNet (Wang et al., ICRA 2023), for any hand with contact candidates.

E = E_fc + w_dis E_dis + w_pen E_pen + w_spen E_spen + w_joint E_joint, per grasp, where

* E_fc: force closure of unit normal forces at the n chosen contact points: the squared norm
  of the grasp map applied to the stacked contact normals (zero when the contact wrenches can
  cancel);
* E_dis: sum over contacts of |signed distance| to the object surface;
* E_pen: sum over hand surface points of their depth inside the object (the SDF);
* E_spen: self-penetration, a sphere proxy: for points of different fingers closer than
  ``SPEN_MARGIN``, the overlap;
* E_joint: distance of each joint beyond its limits;
* E_opp (not DexGraspNet's; weight 0 unless a recipe sets it): thumb-finger opposition,
  (1 + n_t . n_f) / 2 for the mean surface normal n_t at the thumb's chosen contacts and n_f at
  the other fingers' (unit vectors): 0 when they face each other across the object, 1 when
  they push the same way or when either side has no contact. Barrett's synthesis failures are
  objects thrown out by the squeeze when every contact pushes from one side.

A grasp state is one row ``[palm translation (3), palm 6D rotation (6), q (J)]`` with the
canonical palm frame in the object frame, plus ``n_contact`` indices into the hand's contact
candidates (``spec.contact_candidates``, flattened in spec order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ggn_bench.contact.sdf import SDFQuery
from ggn_bench.errors import GGNError
from ggn_bench.geometry import rot6d_to_matrix
from ggn_bench.hands.model import HandModel

TERMS = ("fc", "dis", "pen", "spen", "joint", "opp")
SPEN_MARGIN = 0.01  # m between surface points of different fingers
PEN_POINTS_PER_LINK = 16
SPEN_POINTS_PER_LINK = 4


@dataclass(frozen=True)
class EnergyWeights:
    """DexGraspNet's weights (E_fc has weight 1)."""

    dis: float = 100.0
    pen: float = 100.0
    spen: float = 10.0
    joint: float = 1.0
    opp: float = 0.0  # not DexGraspNet's: thumb-finger opposition


@dataclass(frozen=True)
class HandGeometry:
    """What the energy needs of a hand, as tensors (built once per hand and dtype)."""

    cand_link: torch.Tensor  # (C,) index into hand.link_names
    cand_local: torch.Tensor  # (C, 3) in the link frame
    cand_finger: torch.Tensor  # (C,) index into hand.spec.fingers, -1 on the palm
    cand_thumb: torch.Tensor  # (C,) bool: on a thumb (``thumb_fingers``)
    node_link: torch.Tensor  # (N,) graph node -> link index
    pen_link: torch.Tensor  # (K,) links with geometry
    pen_local: torch.Tensor  # (K, P, 3) surface points per such link
    spen_node: torch.Tensor  # (S,) node of each self-penetration point
    spen_local: torch.Tensor  # (S, 3)
    spen_pairs: torch.Tensor  # (S, S) bool: points on different fingers
    palm_inv: torch.Tensor  # (4, 4) palm frame -> root link
    lower: torch.Tensor  # (J,)
    upper: torch.Tensor  # (J,)

    @property
    def num_candidates(self) -> int:
        return int(self.cand_link.shape[0])

    @classmethod
    def build(cls, hand: HandModel, dtype: torch.dtype = torch.float32) -> HandGeometry:
        cands = hand.spec.contact_candidates
        if not cands:
            raise GGNError(
                f"hand '{hand.name}' has no contact_candidates in its spec; grasp synthesis needs "
                "them (see hands/contact_candidates.py)"
            )
        links = list(hand.link_names)
        cand_link = [links.index(lk) for lk, pts in cands.items() for _ in pts]
        cand_local = [p for pts in cands.values() for p in pts]
        g = hand.graph
        finger_of_node = np.full(g.num_nodes, -1)
        finger_of_link: dict[str, int] = {}
        for fi, f in enumerate(hand.spec.fingers):
            members = hand.finger_links(f.id)
            finger_of_link.update({name: fi for name in members})
            for k, name in enumerate(g.node_names):
                if name in members:
                    finger_of_node[k] = fi
        cand_finger = [finger_of_link.get(lk, -1) for lk, pts in cands.items() for _ in pts]
        thumbs = thumb_fingers(hand)
        has_geometry = np.abs(g.node_points).sum(axis=(1, 2)) > 0
        spen_nodes = np.flatnonzero((finger_of_node >= 0) & has_geometry)
        spen_node = np.repeat(spen_nodes, SPEN_POINTS_PER_LINK)
        spen_local = g.node_points[spen_nodes, :SPEN_POINTS_PER_LINK].reshape(-1, 3)
        fo = finger_of_node[spen_node]
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        return cls(
            cand_link=torch.as_tensor(cand_link, dtype=torch.long),
            cand_local=t(cand_local),
            cand_finger=torch.as_tensor(cand_finger, dtype=torch.long),
            cand_thumb=torch.as_tensor([f in thumbs for f in cand_finger], dtype=torch.bool),
            node_link=torch.as_tensor(g.node_link_index, dtype=torch.long),
            pen_link=torch.as_tensor(g.node_link_index[has_geometry], dtype=torch.long),
            pen_local=t(g.node_points[has_geometry, :PEN_POINTS_PER_LINK]),
            spen_node=torch.as_tensor(spen_node, dtype=torch.long),
            spen_local=t(spen_local),
            spen_pairs=torch.as_tensor(fo[:, None] != fo[None, :]),
            palm_inv=t(np.linalg.inv(hand.spec.palm_transform)),
            lower=t(hand.lower),
            upper=t(hand.upper),
        )


def thumb_fingers(hand: HandModel) -> list[int]:
    """Indices of the fingers named as thumbs in the spec (Barrett's is 'finger3 (thumb)')."""
    return [i for i, f in enumerate(hand.spec.fingers) if "thumb" in f.name.lower()]


def opposition(normals: torch.Tensor, thumb: torch.Tensor, finger: torch.Tensor) -> torch.Tensor:
    """E_opp (B,) of contact normals (B, n, 3), masks (B, n) of thumb / other-finger contacts."""

    def side(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        m = (normals * mask[..., None]).sum(dim=1)
        norm = m.norm(dim=1, keepdim=True)
        return m / norm.clamp_min(1e-9), norm[:, 0] > 1e-9

    n_t, has_t = side(thumb.to(normals.dtype))
    n_f, has_f = side(finger.to(normals.dtype))
    e = 0.5 * (1.0 + (n_t * n_f).sum(dim=1))
    return torch.where(has_t & has_f, e, torch.ones_like(e))


CONTACT_RULES = ("any", "per_finger")


@dataclass(frozen=True)
class ContactSlots:
    """Which contact candidates each of the n contact indices may take.

    ``any`` is DexGraspNet's rule: every index ranges over all candidates, so a finger (often the
    thumb) may carry none and, closing in the squeeze, push the object out. ``per_finger`` gives
    index i the candidates of finger i (cycling; at least one index per finger), which makes
    every finger, and so the opposition between thumb and fingers, part of the force closure.
    """

    pools: tuple[torch.Tensor, ...]  # per index: the candidate indices it may take
    num_candidates: int

    @classmethod
    def build(cls, geo: HandGeometry, n_contact: int, rule: str = "any") -> ContactSlots:
        C = geo.num_candidates
        if rule == "any":
            return cls(tuple(torch.arange(C) for _ in range(n_contact)), C)
        if rule == "per_finger":
            fingers = [f for f in torch.unique(geo.cand_finger).tolist() if f >= 0]
            if not fingers:
                raise GGNError("contact rule 'per_finger' needs candidates on the fingers; this hand has none")
            n = max(n_contact, len(fingers))
            pools = [torch.nonzero(geo.cand_finger == fingers[i % len(fingers)]).flatten() for i in range(n)]
            return cls(tuple(pools), C)
        raise GGNError(f"unknown contact rule '{rule}'; choose one of {', '.join(CONTACT_RULES)}")

    @property
    def n(self) -> int:
        return len(self.pools)

    def draw(self, batch: int, generator: torch.Generator) -> torch.Tensor:
        """(batch, n) random contact indices, each from its own pool."""
        if all(len(p) == self.num_candidates for p in self.pools):  # 'any': one call, as before
            return torch.randint(self.num_candidates, (batch, self.n), generator=generator)
        cols = [p[torch.randint(len(p), (batch,), generator=generator)] for p in self.pools]
        return torch.stack(cols, dim=1)


@dataclass
class Energy:
    """Per-grasp energy: the weighted total and each unweighted term, all (B,)."""

    total: torch.Tensor
    terms: dict[str, torch.Tensor]


def palm_matrix(pose: torch.Tensor) -> torch.Tensor:
    """(B, 4, 4) palm frames from the first 9 state columns (translation, 6D rotation)."""
    B = pose.shape[0]
    T = torch.zeros(B, 4, 4, dtype=pose.dtype)
    T[:, :3, :3] = rot6d_to_matrix(pose[:, 3:9])
    T[:, :3, 3] = pose[:, :3]
    T[:, 3, 3] = 1
    return T


_CROSS = torch.tensor(  # p @ _CROSS[k] = k-th row of the cross-product matrix [p]_x, stacked
    [[[0, 0, 0], [0, 0, -1], [0, 1, 0]],
     [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
     [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=torch.float64)


def force_closure(points: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """DexGraspNet's E_fc: || n^T G ||^2 with G = [I_3 ; [p_i]_x] per contact, (B,)."""
    B, n, _ = points.shape
    cross = torch.einsum("bni,kij->bnkj", points, _CROSS.to(points.dtype))  # (B, n, 3, 3)
    eye = torch.eye(3, dtype=points.dtype).expand(B, n, 3, 3)
    G = torch.cat([eye, cross], dim=3).reshape(B, 3 * n, 6)
    w = normals.reshape(B, 1, 3 * n) @ G
    return (w * w).sum(dim=(1, 2))


def grasp_energy(hand: HandModel, geo: HandGeometry, sdf: SDFQuery, pose: torch.Tensor,
                 contacts: torch.Tensor, weights: EnergyWeights = EnergyWeights()) -> Energy:
    """Energy of grasp states ``pose`` (B, 9 + J) with contact indices ``contacts`` (B, n)."""
    q = pose[:, 9:]
    root = palm_matrix(pose) @ geo.palm_inv
    frames = hand.forward_kinematics(q, root)  # (B, L, 4, 4)
    R, t = frames[..., :3, :3], frames[..., :3, 3]

    # contact points and their distances / normals
    lk = geo.cand_link[contacts]  # (B, n)
    bi = torch.arange(pose.shape[0])[:, None]
    cp = torch.einsum("bnij,bnj->bni", R[bi, lk], geo.cand_local[contacts]) + t[bi, lk]
    dist, normal = sdf(cp)
    e_dis = dist.abs().sum(dim=1)
    e_fc = force_closure(cp, normal)

    # penetration of hand surface points into the object
    pl = geo.pen_link
    pts = torch.einsum("bnij,npj->bnpi", R[:, pl], geo.pen_local) + t[:, pl, None, :]
    e_pen = sdf.depth(pts).flatten(1).sum(dim=1)

    # self-penetration between fingers
    sl = geo.node_link[geo.spen_node]
    sp = torch.einsum("bsij,sj->bsi", R[:, sl], geo.spen_local) + t[:, sl]
    dd = torch.cdist(sp, sp)
    e_spen = (torch.relu(SPEN_MARGIN - dd) * geo.spen_pairs).sum(dim=(1, 2)) / 2

    e_joint = (torch.relu(q - geo.upper) + torch.relu(geo.lower - q)).sum(dim=1)
    on_thumb = geo.cand_thumb[contacts]
    e_opp = opposition(normal, on_thumb, ~on_thumb & (geo.cand_finger[contacts] >= 0))
    terms = {"fc": e_fc, "dis": e_dis, "pen": e_pen, "spen": e_spen, "joint": e_joint, "opp": e_opp}
    total = (e_fc + weights.dis * e_dis + weights.pen * e_pen + weights.spen * e_spen + weights.joint * e_joint
             + weights.opp * e_opp)
    return Energy(total, terms)
