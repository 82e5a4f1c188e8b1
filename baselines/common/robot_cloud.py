"""The robot point cloud of DRO-Grasp / TRO-Grasp: a fixed set of surface points per link.

Both methods describe a hand by ``n_points`` surface points, each attached to one link, so that
any configuration's cloud is FK applied to fixed link-frame points, and predicted points can be
turned back into link poses (Kabsch) and joints (IK). Upstream builds it in
``utils/hand_model.py:47-52`` (sample each link mesh), ``:106-111`` (pose at
q = 0.75 lower + 0.25 upper, root 0), ``utils/func_utils.py:39-58`` (FPS from index 0) and
``data_utils/generate_pc.py:37-58`` (keep each link's selected points in its link frame,
grouped by link). Links are taken from the hand model, never listed by hand, so every
registered hand and finger-removal variant works; geometry-free links get no points.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh

from baselines.common.pointcloud import fps
from ggn_bench.api import HandModel


def _link_seed(seed: int, link_name: str) -> int:
    """A per-link sampling seed from the cloud seed and the link's name: a link keeps its samples
    when other links are added or removed (``allegro_wo_f2`` shares allegro's)."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{link_name}".encode()).digest()[:8], "little")


@dataclass(frozen=True, eq=False)
class RobotCloud:
    """``n_points`` link-attached surface points of a hand.

    ``link_index`` (n,) indexes ``hand.link_names``; ``local_points`` (n, 3) are the points in
    their link frames (float64). Points are grouped by link in ``hand.link_names`` order and in
    FPS order within a link, as upstream's per-link "filtered" ``links_pc`` concatenated.
    """

    hand: HandModel = field(repr=False)
    link_index: torch.Tensor
    local_points: torch.Tensor
    canonical_q: torch.Tensor  # (J,) float64: the pose the FPS ran in
    points_per_link: int
    seed: int

    @classmethod
    def from_hand(cls, hand: HandModel, n_points: int = 512, points_per_link: int = 512,
                  seed: int = 0, exclude_links: Iterable[str] = ()) -> RobotCloud:
        """Sample ``points_per_link`` points on every link mesh (seeded per link), pose them at
        q = 0.75 lower + 0.25 upper with the identity root, FPS the union to ``n_points`` from
        index 0. ``exclude_links`` plays upstream's ``removed_links.json`` (with the spec's
        ``excluded_links`` always left out)."""
        skip = set(exclude_links) | set(hand.spec.excluded_links)
        unknown = skip - set(hand.link_names)
        if unknown:
            raise ValueError(f"{hand.name}: exclude_links not links of the hand: {sorted(unknown)}")
        meshes = hand.collision_meshes
        links = [i for i, n in enumerate(hand.link_names) if n in meshes and n not in skip]
        if not links:
            raise ValueError(f"{hand.name}: no link with geometry to sample")
        local = np.concatenate([
            np.asarray(trimesh.sample.sample_surface(
                meshes[hand.link_names[i]], points_per_link, seed=_link_seed(seed, hand.link_names[i]))[0])
            for i in links
        ])  # (len(links) * ppl, 3)
        owner = np.repeat(np.asarray(links), points_per_link)
        if n_points > len(local):
            raise ValueError(f"{hand.name}: n_points {n_points} > the {len(local)} sampled points")
        lo, hi = torch.as_tensor(hand.lower), torch.as_tensor(hand.upper)
        q = 0.75 * lo + 0.25 * hi
        T = hand.forward_kinematics(q.unsqueeze(0))[0, torch.as_tensor(owner)]  # (P, 4, 4)
        world = (T[:, :3, :3] @ torch.as_tensor(local).unsqueeze(-1)).squeeze(-1) + T[:, :3, 3]
        sel = fps(world, n_points, start=0).numpy()
        # group by link (the order links were concatenated), FPS order inside each link
        sel = sel[np.argsort(sel // points_per_link, kind="stable")]
        return cls(hand=hand, link_index=torch.as_tensor(owner[sel], dtype=torch.long),
                   local_points=torch.as_tensor(local[sel], dtype=torch.float64),
                   canonical_q=q, points_per_link=points_per_link, seed=seed)

    @property
    def n_points(self) -> int:
        return int(self.link_index.shape[0])

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of the links that carry points, in cloud order."""
        used = torch.unique_consecutive(self.link_index).tolist()
        return tuple(self.hand.link_names[i] for i in used)

    def links_pc(self) -> dict[str, torch.Tensor]:
        """Each link's points in its own frame: upstream's ``links_pc['filtered']``."""
        return {self.hand.link_names[i]: self.local_points[self.link_index == i]
                for i in torch.unique_consecutive(self.link_index).tolist()}

    def posed(self, q: torch.Tensor, root_T: torch.Tensor | None = None) -> torch.Tensor:
        """The cloud (B, n_points, 3) at actuated joints ``q`` (B, J) and root-link poses
        ``root_T`` (B, 4, 4) (identity if None), in ``q``'s dtype and device."""
        T = self.hand.forward_kinematics(q, root_T)[:, self.link_index.to(q.device)]  # (B, n, 4, 4)
        p = self.local_points.to(dtype=q.dtype, device=q.device)
        return torch.einsum("bnij,nj->bni", T[..., :3, :3], p) + T[..., :3, 3]
