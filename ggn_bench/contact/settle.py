"""Close every finger of an optimised grasp onto the object before it is simulated.

The optimiser pulls only the ``n_contact`` chosen contact points onto the surface; the other
fingers may hover. The protocol's squeeze closes each joint only 15 % of its remaining range,
so a hovering finger often never touches and the grasp fails for want of a contact. Here each
finger flexes from its optimised angles towards closing (the squeeze controller's direction
rule) until any of its links' surface points reaches the object (the SDF of its convex parts, the
simulator's geometry), then bisects to within a small fraction of the range. Fingers already
in contact stay where they are; abduction joints never move.

``release`` is the converse, for grasps that come out of a model rather than the optimiser:
every finger that enters the object opens until it is free (``ggn_bench/contact/refine.py``).
"""

from __future__ import annotations

import numpy as np
import torch

from ggn_bench.contact.sdf import SDFQuery
from ggn_bench.contact.squeeze import squeeze_targets
from ggn_bench.hands.model import HandModel


def least_free(inside_at, inside: np.ndarray, steps: int = 12, refine: int = 4) -> np.ndarray:
    """Per entry, the least alpha in [0, 1] with ``inside_at(alpha)`` false: a coarse sweep of
    ``steps`` then ``refine`` bisections. ``inside`` is ``inside_at(0)``; entries already free get 0,
    entries still inside at alpha = 1 get 1. Shapes: ``inside`` (n, k) or (n,), as is alpha."""
    lo = np.zeros(inside.shape)  # largest alpha known to be inside
    hi = np.where(inside, 1.0, 0.0)  # smallest alpha known to be free (1 when none is)
    pending = inside.copy()
    for step in range(1, steps + 1):
        if not pending.any():
            break
        trial = np.where(pending, step / steps, hi)
        free = ~inside_at(trial) & pending
        hi = np.where(free, trial, hi)
        lo = np.where(pending & ~free, trial, lo)
        pending &= ~free
    for _ in range(refine):
        if not inside.any():
            break
        mid = np.where(inside, 0.5 * (lo + hi), 0.0)
        free = ~inside_at(mid)
        hi = np.where(inside & free, mid, hi)
        lo = np.where(inside & ~free, mid, lo)
    return hi


class FingerSettler:
    """Per-hand bookkeeping (which joints and links belong to which finger)."""

    def __init__(self, hand: HandModel, points_per_link: int = 32) -> None:
        self.hand = hand
        self.points = points_per_link
        self.flex = np.array([j not in hand.spec.abduction_joints for j in hand.actuated_joint_names])
        self.finger_of_joint = np.full(hand.dof, -1)
        self.node_finger = np.full(hand.graph.num_nodes, -1)
        for fi, f in enumerate(hand.spec.fingers):
            joints = set(hand.finger_joints(f.id))
            for j, name in enumerate(hand.actuated_joint_names):
                if name in joints:
                    self.finger_of_joint[j] = fi
            links = hand.finger_links(f.id)
            for k, node in enumerate(hand.graph.node_names):
                if node in links:
                    self.node_finger[k] = fi
        self.n_fingers = len(hand.spec.fingers)

    def touching(self, q: np.ndarray, root_T: torch.Tensor, sdf: SDFQuery) -> np.ndarray:
        """(n, fingers) bool: does any link of the finger touch or enter the object at ``q``?"""
        return self._touching(np.asarray(q, dtype=np.float64), torch.as_tensor(root_T, dtype=torch.float64), sdf)

    @torch.no_grad()
    def _touching(self, q: np.ndarray, root: torch.Tensor, sdf: SDFQuery) -> np.ndarray:
        """(n, fingers): does any link of the finger touch or enter the object?"""
        pts = self.hand.surface_points(torch.as_tensor(q), root)[:, :, : self.points]
        depth = sdf.depth(pts.float()).amax(dim=2).numpy()  # (n, nodes)
        return np.stack([(depth[:, self.node_finger == f] > 0).any(axis=1) for f in range(self.n_fingers)], axis=1)

    def release(self, q: np.ndarray, root_T: np.ndarray, sdf: SDFQuery, steps: int = 12, refine: int = 4) -> np.ndarray:
        """Joint angles (n, J): each finger that enters the object opened from ``q`` until it no
        longer does (the least opening found, to within ``1 / (steps * 2**refine)`` of the range);
        fingers outside the object stay where they are. ``release`` then ``settle`` leaves every
        finger just touching."""
        hand = self.hand
        q = np.asarray(q, dtype=np.float64)
        _, _, closes_up = squeeze_targets(hand, q, root_T, 0.0, 0.0)
        delta = np.where(self.flex, np.where(closes_up, hand.lower, hand.upper) - q, 0.0)  # towards opening
        q_at = self._finger_mover(q, delta)
        root = torch.as_tensor(root_T, dtype=torch.float64)
        hi = least_free(lambda a: self._touching(q_at(a), root, sdf), self._touching(q, root, sdf), steps, refine)
        return np.clip(q_at(hi), hand.lower, hand.upper)

    def _finger_mover(self, q: np.ndarray, delta: np.ndarray):
        """alpha (n, fingers) -> q + alpha of each joint's finger x delta."""
        fj = self.finger_of_joint

        def q_at(alpha: np.ndarray) -> np.ndarray:
            return q + np.where(fj >= 0, alpha[:, fj.clip(0)], 0.0) * delta

        return q_at

    def settle(self, q: np.ndarray, root_T: np.ndarray, sdf: SDFQuery, steps: int = 12, refine: int = 4) -> np.ndarray:
        """Joint angles (n, J): each finger closed from ``q`` until it touches."""
        hand = self.hand
        q = np.asarray(q, dtype=np.float64)
        _, _, closes_up = squeeze_targets(hand, q, root_T, 0.0, 0.0)
        delta = np.where(self.flex, np.where(closes_up, hand.upper, hand.lower) - q, 0.0)
        q_at = self._finger_mover(q, delta)
        root = torch.as_tensor(root_T, dtype=torch.float64)

        n = len(q)
        lo = np.zeros((n, self.n_fingers))
        active = ~self._touching(q, root, sdf)
        hit_any = np.zeros_like(active)
        for step in range(1, steps + 1):
            if not active.any():
                break
            trial = np.where(active, step / steps, lo)
            hit = self._touching(q_at(trial), root, sdf) & active
            lo = np.where(active & ~hit, trial, lo)
            hit_any |= hit
            active &= ~hit
        hi = np.where(hit_any, np.minimum(lo + 1.0 / steps, 1.0), lo)
        for _ in range(refine):
            mid = 0.5 * (lo + hi)
            hit = self._touching(q_at(mid), root, sdf)
            lo = np.where(hit_any & ~hit, mid, lo)
            hi = np.where(hit_any & hit, mid, hi)
        # a finger that never touched goes back to where the optimiser left it
        lo = np.where(hit_any, hi, 0.0)
        return np.clip(q_at(lo), hand.lower, hand.upper)
