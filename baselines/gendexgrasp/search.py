"""GenDexGrasp's particle search: fit hand poses to a contact map (``CMapAdam.py``, ``AdamGrasp.py``;
docs/baselines.md 3.3 steps 3-5).

:func:`search_batch` searches the particles of several grasps (their own contact maps, object
samples and hand points) as one batch; each grasp gets the result it gets alone
(:func:`particle_search`).  Its knobs are a :class:`~.config.SearchConfig`: ``SearchConfig()`` is
upstream's search, and every flagged change (fewer object points in the contact energy, the SDF
penetration energy, a less frequent aligned-argmin search, fewer iterations) is listed by its
``deviations()``.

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

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from torch import Tensor

from baselines.gendexgrasp.config import GenDexConfig, SearchConfig, as_search_config
from baselines.gendexgrasp.contact_map import (
    ALLEGRO_FAMILY,
    CHUNK_ELEMENTS,
    HandPoints,
    SDFPenetration,
    aligned_argmin,
    base_hand,
    contact_from_index,
    nearest_object_point,
    object_tree,
    penetration_from_index,
    sdf_penetration,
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


def search_hand_points(hand, cfg: SearchConfig | GenDexConfig, seed: int) -> HandPoints:
    """A grasp's fresh hand points (``HandModel.py:100-121``) at the search's sample counts."""
    cfg = as_search_config(cfg)
    return HandPoints.sample(hand, seed, cfg.points_per_link, cfg.points_per_link_shadow,
                             cfg.barrett_palm_volume_samples)


def initial_particles(hp: HandPoints, radius: float, cfg: SearchConfig | GenDexConfig, seed: int) -> Tensor:
    """(P, 9 + J) float32 initial particles (``CMapAdam.py:51-117``) of one grasp's hand points."""
    cfg = as_search_config(cfg)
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

    def detach(self) -> Energies:
        return Energies(*(v.detach() for v in (self.total, self.reported, self.contact, self.penetration)))


class Problems:
    """The object side of a batch: G grasps' object samples (N, 3), normals and goal maps, each
    repeated for its P particles, their k-d trees (made on first use) and the object's SDF."""

    def __init__(self, obj_pts: Sequence[Tensor], obj_normals: Sequence[Tensor], goals: Sequence[Tensor],
                 particles: int, sdf=None) -> None:
        self.pts = torch.stack([torch.as_tensor(o).float() for o in obj_pts])  # (G, N, 3)
        self.normals = torch.stack([torch.as_tensor(n).float() for n in obj_normals])
        self.goal = torch.stack([torch.as_tensor(g).float() for g in goals])  # (G, N)
        if self.pts.shape[:2] != self.goal.shape or self.normals.shape != self.pts.shape:
            raise ValueError("every grasp needs N object points, N normals and N goal values (the same N)")
        self.P = int(particles)
        self.pts_b = self.pts.repeat_interleave(self.P, dim=0)  # (B, N, 3)
        self.normals_b = self.normals.repeat_interleave(self.P, dim=0)
        self.goal_b = self.goal.repeat_interleave(self.P, dim=0)
        self.sdf = None if sdf is None else (sdf if isinstance(sdf, SDFPenetration) else SDFPenetration(sdf))
        self._trees: list[cKDTree | None] = [None] * len(self.pts)

    @property
    def G(self) -> int:
        return int(self.pts.shape[0])

    def tree(self, g: int) -> cKDTree:
        if self._trees[g] is None:
            self._trees[g] = object_tree(self.pts[g])
        return self._trees[g]

    def groups(self) -> list[slice]:
        return [slice(g * self.P, (g + 1) * self.P) for g in range(self.G)]


