"""GenDexGrasp's particle search: fit hand poses to a contact map (``CMapAdam.py``, ``AdamGrasp.py``;
docs/baselines.md 3.3 steps 3-5).

A particle is x = [t (3), rot6d (6), joints (J)]; the root link is placed at (R(rot6d), t) with
upstream's robust 6D decoding (``utils/rot6d.py:34-59``).  Initialisation (``CMapAdam.py:51-117``):

* a uniform random rotation R is stored by its first two *rows*, so the decoded rotation is R^T;
* t = -(hand centre) - k * radius * (R^T palm normal), the hand centre being the mean of the hand
  points (of the palm points for the Allegro family) at t = 0, rotation R^T and joints 0, the
  radius the largest object-point norm: the palm faces the object (assumed centred) from one
  radius away;
* joints = lower + init_rand_scale * U(0, 1) * (upper - lower).

Adam (lr 5e-3) then takes ``iterations`` steps on the *mean over particles* of
E = E_contact + 100 E_pen (:mod:`.contact_map`).  The joint-limit violation is added to the
*reported* energy only, never to the gradient (``CMapAdam.py:213-228``), and the joints are not
clamped: upstream's behaviour; ``clamp_joints=True`` (a flagged option, not upstream) clamps them
into the limits after every step.  The reported energy of the last step is that of the particles
*before* the last update, and the returned q is after it (``AdamGrasp.py:37-50``); the particle
with the lowest reported energy is kept: one grasp per contact map (``run_grasp_test.py:166``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from torch import Tensor

from baselines.gendexgrasp.config import GenDexConfig
from baselines.gendexgrasp.contact_map import (
    ALLEGRO_FAMILY,
    CHUNK_ELEMENTS,
    HandPoints,
    base_hand,
    contact_from_index,
    object_tree,
    pair_argmins,
    penetration_from_index,
)

DISTANCE_FACTOR = {"allegro": 1.2}  # CMapAdam.py:77-104 (barrett, shadowhand: 1.0)


def _normalize(v: Tensor) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-8)


def robust_rot6d_to_matrix(d6: Tensor) -> Tensor:
    """(B, 6) -> (B, 3, 3): both input vectors weigh equally; they become the first two columns."""
    x, y = _normalize(d6[:, :3]), _normalize(d6[:, 3:6])
    mid, orth = _normalize(x + y), _normalize(x - y)
    x, y = _normalize(mid + orth), _normalize(mid - orth)
    z = _normalize(torch.cross(x, y, dim=-1))
    return torch.stack([x, y, z], dim=-1)


def root_transform(x: Tensor) -> Tensor:
    """(B, 4, 4) root-link poses of particles x (B, 9 + J)."""
    T = torch.zeros(x.shape[0], 4, 4, dtype=x.dtype)
    T[:, :3, :3] = robust_rot6d_to_matrix(x[:, 3:9])
    T[:, :3, 3] = x[:, :3]
    T[:, 3, 3] = 1
    return T


def palm_normal(hand_points: HandPoints) -> Tensor:
    """The palm normal in the root-link frame: +z of the spec's palm frame (float64, (3,))."""
    return torch.as_tensor(hand_points.hand.spec.palm_transform[:3, 2], dtype=torch.float64)


def initial_particles(hp: HandPoints, radius: float, cfg: GenDexConfig, seed: int) -> Tensor:
    """(P, 9 + J) float32 initial particles (``CMapAdam.py:51-117``)."""
    hand = hp.hand
    P = cfg.particles
    R = torch.as_tensor(Rotation.random(P, random_state=seed).as_matrix(), dtype=torch.float32)
    x = torch.zeros(P, 9 + hand.dof)
    x[:, 3:9] = R.reshape(P, 9)[:, :6]  # the first two rows: the decoded rotation is R^T
    pts = hp.posed(x[:, 9:], root_transform(x))
    if base_hand(hand) in ALLEGRO_FAMILY:
        pts = pts[:, hp.palm_mask]
    centre = pts.mean(dim=1)
    k = DISTANCE_FACTOR.get(base_hand(hand), 1.0)
    normal = torch.einsum("pij,j->pi", R.transpose(1, 2), palm_normal(hp).float() * k)
    x[:, :3] = -centre - normal * radius
    lo, hi = torch.as_tensor(hand.lower, dtype=torch.float32), torch.as_tensor(hand.upper, dtype=torch.float32)
    gen = torch.Generator().manual_seed(int(seed))
    x[:, 9:] = cfg.init_rand_scale * torch.rand(P, hand.dof, generator=gen) * (hi - lo) + lo
    return x


