"""DRO-Grasp training batches (docs/baselines.md 1.1 and 1.4), from a project :class:`TrainingSet`.

Upstream builds a whole batch inside one dataset item (``data_utils/CMapDataset.py:72-160``;
read at zhenyuwei2003/DRO-Grasp @cf76d2b, the same file as @6699d73's ``:85-91`` cited in the
shared doc).  Per sample, as there:

* the hand is drawn uniformly among the training hands (``random.choice(self.robot_names)``);
* then one grasp uniformly among *all* that hand's grasps (``random.choice(metadata_robot)``
  over the (q, object) records): a **grasp-weighted** choice, so an object with more grasps is
  drawn more often;
* target cloud = the hand's link-attached cloud posed at the grasp (object frame);
* object cloud = ``n_object_points`` distinct random points of the object's surface samples plus
  N(0, 0.002^2) noise per coordinate (``:96-99``, "random" mode);
* initial cloud = the cloud at ``get_initial_q(target)`` (:func:`~baselines.dro_grasp.initial.
  training_start`), mean-centred (the network centres again, ``network.py:47-48``: idempotent);
* GT D = cdist(target cloud, noisy object cloud) (``:124``).

Added for the losses (upstream reads them from the hand model and the object files inside the
loss): each point's link-frame coordinates and link index (``links_pc``), and the object's fixed
512-point FPS cloud with outward normals for the depth term (upstream: the fixed 512-point
xyz+normal test file, ``func_utils.py:17-24``).

Deviations: the object pool is the asset's surface points (1024 FPS samples by default) instead
of 65,536 raw mesh samples, and draws come from one ``torch.Generator`` (its state is saved with
a training checkpoint, so a resumed run draws what an uninterrupted one would) instead of
Python's ``random`` and torch's global generator.  Only the "random" object mode is built
("partial" and "fixed" are not used by the upstream training recipe).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from baselines.common.pointcloud import fps
from baselines.common.robot_cloud import RobotCloud
from baselines.dro_grasp.initial import training_start
from ggn_bench.api import HandModel, PairGrasps

OBJECT_NOISE_STD = 0.002  # CMapDataset.py:99
SURFACE_POINTS = 512  # the fixed depth-loss cloud (generate_pc.py:28-32)
CLOUD_SEED = 0  # RobotCloud sampling seed; a checkpoint records it so inference uses the same cloud
POINTS_PER_LINK = 512  # hand_model.py:27


@dataclass
class DROBatch:
    """One training batch of B samples; clouds float32, object frame unless noted."""

    robot_pc: Tensor  # (B, N, 3) initial-pose cloud, mean-centred
    target_pc: Tensor  # (B, N, 3) grasp-pose cloud
    object_pc: Tensor  # (B, M, 3) noisy random surface points
    D_gt: Tensor  # (B, N, M) cdist(target_pc, object_pc)
    link_points: Tensor  # (B, N, 3) each point in its link frame
    link_index: Tensor  # (B, N) long, into the sample's hand.link_names
    n_links: int  # max len(hand.link_names) over the batch's hands
    surface_points: Tensor  # (B, S, 3) the object's fixed FPS cloud
    surface_normals: Tensor  # (B, S, 3) outward normals there
    hands: list[str]
    objects: list[str]

    def __len__(self) -> int:
        return self.robot_pc.shape[0]


def object_surface(obj, n: int = SURFACE_POINTS) -> tuple[Tensor, Tensor]:
    """The object's fixed cloud: FPS (from index 0) of ``n`` of its surface points, with normals
    (float32; all points when it has fewer)."""
    pts = torch.as_tensor(np.asarray(obj.points), dtype=torch.float64)
    nrm = torch.as_tensor(np.asarray(obj.normals), dtype=torch.float64)
    idx = fps(pts, min(n, len(pts)), start=0)
    return pts[idx].float(), nrm[idx].float()


@dataclass
class _HandData:
    name: str
    hand: HandModel
    cloud: RobotCloud
    lower: Tensor  # (J,) float64
    upper: Tensor
    pairs: list[PairGrasps]
    offsets: np.ndarray  # (len(pairs) + 1,) cumulative grasp counts: grasp-weighted draws

    @property
    def num_grasps(self) -> int:
        return int(self.offsets[-1])


class DROSampler:
    """Draws DRO-Grasp training batches from per-hand grasp lists.

    ``pairs`` maps a hand name to its :class:`PairGrasps`; ``objects`` maps object names to
    ObjectAsset-like objects (``points``, ``normals``); ``clouds`` may pass prebuilt
    :class:`RobotCloud` s (all with ``n_robot_points`` points).  Randomness comes only from the
    generator given to :meth:`sample`.
    """

    def __init__(self, pairs: Mapping[str, Sequence[PairGrasps]], objects: Mapping[str, object],
                 hands: Mapping[str, HandModel], n_robot_points: int, n_object_points: int,
                 clouds: Mapping[str, RobotCloud] | None = None, surface_points: int = SURFACE_POINTS,
                 cloud_seed: int = CLOUD_SEED) -> None:
        self.n_object_points = int(n_object_points)
        self.hand_data: list[_HandData] = []
        for name in sorted(pairs):  # a fixed hand order: draws do not depend on dict order
            plist = [p for p in pairs[name] if len(p.q)]
            if not plist:
                continue
            hand = hands[name]
            cloud = (clouds or {}).get(name) or RobotCloud.from_hand(hand, n_robot_points, POINTS_PER_LINK,
                                                                    seed=cloud_seed)
            if cloud.n_points != n_robot_points:
                raise ValueError(f"{name}: robot cloud has {cloud.n_points} points, expected {n_robot_points}")
            offsets = np.concatenate([[0], np.cumsum([len(p.q) for p in plist])])
            self.hand_data.append(_HandData(name, hand, cloud, torch.as_tensor(hand.lower),
                                            torch.as_tensor(hand.upper), plist, offsets))
        if not self.hand_data:
            raise ValueError("no grasps to sample from")
        self.n_links = max(len(h.hand.link_names) for h in self.hand_data)
        names = sorted({p.object for h in self.hand_data for p in h.pairs})
        self.pools = {n: torch.as_tensor(np.asarray(objects[n].points), dtype=torch.float32) for n in names}
        self.surfaces = {n: object_surface(objects[n], surface_points) for n in names}

    @property
    def hands(self) -> list[str]:
        return [h.name for h in self.hand_data]

    def _draw(self, batch: int, gen: torch.Generator) -> list[tuple[int, int, int]]:
        """Per sample (hand, pair, grasp-in-pair): hand uniform, then a grasp uniform over the hand's."""
        out = []
        for _ in range(batch):
            h = int(torch.randint(len(self.hand_data), (1,), generator=gen))
            hd = self.hand_data[h]
            g = int(torch.randint(hd.num_grasps, (1,), generator=gen))
            p = int(np.searchsorted(hd.offsets, g, side="right") - 1)
            out.append((h, p, g - int(hd.offsets[p])))
        return out

    def _object_cloud(self, name: str, gen: torch.Generator) -> Tensor:
        pool = self.pools[name]
        M = self.n_object_points
        if len(pool) >= M:
            idx = torch.randperm(len(pool), generator=gen)[:M]
        else:  # a small pool: with replacement (upstream always has 65,536 samples)
            idx = torch.randint(len(pool), (M,), generator=gen)
        return pool[idx] + torch.randn(M, 3, generator=gen) * OBJECT_NOISE_STD

    def sample(self, batch: int, gen: torch.Generator) -> DROBatch:
        """A batch of ``batch`` samples; hands may mix."""
        draws = self._draw(batch, gen)
        objects = [self.hand_data[h].pairs[p].object for h, p, _ in draws]
        object_pc = torch.stack([self._object_cloud(o, gen) for o in objects])
        N = self.hand_data[0].cloud.n_points
        robot = torch.empty(batch, N, 3)
        target = torch.empty(batch, N, 3)
        link_points = torch.empty(batch, N, 3)
        link_index = torch.empty(batch, N, dtype=torch.long)
        for h, hd in enumerate(self.hand_data):  # one FK call per hand present
            rows = [i for i, d in enumerate(draws) if d[0] == h]
            if not rows:
                continue
            palm = torch.stack([hd.pairs[draws[i][1]].palm_T[draws[i][2]] for i in rows])
            q = torch.stack([hd.pairs[draws[i][1]].q[draws[i][2]] for i in rows]).to(torch.float64)
            root = hd.hand.root_pose_from_palm(palm.to(torch.float64))
            q0, root0 = training_start(root, hd.lower, hd.upper, gen)
            init = hd.cloud.posed(q0, root0)
            sel = torch.as_tensor(rows)
            robot[sel] = (init - init.mean(dim=1, keepdim=True)).float()
            target[sel] = hd.cloud.posed(q, root).float()
            link_points[sel] = hd.cloud.local_points.float()
            link_index[sel] = hd.cloud.link_index
        surf = [self.surfaces[o] for o in objects]
        return DROBatch(robot_pc=robot, target_pc=target, object_pc=object_pc,
                        D_gt=torch.cdist(target, object_pc), link_points=link_points, link_index=link_index,
                        n_links=self.n_links, surface_points=torch.stack([s[0] for s in surf]),
                        surface_normals=torch.stack([s[1] for s in surf]),
                        hands=[self.hand_data[h].name for h, _, _ in draws], objects=objects)

    def pretrain_views(self, batch: int, gen: torch.Generator) -> tuple[Tensor, Tensor]:
        """Stage-1 pairs (docs/baselines.md 1.3, ``PretrainDataset.py:37-45``): a hand drawn with
        probability proportional to 6 + its DOF (upstream weighs by the chain's joint count, the
        six virtual root joints included), a random grasp; view 1 = the cloud at the grasp, view 2
        = the cloud at ``training_start`` of it (same point order).  (B, N, 3) each, float32.
        Upstream pretrains on MultiDex grasps; here the same training grasps as stage 2."""
        dof = torch.tensor([6.0 + h.hand.dof for h in self.hand_data])
        hs = torch.multinomial(dof / dof.sum(), batch, replacement=True, generator=gen).tolist()
        N = self.hand_data[0].cloud.n_points
        v1, v2 = torch.empty(batch, N, 3), torch.empty(batch, N, 3)
        for i, h in enumerate(hs):
            hd = self.hand_data[h]
            g = int(torch.randint(hd.num_grasps, (1,), generator=gen))
            p = int(np.searchsorted(hd.offsets, g, side="right") - 1)
            pair = hd.pairs[p]
            root = hd.hand.root_pose_from_palm(pair.palm_T[g - int(hd.offsets[p])].to(torch.float64)[None])
            q = pair.q[g - int(hd.offsets[p])].to(torch.float64)[None]
            q0, root0 = training_start(root, hd.lower, hd.upper, gen)
            v1[i] = hd.cloud.posed(q, root)[0].float()
            v2[i] = hd.cloud.posed(q0, root0)[0].float()
        return v1, v2