def batch_energies(x: Tensor, hp: HandPoints, prob: Problems, cfg: SearchConfig, idx: Tensor | None = None,
                   chunk: int = CHUNK_ELEMENTS) -> tuple[Energies, Tensor]:
    """The align_dist energy (``CMapAdam.py:160-228``) of the particles x (G P, 9 + J) of a batch
    (hand points ``hp`` stacked for the G grasps), and each object point's aligned-nearest hand
    point (B, N): searched now, or ``idx`` (the last search, ``contact_refresh`` > 1) kept."""
    hand = hp.hand
    pts = hp.posed(x[:, 9:], root_transform(x))
    if idx is None:
        idx = torch.cat([aligned_argmin(pts[sl], prob.pts[g], prob.normals[g], cfg.energy_gamma, chunk)
                         for g, sl in enumerate(prob.groups())])
    c = contact_from_index(pts, idx, prob.pts_b, prob.normals_b, cfg.energy_gamma, cfg.sigmoid_scale)
    e_contact = (c - prob.goal_b.to(c.dtype)).abs().mean(dim=1)
    weight = hp.particle_weight(x.shape[0], pts.dtype)
    if cfg.penetration == "sdf":
        if prob.sdf is None:
            raise ValueError("penetration='sdf' needs the object's SDF")
        e_pen = sdf_penetration(pts, prob.sdf, weight)
    else:
        near = torch.cat([nearest_object_point(pts[sl], prob.pts[g], prob.tree(g))
                          for g, sl in enumerate(prob.groups())])
        e_pen = penetration_from_index(pts, near, prob.pts_b, prob.normals_b, weight)
    total = e_contact + cfg.penetration_weight * e_pen
    lo, hi = torch.as_tensor(hand.lower, dtype=x.dtype), torch.as_tensor(hand.upper, dtype=x.dtype)
    q = x[:, 9:]
    violation = (torch.relu(q - hi) + torch.relu(lo - q)).sum(dim=1)
    return Energies(total, total + violation, e_contact, e_pen), idx


def energies(x: Tensor, hp: HandPoints, obj_pts: Tensor, obj_normals: Tensor, goal: Tensor,
             cfg: SearchConfig | GenDexConfig, chunk: int = CHUNK_ELEMENTS, tree: cKDTree | None = None,
             sdf=None) -> Energies:
    """The energy of one grasp's particles x (P, 9 + J) for the goal map (N,) (``CMapAdam.py:160-228``)."""
    cfg = as_search_config(cfg).replace(particles=x.shape[0])
    prob = Problems([obj_pts], [obj_normals], [goal], x.shape[0], sdf)
    if tree is not None:
        prob._trees[0] = tree
    stacked = hp if hp.local.ndim == 3 else HandPoints.stack([hp])
    return batch_energies(x, stacked, prob, cfg, chunk=chunk)[0]


@dataclass
class SearchResult:
    root_T: Tensor  # (4, 4) float64, object frame
    q: Tensor  # (J,) float64
    energy: float  # the kept particle's reported energy
    contact: float
    penetration: float
    first_mean_energy: float  # mean optimised energy of the initial particles
    last_mean_energy: float  # ... of the particles before the last step
    index: int = 0  # the kept particle (0 .. P - 1)


@dataclass
class Snapshot:
    """The particles after k Adam steps with the energies upstream selects on (before step k)."""

    x: Tensor  # (B, 9 + J)
    energies: Energies


