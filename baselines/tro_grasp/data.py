"""TRO-Grasp inputs from project hands and grasps: link features and training batches.

Link nodes (``TRO:model/tro_graph.py:91-118``; docs/baselines.md 2.1): one node per link of the
hand's ``links_pc`` (here the links that carry points of the :class:`RobotCloud`, in
``hand.link_names`` order), padded to ``max_link_node``.  A link's feature is its point cloud's
BPS distances after normalising to the unit ball (centroid, max radius), then the centroid (3)
and the radius (1).  The features are recomputed from the hand, never stored, so LEAP and the
finger-removal variants get theirs; a hand with more links than ``max_link_node`` is refused.

Training batches (``dataset/CMapDataset.py:72-160``): per sample a hand uniform among the
training hands, then a grasp uniform among all of that hand's grasps (grasp-weighted), the
object cloud = ``n_object_points`` distinct random surface points + N(0, 0.002^2) noise, the
target = each link's pose in the object frame as [t, scipy rotvec] (``:72-84``).

Deviations: the object pool is the asset's surface points (not 65,536 fresh mesh samples; drawn
with replacement if smaller); a link with a single point has radius 0, which upstream would
divide by: the radius is floored at 1e-6 (the link normalises to the origin); draws come from
one ``torch.Generator``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from baselines.common.bps import bps_basis, bps_dists
from baselines.common.robot_cloud import RobotCloud
from baselines.tro_grasp.config import TROConfig
from baselines.tro_grasp.diffusion import GraphBatch
from baselines.tro_grasp.se3 import matrix_to_vec
from ggn_bench.api import GGNError, HandModel, PairGrasps

OBJECT_NOISE_STD = 0.002  # CMapDataset.py:99
CLOUD_SEED = 0  # RobotCloud sampling seed (a checkpoint records it)
POINTS_PER_LINK = 512  # hand_model.py:27
MIN_LINK_RADIUS = 1e-6


@dataclass(frozen=True, eq=False)
class HandGraph:
    """A hand's link nodes: which links (indices into ``hand.link_names``) and their features."""

    hand: HandModel
    links: Tensor  # (K,) long
    features: Tensor  # (K, E) float32

    @property
    def n_links(self) -> int:
        return int(self.links.shape[0])

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.hand.link_names[i] for i in self.links.tolist())

    def palm_index(self) -> int:
        """The node of the hand's root link (upstream's palm names are the roots: bh_base_link,
        base_link, palm)."""
        if 0 not in self.links.tolist():
            raise GGNError(f"tro_grasp: {self.hand.name}: the root link {self.hand.link_names[0]} has no points, "
                           f"so palm-conditioned sampling has no palm node")
        return self.links.tolist().index(0)

    def link_poses(self, q: Tensor, root_T: Tensor) -> Tensor:
        """(B, K, 4, 4) link frames in the object frame at ``q`` (B, J), ``root_T`` (B, 4, 4)."""
        return self.hand.forward_kinematics(q, root_T)[:, self.links]


def link_features(cloud: RobotCloud, cfg: TROConfig) -> tuple[Tensor, Tensor]:
    """(link indices (K,), features (K, n_bps + 4) float32) of the cloud's links, in cloud order."""
    basis = bps_basis(cfg.n_bps_points, 3, cfg.bps_radius)
    links, feats = [], []
    for name, pc in cloud.links_pc().items():
        centroid = pc.mean(0, keepdim=True)
        radius = (pc - centroid).norm(dim=-1).max().clamp_min(MIN_LINK_RADIUS)
        d = bps_dists((pc - centroid) / radius, basis)
        feats.append(torch.cat([d, centroid[0], radius.reshape(1)]))
        links.append(cloud.hand.link_names.index(name))
    return torch.as_tensor(links, dtype=torch.long), torch.stack(feats).float()


def hand_graph(hand: HandModel, cfg: TROConfig, cloud: RobotCloud | None = None,
               seed: int = CLOUD_SEED, points_per_link: int = POINTS_PER_LINK) -> HandGraph:
    """The hand's link nodes; refuses a hand with more links than the model's ``max_link_node``."""
    cloud = cloud or RobotCloud.from_hand(hand, cfg.link_cloud_points, points_per_link, seed=seed)
    links, feats = link_features(cloud, cfg)
    if len(links) > cfg.max_link_node:
        raise GGNError(f"tro_grasp: {hand.name} has {len(links)} links with points, more than the "
                       f"{cfg.max_link_node} link nodes (max_link_node) of this model")
    return HandGraph(hand=hand, links=links, features=feats)


def pad_nodes(graph: HandGraph, n: int, max_links: int) -> tuple[Tensor, Tensor]:
    """(features (n, max_links, E) zero-padded, mask (n, max_links)) for n samples of one hand."""
    E = graph.features.shape[1]
    feats = torch.zeros(n, max_links, E)
    feats[:, :graph.n_links] = graph.features
    mask = torch.zeros(n, max_links, dtype=torch.bool)
    mask[:, :graph.n_links] = True
    return feats, mask