@dataclass
class Energies:
    total: Tensor  # (P,) E_contact + w E_pen: the optimised energy
    reported: Tensor  # (P,) total + the joint-limit violation (selection only)
    contact: Tensor
    penetration: Tensor


def energies(x: Tensor, hp: HandPoints, obj_pts: Tensor, obj_normals: Tensor, goal: Tensor, cfg: GenDexConfig,
             chunk: int = CHUNK_ELEMENTS, tree: cKDTree | None = None) -> Energies:
    """The align_dist energy of particles x (P, 9 + J) for the goal map (N,) (``CMapAdam.py:160-228``)."""
    hand = hp.hand
    pts = hp.posed(x[:, 9:], root_transform(x))
    i_contact, i_near = pair_argmins(pts, obj_pts, obj_normals, cfg.energy_gamma, chunk, tree)
    c = contact_from_index(pts, i_contact, obj_pts, obj_normals, cfg.energy_gamma, cfg.cmap_sigmoid_scale)
    e_contact = (c - goal.to(c.dtype)).abs().mean(dim=1)
    e_pen = penetration_from_index(pts, i_near, obj_pts, obj_normals)
    total = e_contact + cfg.penetration_weight * e_pen
    lo, hi = torch.as_tensor(hand.lower, dtype=x.dtype), torch.as_tensor(hand.upper, dtype=x.dtype)
    q = x[:, 9:]
    violation = (torch.relu(q - hi) + torch.relu(lo - q)).sum(dim=1)
    return Energies(total, total + violation, e_contact, e_pen)


@dataclass
class SearchResult:
    root_T: Tensor  # (4, 4) float64, object frame
    q: Tensor  # (J,) float64
    energy: float  # the kept particle's reported energy
    contact: float
    penetration: float
    first_mean_energy: float  # mean optimised energy of the initial particles
    last_mean_energy: float  # ... of the particles before the last step


def particle_search(hp: HandPoints, obj_pts: Tensor, obj_normals: Tensor, goal: Tensor, cfg: GenDexConfig,
                    seed: int, clamp_joints: bool = False, chunk: int = CHUNK_ELEMENTS) -> SearchResult:
    """Adam on ``cfg.particles`` particles for ``cfg.iterations`` steps; the best one."""
    radius = float(obj_pts.norm(dim=1).max())
    x = initial_particles(hp, radius, cfg, seed).requires_grad_(True)
    tree = object_tree(obj_pts)
    opt = torch.optim.Adam([x], lr=cfg.search_lr)
    lo, hi = torch.as_tensor(hp.hand.lower, dtype=x.dtype), torch.as_tensor(hp.hand.upper, dtype=x.dtype)
    e = None
    first = float("nan")
    for it in range(cfg.iterations):
        opt.zero_grad(set_to_none=True)
        e = energies(x, hp, obj_pts, obj_normals, goal, cfg, chunk, tree)
        if it == 0:
            first = float(e.total.detach().mean())
        e.total.mean().backward()
        opt.step()
        if clamp_joints:
            with torch.no_grad():
                x[:, 9:] = torch.minimum(torch.maximum(x[:, 9:], lo), hi)
    x = x.detach()
    if e is None:  # no iterations: select among the initial particles
        with torch.no_grad():
            e = energies(x, hp, obj_pts, obj_normals, goal, cfg, chunk, tree)
        first = float(e.total.mean())
    e = Energies(*(v.detach() for v in (e.total, e.reported, e.contact, e.penetration)))
    best = int(e.reported.argmin())
    return SearchResult(root_T=root_transform(x[best:best + 1].double())[0], q=x[best, 9:].double(),
                        energy=float(e.reported[best]), contact=float(e.contact[best]),
                        penetration=float(e.penetration[best]), first_mean_energy=first,
                        last_mean_energy=float(e.total.mean()))