@dataclass
class BatchSearch:
    results: list[SearchResult]  # one per grasp
    snapshots: dict[int, Snapshot] = field(default_factory=dict)  # iteration count -> particles
    first_mean: Tensor | None = None  # (G,) mean optimised energy of each grasp's initial particles

    def select(self, k: int, particles: int | None = None) -> list[SearchResult]:
        """Per grasp, the result of a k-iteration search on the first ``particles`` of its P
        particles (the first p of P particles are a p-particle search's: same draws, and Adam is
        per element; the mean over particles only scales the gradient, which Adam undoes)."""
        snap = self.snapshots[k]
        G = len(self.results)
        return _select(snap.x, snap.energies, G, snap.x.shape[0] // G, particles, self.first_mean)


def _select(x: Tensor, e: Energies, G: int, P: int, particles: int | None, first: Tensor | None) -> list[SearchResult]:
    p = P if particles is None else int(particles)
    out = []
    for g in range(G):
        sl = slice(g * P, g * P + p)
        best = int(e.reported[sl].argmin())
        i = g * P + best
        out.append(SearchResult(root_T=root_transform(x[i:i + 1].double())[0], q=x[i, 9:].double(),
                                energy=float(e.reported[i]), contact=float(e.contact[i]),
                                penetration=float(e.penetration[i]),
                                first_mean_energy=float("nan") if first is None else float(first[g]),
                                last_mean_energy=float(e.total[sl].mean()), index=best))
    return out


def search_batch(hps: Sequence[HandPoints], obj_pts: Sequence[Tensor], obj_normals: Sequence[Tensor],
                 goals: Sequence[Tensor], seeds: Sequence[int], cfg: SearchConfig | GenDexConfig, sdf=None,
                 clamp_joints: bool = False, record: Sequence[int] = (), chunk: int = CHUNK_ELEMENTS) -> BatchSearch:
    """Adam on ``cfg.particles`` particles per grasp for ``cfg.iterations`` steps, all G grasps'
    particles (G P) in one batch; per grasp the best particle.  The loss is the sum over grasps of
    the mean over its particles, so each particle's gradient is the one it has in its own search.

    ``record``: iteration counts (<= ``cfg.iterations``; 0 = the initial particles) whose particles
    and energies are kept in ``snapshots``: a k-step search's result is ``select(k)``."""
    cfg = as_search_config(cfg)
    G, P = len(hps), cfg.particles
    if not (len(obj_pts) == len(obj_normals) == len(goals) == len(seeds) == G) or G == 0:
        raise ValueError("search_batch needs one object sample, normal set, goal and seed per grasp")
    if any(k < 0 or k > cfg.iterations for k in record):
        raise ValueError(f"record {list(record)}: iteration counts must lie in [0, {cfg.iterations}]")
    prob = Problems(obj_pts, obj_normals, goals, P, sdf)
    hp = HandPoints.stack(list(hps))
    x = torch.cat([initial_particles(hps[g], float(prob.pts[g].norm(dim=1).max()), cfg, int(seeds[g]))
                   for g in range(G)]).requires_grad_(True)
    opt = torch.optim.Adam([x], lr=cfg.lr)
    lo, hi = torch.as_tensor(hp.hand.lower, dtype=x.dtype), torch.as_tensor(hp.hand.upper, dtype=x.dtype)
    record = set(int(k) for k in record)
    snapshots: dict[int, Snapshot] = {}
    e, idx, first = None, None, None
    for it in range(cfg.iterations):
        opt.zero_grad(set_to_none=True)
        e, idx = batch_energies(x, hp, prob, cfg, idx if it % cfg.contact_refresh else None, chunk)
        if it == 0:
            first = e.total.detach().view(G, P).mean(dim=1)
            if 0 in record:
                snapshots[0] = Snapshot(x.detach().clone(), e.detach())
        (e.total.view(G, P).mean(dim=1).sum()).backward()
        opt.step()
        if clamp_joints:
            with torch.no_grad():
                x[:, 9:] = torch.minimum(torch.maximum(x[:, 9:], lo), hi)
        if it + 1 in record:
            snapshots[it + 1] = Snapshot(x.detach().clone(), e.detach())
    x = x.detach()
    if e is None:  # no iterations: select among the initial particles
        with torch.no_grad():
            e, _ = batch_energies(x, hp, prob, cfg, chunk=chunk)
        first = e.total.view(G, P).mean(dim=1)
        if 0 in record:
            snapshots[0] = Snapshot(x.clone(), e.detach())
    return BatchSearch(_select(x, e.detach(), G, P, None, first), snapshots, first)


def particle_search(hp: HandPoints, obj_pts: Tensor, obj_normals: Tensor, goal: Tensor,
                    cfg: SearchConfig | GenDexConfig, seed: int, clamp_joints: bool = False,
                    chunk: int = CHUNK_ELEMENTS, sdf=None) -> SearchResult:
    """One grasp's search: :func:`search_batch` of one."""
    return search_batch([hp], [obj_pts], [obj_normals], [goal], [seed], cfg, sdf, clamp_joints, chunk=chunk).results[0]
