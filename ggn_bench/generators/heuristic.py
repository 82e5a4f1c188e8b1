"""``heuristic``: an analytic approach-and-close baseline.

1. Approach: a direction d uniform on the sphere; the palm normal (+z of the palm frame)
   points along -d, with a uniform roll about it.
2. Stand-off: the palm plane is placed ``standoff`` metres beyond the object's extent along
   d (the support of its surface points), so the open hand touches nothing.
3. Close: every finger flexes from open towards its closing limits (the direction rule of the
   squeeze controller) in ``close_steps`` increments; a finger stops at the last increment
   before any of its links' surface points would enter the object's convex parts (an exact
   collision query against the simulator's own collision geometry), then bisects to within
   1/16 of an increment of contact.

Abduction joints stay open. The result touches the object without penetrating it, and the
protocol's squeeze then tightens it.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ggn_bench.contact.penetration import part_planes, penetration_depth
from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.generators.base import GeneratorBase, GraspObject
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.geometry import matrix_to_pose
from ggn_bench.hands.model import HandModel


class HeuristicGenerator(GeneratorBase):
    name = "heuristic"
    version = "1"

    def __init__(self, standoff: float = 0.005, close_steps: int = 20, refine_steps: int = 4,
                 points_per_link: int = 16) -> None:
        for key, value, low in (("close_steps", close_steps, 1), ("refine_steps", refine_steps, 0),
                                ("points_per_link", points_per_link, 1)):
            if int(value) < low:
                raise ValueError(f"{key} must be >= {low}, got {value}")
        if not abs(float(standoff)) < 0.5:  # also refuses NaN
            raise ValueError(f"standoff must be a distance in metres, |standoff| < 0.5, got {standoff}")
        self.refine_steps = int(refine_steps)
        self.standoff = float(standoff)
        self.close_steps = int(close_steps)
        self.points_per_link = int(points_per_link)
        self._planes_cache: dict[str, list] = {}

    def prepare(self, hand: HandModel, obj: GraspObject) -> None:
        if obj.name not in self._planes_cache:
            self._planes_cache[obj.name] = part_planes(list(obj.convex_parts))

    def _palm_poses(self, obj: GraspObject, n: int, rng: np.random.Generator) -> np.ndarray:
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        roll = rng.uniform(0, 2 * np.pi, size=n)
        z = -d
        helper = np.where(np.abs(z[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        x = np.cross(helper, z)
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y = np.cross(z, x)
        R = np.stack([x, y, z], axis=-1)
        R = R @ Rotation.from_rotvec(np.stack([np.zeros(n), np.zeros(n), roll], 1)).as_matrix()
        extent = (obj.points @ d.T).max(axis=0)  # support along each d
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = R
        T[:, :3, 3] = d * (extent + self.standoff)[:, None]
        return T

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        self.prepare(hand, obj)
        rng = np.random.default_rng(seed)
        palm_T = self._palm_poses(obj, n, rng)
        q = close_until_contact(hand, self._planes_cache[obj.name], palm_T, self.close_steps,
                                self.refine_steps, self.points_per_link)
        return GraspBatch(hand.name, matrix_to_pose(palm_T), q)


def close_until_contact(hand: HandModel, planes: list, palm_T: np.ndarray, close_steps: int = 20,
                        refine_steps: int = 4, points_per_link: int = 16) -> np.ndarray:
    """Joint angles (n, J): each finger closed from open until it touches the object.

    ``planes`` are the object's convex parts (``part_planes``); ``palm_T`` (n, 4, 4) are palm
    frames in the object frame. Abduction joints stay at the open configuration."""
    n = len(palm_T)
    root_T = hand.root_pose_from_palm(torch.as_tensor(palm_T, dtype=torch.float64)).numpy()
    q_open = np.tile(hand.open_q, (n, 1))
    _, _, closes_up = squeeze_targets(hand, q_open, root_T, 0.0, 0.0)
    closing = np.where(closes_up, hand.upper, hand.lower)
    squeeze = np.array([j not in hand.spec.abduction_joints for j in hand.actuated_joint_names])

    # which finger moves each actuated joint, and which finger each graph node belongs to
    finger_of_joint = np.full(hand.dof, -1)
    node_finger = np.full(hand.graph.num_nodes, -1)
    for fi, f in enumerate(hand.spec.fingers):
        joints = set(hand.finger_joints(f.id))
        for j, name in enumerate(hand.actuated_joint_names):
            if name in joints:
                finger_of_joint[j] = fi
        links = hand.finger_links(f.id)
        for k, node in enumerate(hand.graph.node_names):
            if node in links:
                node_finger[k] = fi
    n_f = len(hand.spec.fingers)
    root = torch.as_tensor(root_T)
    pts_idx = slice(0, points_per_link)

    def q_at(alpha: np.ndarray) -> np.ndarray:
        a = np.where(finger_of_joint >= 0, alpha[:, finger_of_joint.clip(0)], 0.0)
        return q_open + np.where(squeeze, a, 0.0) * (closing - q_open)

    def hits(alpha: np.ndarray) -> np.ndarray:
        """(n, fingers): does the finger at this closure touch or enter the object?"""
        pts = hand.surface_points(torch.as_tensor(q_at(alpha)), root)[:, :, pts_idx].numpy()
        depth = penetration_depth(pts, planes).max(axis=2)  # (n, nodes)
        return np.stack([(depth[:, node_finger == fi] > 0).any(axis=1) for fi in range(n_f)], axis=1)

    # coarse sweep: each finger advances until its next increment would touch
    lo = np.zeros((n, n_f))
    active = np.ones((n, n_f), dtype=bool)
    for step in range(1, close_steps + 1):
        trial = np.where(active, step / close_steps, lo)
        hit = hits(trial) & active
        lo = np.where(active & ~hit, trial, lo)
        active &= ~hit
        if not active.any():
            break
    # bisection: bring every stopped finger to within 1/16 of an increment of contact
    touched = lo < 1.0
    hi = np.where(touched, np.minimum(lo + 1.0 / close_steps, 1.0), lo)
    for _ in range(refine_steps):
        mid = 0.5 * (lo + hi)
        hit = hits(mid)
        lo = np.where(touched & ~hit, mid, lo)
        hi = np.where(touched & hit, mid, hi)
    return q_at(lo)