@dataclass
class _HandData:
    graph: HandGraph
    pairs: list[PairGrasps]
    offsets: np.ndarray  # cumulative grasp counts: grasp-weighted draws

    @property
    def num_grasps(self) -> int:
        return int(self.offsets[-1])


class TROSampler:
    """Training batches (:class:`GraphBatch` with targets) from per-hand grasp lists; all
    randomness from the generator given to :meth:`sample`."""

    def __init__(self, pairs: Mapping[str, Sequence[PairGrasps]], objects: Mapping[str, object],
                 hands: Mapping[str, HandModel], cfg: TROConfig, graphs: Mapping[str, HandGraph] | None = None) -> None:
        self.cfg = cfg
        self.hand_data: list[_HandData] = []
        for name in sorted(pairs):  # fixed hand order
            plist = [p for p in pairs[name] if len(p.q)]
            if not plist:
                continue
            graph = (graphs or {}).get(name) or hand_graph(hands[name], cfg)
            offsets = np.concatenate([[0], np.cumsum([len(p.q) for p in plist])])
            self.hand_data.append(_HandData(graph, plist, offsets))
        if not self.hand_data:
            raise ValueError("no grasps to sample from")
        names = sorted({p.object for h in self.hand_data for p in h.pairs})
        self.pools = {n: torch.as_tensor(np.asarray(objects[n].points), dtype=torch.float32) for n in names}

    @property
    def hands(self) -> list[str]:
        return [h.graph.hand.name for h in self.hand_data]

    @property
    def graphs(self) -> dict[str, HandGraph]:
        return {h.graph.hand.name: h.graph for h in self.hand_data}

    @property
    def num_grasps(self) -> int:
        return sum(h.num_grasps for h in self.hand_data)

    def object_cloud(self, name: str, n: int, gen: torch.Generator, noise: float = OBJECT_NOISE_STD) -> Tensor:
        pool = self.pools[name]
        idx = (torch.randperm(len(pool), generator=gen)[:n] if len(pool) >= n
               else torch.randint(len(pool), (n,), generator=gen))
        return pool[idx] + torch.randn(n, 3, generator=gen) * noise

    def sample(self, batch: int, gen: torch.Generator) -> GraphBatch:
        cfg, L = self.cfg, self.cfg.max_link_node
        draws = []
        for _ in range(batch):
            h = int(torch.randint(len(self.hand_data), (1,), generator=gen))
            hd = self.hand_data[h]
            g = int(torch.randint(hd.num_grasps, (1,), generator=gen))
            p = int(np.searchsorted(hd.offsets, g, side="right") - 1)
            draws.append((h, p, g - int(hd.offsets[p])))
        object_pc = torch.stack([self.object_cloud(self.hand_data[h].pairs[p].object, cfg.n_object_points, gen)
                                 for h, p, _ in draws])
        feats = torch.zeros(batch, L, cfg.link_embed_dim)
        mask = torch.zeros(batch, L, dtype=torch.bool)
        target = torch.zeros(batch, L, 6)
        for h, hd in enumerate(self.hand_data):  # one FK call per hand present
            rows = [i for i, d in enumerate(draws) if d[0] == h]
            if not rows:
                continue
            palm = torch.stack([hd.pairs[draws[i][1]].palm_T[draws[i][2]] for i in rows]).to(torch.float64)
            q = torch.stack([hd.pairs[draws[i][1]].q[draws[i][2]] for i in rows]).to(torch.float64)
            poses = hd.graph.link_poses(q, hd.graph.hand.root_pose_from_palm(palm))
            K, sel = hd.graph.n_links, torch.as_tensor(rows)
            f, m = pad_nodes(hd.graph, len(rows), L)
            feats[sel], mask[sel] = f, m
            target[sel, :K] = matrix_to_vec(poses).float()
        return GraphBatch(object_pc=object_pc, link_feats=feats, mask=mask, target=target)

    def vqvae_clouds(self, batch: int, gen: torch.Generator) -> Tensor:
        """VQ-VAE pretraining clouds (B, vqvae_target_points, 3), normalised as the encoder sees
        them downstream: objects drawn uniformly among the training objects, no noise."""
        names = sorted(self.pools)
        idx = torch.randint(len(names), (batch,), generator=gen).tolist()
        pcs = torch.stack([self.object_cloud(names[i], self.cfg.vqvae_target_points, gen, noise=0.0) for i in idx])
        centred = pcs - pcs.mean(1, keepdim=True)
        return centred / centred.abs().amax(dim=1, keepdim=True).amax(dim=2, keepdim=True)
